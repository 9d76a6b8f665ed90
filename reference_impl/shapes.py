"""The four primitives of the body model: sphere, capsule, ellipsoid and elliptical capsule.

Each class holds a single shape or a batch of N shapes of the same kind. Arrays are stored
with a leading batch dimension (a single shape has N = 1 and ``batched = False``); inputs are
validated once here so that the kernels never see NaN, non-positive sizes, bad rotations or
magnitudes outside the supported domain (coordinates and sizes at most ``MAX_LENGTH = 1e50``,
radii and semi-axes at least ``MIN_SIZE = 1e-50``; see :mod:`reference_impl._check`). A shape's arrays are
read-only views of a private copy held in an immutable buffer: they cannot be made writeable, so a
shape cannot change after it was validated.
"""

from __future__ import annotations

import numpy as np

from ._check import broadcast_batch, check_rotations, check_scalars, check_semi_axes, check_vectors

__all__ = ["Shape", "Sphere", "Capsule", "Ellipsoid", "EllipticalCapsule", "PAIR_KINDS"]


class Shape:
    """Common behaviour of the primitives (batching, indexing, equality of content)."""

    kind: str = ""
    _fields: tuple[str, ...] = ()

    def __init__(self, arrays: dict[str, np.ndarray], batched: bool):
        for name, array in arrays.items():
            # a private copy in an immutable buffer: no view of it can be made writeable again
            array = np.asarray(array)
            frozen = np.frombuffer(np.ascontiguousarray(array).tobytes(), dtype=array.dtype).reshape(array.shape)
            object.__setattr__(self, "_" + name, frozen)
        object.__setattr__(self, "batched", batched)

    def __reduce__(self):
        # unpickled arrays would be writeable: rebuild through __init__ (immutable buffers again)
        return _rebuild, (type(self), self.arrays(), self.batched)

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is immutable")

    def __len__(self) -> int:
        return len(getattr(self, "_" + self._fields[0]))

    def _value(self, name: str):
        array = getattr(self, "_" + name)
        return array if self.batched else array[0]

    def __getitem__(self, index) -> Shape:
        """One shape (an int index) or a sub-batch (a slice or an index array)."""
        if not self.batched:
            raise TypeError(f"a single {type(self).__name__} cannot be indexed")
        arrays = {name: getattr(self, "_" + name)[index] for name in self._fields}
        single = np.ndim(index) == 0 and not isinstance(index, slice)
        new = object.__new__(type(self))
        Shape.__init__(
            new,
            {k: (v.reshape((1,) + v.shape) if single else v).copy() for k, v in arrays.items()},
            not single,
        )
        return new

    def as_batch(self, n: int | None = None) -> Shape:
        """This shape repeated to a batch of ``n`` (or itself if already a batch)."""
        if self.batched and (n is None or n == len(self)):
            return self
        if self.batched:
            raise ValueError(f"{type(self).__name__}: cannot broadcast a batch of {len(self)} to {n}")
        new = object.__new__(type(self))
        n = 1 if n is None else n
        Shape.__init__(new, {k: np.repeat(getattr(self, "_" + k), n, axis=0) for k in self._fields}, True)
        return new

    def arrays(self) -> dict[str, np.ndarray]:
        """The stored arrays, each with a leading batch dimension N."""
        return {name: getattr(self, "_" + name) for name in self._fields}

    def __repr__(self) -> str:
        if self.batched:
            return f"{type(self).__name__}(<batch of {len(self)}>)"
        inner = ", ".join(f"{k}={np.array2string(self._value(k), precision=4)}" for k in self._fields)
        return f"{type(self).__name__}({inner})"

    def __eq__(self, other) -> bool:
        return (
            type(self) is type(other)
            and self.batched == other.batched
            and all(np.array_equal(getattr(self, "_" + k), getattr(other, "_" + k)) for k in self._fields)
        )

    __hash__ = None

    def transformed(self, rotation=None, translation=None) -> Shape:
        """The shape moved rigidly: ``x -> rotation @ x + translation``.

        Parameters
        ----------
        rotation : array-like, shape (3, 3), optional
            Orthonormal, det +1 (identity if omitted).
        translation : array-like, shape (3,), optional
            (zero if omitted).
        """
        R = np.eye(3) if rotation is None else check_rotations("rotation", rotation)[0][0]
        t = np.zeros(3) if translation is None else check_vectors("translation", translation)[0][0]
        arrays = {}
        for name in self._fields:
            value = getattr(self, "_" + name)
            if name in ("center", "a", "b"):
                value = value @ R.T + t
            elif name == "rotation":
                value = np.einsum("ij,njk->nik", R, value)
            arrays[name] = value.copy()
        new = object.__new__(type(self))
        Shape.__init__(new, arrays, self.batched)
        return new

    def translated(self, offset) -> Shape:
        """The shape moved by ``offset`` (shape (3,))."""
        return self.transformed(translation=offset)


