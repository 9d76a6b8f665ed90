"""The reference at the edges of its input: empty batches, magnitudes, immutable shapes, and the
packed and indexed entry points validated like the others."""

from __future__ import annotations

import numpy as np
import pytest

import reference_impl as ri

C = np.array([0.1, -0.2, 0.3])
AXES = np.array([0.2, 0.1, 0.05])


def make(kind: str, n: int | None = None):
    """A valid shape of ``kind``, or a batch of ``n`` copies of it (``n = 0``: an empty batch)."""
    fields = {
        "sphere": {"center": C, "radius": 0.1},
        "capsule": {"a": C, "b": C + [0.0, 0.0, 0.2], "radius": 0.05},
        "ellipsoid": {"center": C, "rotation": np.eye(3), "semi_axes": AXES},
        "elliptical_capsule": {"center": C, "rotation": np.eye(3), "semi_axes": AXES, "half_length": 0.1},
    }[kind]
    if n is not None:
        fields = {k: np.repeat(np.asarray(v, dtype=float)[None], n, axis=0) for k, v in fields.items()}
    cls = {"sphere": ri.Sphere, "capsule": ri.Capsule, "ellipsoid": ri.Ellipsoid,
           "elliptical_capsule": ri.EllipticalCapsule}[kind]
    return cls(**fields)


def _assert_empty(result) -> None:
    assert result.distance.shape == (0,)
    assert result.point_a.shape == result.point_b.shape == result.normal.shape == (0, 3)


@pytest.mark.parametrize("kinds", ri.PAIR_KINDS, ids=lambda p: f"{p[0]}-{p[1]}")
def test_an_empty_batch_gives_an_empty_result(kinds):
    a, b = kinds
    for A, B in ((make(a), make(b, 0)), (make(a, 0), make(b)), (make(a, 0), make(b, 0))):
        _assert_empty(ri.signed_distance(A, B))
        _assert_empty(ri.signed_distance(B, A))
        if ri.paper.supports(a, b):
            _assert_empty(ri.paper.signed_distance(A, B))
            _assert_empty(ri.paper.signed_distance(B, A))


# ---------------------------------------------------------------------------------------------
# Magnitudes: a documented domain, exact at both of its ends, refused beyond them
# ---------------------------------------------------------------------------------------------

#: Scales at the two ends of the domain (MIN_SIZE = 1e-50, MAX_LENGTH = 1e50), with room for the
#: placement below (3 sizes along x) and the smallest size of make() (0.05).
EDGE_SCALES = (1e-48, 1e48)
ROUND_OFF = 1e-9


def _scaled(kind: str, s: float, x: float):
    """``make(kind)`` scaled by ``s`` and moved to ``x * s`` along the x axis."""
    shape = make(kind)
    fields = {k: np.asarray(v, dtype=float) * (1.0 if k == "rotation" else s) for k, v in shape.arrays().items()}
    fields = {k: v[0] for k, v in fields.items()}
    for k in ("center", "a", "b"):
        if k in fields:
            fields[k] = fields[k] + [x * s, 0.0, 0.0]
    return type(shape)(**fields)


@pytest.mark.parametrize("scale", EDGE_SCALES)
@pytest.mark.parametrize("kinds", ri.PAIR_KINDS, ids=lambda p: f"{p[0]}-{p[1]}")
def test_distances_scale_exactly_at_the_ends_of_the_domain(kinds, scale):
    a, b = kinds
    unit = ri.signed_distance(_scaled(a, 1.0, 0.0), _scaled(b, 1.0, 3.0))
    scaled = ri.signed_distance(_scaled(a, scale, 0.0), _scaled(b, scale, 3.0))
    assert scaled.distance / scale == pytest.approx(unit.distance, rel=ROUND_OFF)
    np.testing.assert_allclose(scaled.normal, unit.normal, atol=ROUND_OFF)


@pytest.mark.parametrize("build, field", [
    (lambda: ri.Sphere([1e155, 0.0, 0.0], 1.0), "center"),
    (lambda: ri.Ellipsoid(np.zeros(3), np.eye(3), [1e200, 1e200, 1e200]), "semi_axes"),
    (lambda: ri.Sphere(np.zeros(3), 1e-200), "radius"),
    (lambda: ri.Capsule(np.zeros(3), [0.0, 0.0, 1e60], 0.1), "b"),
    (lambda: ri.EllipticalCapsule(np.zeros(3), np.eye(3), [0.1, 0.1, 1e-60], 0.1), "semi_axes"),
    (lambda: ri.EllipticalCapsule(np.zeros(3), np.eye(3), [0.1, 0.1, 0.1], 1e60), "half_length"),
])
def test_magnitudes_outside_the_domain_are_refused(build, field):
    with pytest.raises(ValueError, match=f"^{field}: .*outside the supported domain"):
        build()


