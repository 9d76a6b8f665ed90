"""Small exact-geometry helpers shared by the adapters (frames, bounds, surface normals).

Every primitive of the body model is a *swept ellipsoid* in a local frame: the ellipsoid with
semi-axes ``(a, b, c)`` swept along local z from ``-h`` to ``+h`` (a sphere has ``(r, r, r)`` and
``h = 0``, a capsule ``(r, r, r)`` and ``h = |b - a| / 2``, an ellipsoid its semi-axes and
``h = 0``, an elliptical capsule its semi-axes and half-length).

The adapters pose library geometry with the frame returned by :func:`local_frame`, and the
tessellations are built in that frame, so one cached mesh serves every pose of a shape.
Nothing here imports a collision library. Details: docs/peers.md#swept-ellipsoids
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reference_impl.shapes import Capsule, Ellipsoid, EllipticalCapsule, Shape, Sphere
from scabench.geometry import frame_from_axis

__all__ = [
    "Frame",
    "local_frame",
    "bounding_sphere",
    "bounding_reach",
    "primitive_kind",
    "primitive_size",
    "outward_normal",
    "support_local",
]


@dataclass(frozen=True)
class Frame:
    """Pose and local size of one shape.

    Attributes
    ----------
    rotation : array, shape (3, 3)
        Columns are the local x, y, z axes in the world frame.
    translation : array, shape (3,)
        The local origin (the shape's centre) in the world frame.
    semi_axes : array, shape (3,)
        Local semi-axes ``(a, b, c)``.
    half_length : float
        Half-length ``h`` of the sweep along local z (0 for spheres and ellipsoids).
    """

    rotation: np.ndarray
    translation: np.ndarray
    semi_axes: np.ndarray
    half_length: float

    def to_world(self, points: np.ndarray) -> np.ndarray:
        """Local points, shape (M, 3), to world points, shape (M, 3)."""
        return points @ self.rotation.T + self.translation

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """World points, shape (M, 3), to local points, shape (M, 3)."""
        return (points - self.translation) @ self.rotation


def _require_single(shape: Shape, name: str) -> None:
    if not isinstance(shape, Shape):
        raise ValueError(f"{name}: expected a reference_impl shape, got {type(shape).__name__}")
    if shape.batched:
        raise ValueError(f"{name}: expected a single shape, got a batch of {len(shape)}")


def local_frame(shape: Shape, degenerate_length: float = 0.0) -> Frame:
    """The local frame and swept-ellipsoid size of a single shape.

    Parameters
    ----------
    shape : Sphere, Capsule, Ellipsoid or EllipticalCapsule
        A single (unbatched) shape.
    degenerate_length : float
        A capsule whose segment is at most this long is treated as a sphere (identity frame).

    Returns
    -------
    frame : Frame
    """
    _require_single(shape, "shape")
    if isinstance(shape, Sphere):
        r = float(shape.radius)
        return Frame(np.eye(3), np.array(shape.center, dtype=np.float64), np.full(3, r), 0.0)
    if isinstance(shape, Capsule):
        a, b, r = np.asarray(shape.a), np.asarray(shape.b), float(shape.radius)
        d = b - a
        length = float(np.sqrt(d @ d))
        center = 0.5 * (a + b)
        if length <= degenerate_length:
            return Frame(np.eye(3), center, np.full(3, r), 0.0)
        return Frame(frame_from_axis(d / length), center, np.full(3, r), 0.5 * length)
    if isinstance(shape, Ellipsoid):
        return Frame(np.array(shape.rotation), np.array(shape.center), np.array(shape.semi_axes), 0.0)
    if isinstance(shape, EllipticalCapsule):
        return Frame(np.array(shape.rotation), np.array(shape.center), np.array(shape.semi_axes),
                     float(shape.half_length))
    raise ValueError(f"shape: unknown shape type {type(shape).__name__}")


def bounding_sphere(shape: Shape) -> tuple[np.ndarray, float]:
    """A ball containing the shape, centred on its local origin.

    Returns
    -------
    center : array, shape (3,)
    radius : float
    """
    _require_single(shape, "shape")
    if isinstance(shape, Sphere):
        return np.asarray(shape.center), float(shape.radius)
    if isinstance(shape, Capsule):
        a, b = np.asarray(shape.a), np.asarray(shape.b)
        d = b - a
        return 0.5 * (a + b), float(0.5 * np.sqrt(d @ d) + shape.radius)
    extra = float(shape.half_length) if isinstance(shape, EllipticalCapsule) else 0.0
    return np.asarray(shape.center), float(np.max(shape.semi_axes) + extra)


def bounding_reach(A: Shape, B: Shape) -> float:
    """``|c_A - c_B| + R_A + R_B`` of the two bounding balls: no distance of the pair exceeds it in magnitude."""
    ca, ra = bounding_sphere(A)
    cb, rb = bounding_sphere(B)
    return float(np.linalg.norm(cb - ca)) + ra + rb


def primitive_kind(shape: Shape, frame: Frame) -> str:
    """The shape's kind, with a zero-length capsule (``frame.half_length == 0``) as a sphere."""
    if shape.kind == "capsule" and frame.half_length == 0.0:
        return "sphere"
    return shape.kind


def primitive_size(shape: Shape, library: str, degenerate_length: float = 0.0,
                   zero_length_as_sphere: bool = True) -> tuple[str, tuple, Frame]:
    """The library primitive that stands for a sphere, capsule or ellipsoid: its kind, size and frame.

    Parameters
    ----------
    shape : Sphere, Capsule or Ellipsoid
        A single shape.
    library : str
        The library's name, for the error on any other shape.
    degenerate_length : float
        As for :func:`local_frame`.
    zero_length_as_sphere : bool
        Whether a zero-length capsule is a sphere (else a capsule of length 0).

    Returns
    -------
    kind : str
        ``"sphere"``, ``"capsule"`` or ``"ellipsoid"``.
    size : tuple of float
        ``(radius,)``; ``(radius, length)``, the length ``2 h`` of the segment along local z; or the
        semi-axes ``(a, b, c)``.
    frame : Frame
    """
    frame = local_frame(shape, degenerate_length)
    a, b, c = (float(x) for x in frame.semi_axes)
    kind = primitive_kind(shape, frame) if zero_length_as_sphere else shape.kind
    if kind == "sphere":
        return kind, (a,), frame
    if kind == "capsule":
        return kind, (a, 2.0 * float(frame.half_length)), frame
    if kind == "ellipsoid":
        return kind, (a, b, c), frame
    raise ValueError(f"no {library} primitive for {shape.kind}")  # guarded by the adapters' unsupported kinds


def support_local(semi_axes: np.ndarray, half_length: float, u: np.ndarray) -> np.ndarray:
    """Support function of the local swept ellipsoid, ``|D u| + h |u_z|``.

    Parameters
    ----------
    semi_axes : array, shape (3,)
    half_length : float
    u : array, shape (M, 3)
        Directions (need not be unit).

    Returns
    -------
    h : array, shape (M,)
    """
    return np.linalg.norm(u * semi_axes, axis=-1) + half_length * np.abs(u[..., 2])


def outward_normal(shape: Shape, point: np.ndarray) -> np.ndarray:
    """Unit outward normal of the exact surface at (or nearest in the shape's metric to) ``point``.

    Exact for a point on the surface; for a point off the surface it is the gradient of the
    shape's implicit function (sphere and capsule: the direction from the nearest axis point;
    ellipsoid and elliptical capsule: ``R D^-2 q`` with ``q`` the local offset from the axis).
    Used only where a library gives no normal and the witness points coincide.

    Parameters
    ----------
    shape : Shape
        A single shape.
    point : array, shape (3,)

    Returns
    -------
    normal : array, shape (3,)
    """
    f = local_frame(shape)
    p = f.to_local(np.asarray(point, dtype=np.float64).reshape(1, 3))[0]
    t = np.clip(p[2], -f.half_length, f.half_length)
    q = p - np.array([0.0, 0.0, t])
    g = q / f.semi_axes**2
    n = float(np.linalg.norm(g))
    if n == 0.0:  # the point is on the axis: any direction is a subgradient; pick local x
        g, n = np.array([1.0, 0.0, 0.0]), 1.0
    return f.rotation @ (g / n)