def _rebuild(cls, arrays: dict, batched: bool) -> Shape:
    new = object.__new__(cls)
    Shape.__init__(new, arrays, batched)
    return new


class Sphere(Shape):
    """A ball.

    Parameters
    ----------
    center : array-like, shape (3,) or (N, 3)
    radius : float or array-like, shape (N,)
        Must be > 0.
    """

    kind = "sphere"
    _fields = ("center", "radius")

    def __init__(self, center, radius):
        arrays, batched = broadcast_batch(
            "Sphere",
            {"center": check_vectors("center", center), "radius": check_scalars("radius", radius, positive=True)},
        )
        super().__init__(arrays, batched)

    center = property(lambda self: self._value("center"))
    radius = property(lambda self: self._value("radius"))


class Capsule(Shape):
    """A segment ``a``-``b`` swept by a ball of ``radius`` (a circular capsule).

    Parameters
    ----------
    a, b : array-like, shape (3,) or (N, 3)
        Segment end points; ``a == b`` is allowed and gives a sphere.
    radius : float or array-like, shape (N,)
        Must be > 0.
    """

    kind = "capsule"
    _fields = ("a", "b", "radius")

    def __init__(self, a, b, radius):
        arrays, batched = broadcast_batch(
            "Capsule",
            {
                "a": check_vectors("a", a),
                "b": check_vectors("b", b),
                "radius": check_scalars("radius", radius, positive=True),
            },
        )
        super().__init__(arrays, batched)

    a = property(lambda self: self._value("a"))
    b = property(lambda self: self._value("b"))
    radius = property(lambda self: self._value("radius"))


class Ellipsoid(Shape):
    """An ellipsoid.

    Parameters
    ----------
    center : array-like, shape (3,) or (N, 3)
    rotation : array-like, shape (3, 3) or (N, 3, 3)
        Orthonormal with det +1; columns are the local x, y, z axes.
    semi_axes : array-like, shape (3,) or (N, 3)
        Semi-axis lengths along local x, y, z; each > 0.
    """

    kind = "ellipsoid"
    _fields = ("center", "rotation", "semi_axes")

    def __init__(self, center, rotation, semi_axes):
        arrays, batched = broadcast_batch(
            "Ellipsoid",
            {
                "center": check_vectors("center", center),
                "rotation": check_rotations("rotation", rotation),
                "semi_axes": check_semi_axes("semi_axes", semi_axes),
            },
        )
        super().__init__(arrays, batched)

    center = property(lambda self: self._value("center"))
    rotation = property(lambda self: self._value("rotation"))
    semi_axes = property(lambda self: self._value("semi_axes"))


class EllipticalCapsule(Shape):
    """An ellipsoid swept along its local z axis: an elliptical cylinder capped by half-ellipsoids.

    The body is ``{center + R (p + t e_z) : (p_x/a)^2 + (p_y/b)^2 + (p_z/c)^2 <= 1, |t| <= half_length}``;
    its total length along the axis is ``2 * half_length + 2 * c``.

    Parameters
    ----------
    center : array-like, shape (3,) or (N, 3)
    rotation : array-like, shape (3, 3) or (N, 3, 3)
        Orthonormal with det +1; column 2 is the capsule axis.
    semi_axes : array-like, shape (3,) or (N, 3)
        (a, b, c): cross-section semi-axes a, b and cap height c; each > 0.
    half_length : float or array-like, shape (N,)
        Half the length of the cylindrical part; >= 0 (0 gives the ellipsoid).
    """

    kind = "elliptical_capsule"
    _fields = ("center", "rotation", "semi_axes", "half_length")

    def __init__(self, center, rotation, semi_axes, half_length):
        arrays, batched = broadcast_batch(
            "EllipticalCapsule",
            {
                "center": check_vectors("center", center),
                "rotation": check_rotations("rotation", rotation),
                "semi_axes": check_semi_axes("semi_axes", semi_axes),
                "half_length": check_scalars("half_length", half_length, positive=True, allow_zero=True),
            },
        )
        super().__init__(arrays, batched)

    center = property(lambda self: self._value("center"))
    rotation = property(lambda self: self._value("rotation"))
    semi_axes = property(lambda self: self._value("semi_axes"))
    half_length = property(lambda self: self._value("half_length"))

    @property
    def axis(self):
        """Unit axis direction(s), shape (3,) or (N, 3)."""
        return self._value("rotation")[..., :, 2]


#: The primitive kinds in canonical order; a pair type is an unordered pair of these.
SHAPE_KINDS = ("sphere", "capsule", "ellipsoid", "elliptical_capsule")
PAIR_KINDS = tuple((SHAPE_KINDS[i], SHAPE_KINDS[j]) for i in range(4) for j in range(i, 4))