# ---------------------------------------------------------------------------------------------
# Immutability
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["sphere", "capsule", "ellipsoid", "elliptical_capsule"])
@pytest.mark.parametrize("n", [None, 3])
def test_a_shapes_arrays_cannot_be_made_writeable(kind, n):
    import pickle

    shape = make(kind, n)
    for copy in (shape, pickle.loads(pickle.dumps(shape)), shape[:2] if n else shape.as_batch(2)):
        for name, array in copy.arrays().items():
            exposed = [array, getattr(copy, name), array.base]
            for a in exposed:
                if isinstance(a, np.ndarray):
                    with pytest.raises(ValueError, match="WRITEABLE"):
                        a.setflags(write=True)
            with pytest.raises(ValueError, match="read-only"):
                array[...] = np.nan
    assert shape == make(kind, n)


# ---------------------------------------------------------------------------------------------
# The packed and indexed entry points
# ---------------------------------------------------------------------------------------------


def _volumes():
    return ri.distance.pack_volumes(make("sphere"), make("capsule"), make("ellipsoid"), make("elliptical_capsule"))


def test_indexed_pairs_agree_with_signed_distance():
    shapes = [make(k) for k in ("sphere", "capsule", "ellipsoid", "elliptical_capsule")]
    moved = [s.translated([0.0, 0.0, 1.0 + i]) for i, s in enumerate(shapes)]
    volumes = ri.distance.pack_volumes(*shapes, *moved)
    res = ri.distance.signed_distance_indexed(volumes, [0, 1, 2, 3], [4, 5, 6, 7])
    expected = [ri.signed_distance(a, b).distance for a, b in zip(shapes, moved, strict=True)]
    np.testing.assert_allclose(res.distance, expected, rtol=1e-12)


@pytest.mark.parametrize("ia, ib, message", [
    ([0.7], [1], "ia: expected integer indices"),
    ([0], [1.0], "ib: expected integer indices"),
    ([0, 1], [4, 1], "outside 0..3"),
    ([-1], [1], "outside 0..3"),
    ([0, 1], [1], "equal length"),
])
def test_bad_indices_are_refused(ia, ib, message):
    with pytest.raises(ValueError, match=message):
        ri.distance.signed_distance_indexed(_volumes(), ia, ib)


@pytest.mark.parametrize("row, column", [(2, 0), (3, 14), (0, 3)])
def test_non_finite_volumes_are_named(row, column):
    volumes = _volumes()
    volumes[row, column] = np.nan
    with pytest.raises(ValueError, match=f"volumes: row {row} must be finite"):
        ri.distance.signed_distance_indexed(volumes, [0, 1], [2, 3])


@pytest.mark.parametrize("column, value, message", [
    (3, -5.0, "row 0 ball radius must be > 0"),
    (5, 5.0, "row 2 rotation must be orthonormal"),
    (14, 0.0, "row 2 semi-axes must be at least"),
    (4, 0.5, "row 2 has_ellipsoid must be 0 or 1"),
    (20, -1.0, "row 2 half-length must be >= 0"),
])
def test_volume_rows_are_checked(column, value, message):
    from reference_impl._check import check_volumes

    volumes = _volumes()
    volumes[0 if column == 3 else 2, column] = value
    with pytest.raises(ValueError, match=f"volumes: {message}"):
        check_volumes(volumes)


def test_packed_batches_are_validated():
    A = ri.distance.pack(make("sphere", 3))
    B = ri.distance.pack(make("ellipsoid", 3))
    good = ri.distance.signed_distance_packed(A, B)
    np.testing.assert_allclose(good.distance, ri.signed_distance(make("sphere", 3), make("ellipsoid", 3)).distance)
    with pytest.raises(ValueError, match="mismatched batch sizes"):
        ri.distance.signed_distance_packed(A, ri.distance.pack(make("ellipsoid", 1)))
    with pytest.raises(ValueError, match="packed_b: arrays of different lengths"):
        ri.distance.signed_distance_packed(A, (*B[:5], B[5][:2]))
    nan_center = A[0].copy()
    nan_center[1, 0] = np.nan
    with pytest.raises(ValueError, match="packed_a: row 1 must be finite"):
        ri.distance.signed_distance_packed((nan_center, *A[1:]), B)
    with pytest.raises(ValueError, match="packed_a: array 3 must have shape"):
        ri.distance.signed_distance_packed((*A[:3], np.zeros((3, 9)), *A[4:]), B)
    with pytest.raises(ValueError, match="has_ellipsoid must be a bool array"):
        ri.distance.signed_distance_packed((*A[:2], np.zeros(3), *A[3:]), B)
