"""Bad input raises ``ValueError`` naming the field (and the offending value), one test per rule.

The rules of the public contract: NaN or inf anywhere, radius <= 0,
semi-axis <= 0, half_length < 0, a rotation that is not orthonormal with det +1 (within 1e-9),
wrong array shapes, mismatched batch sizes. Valid boundary values (half_length = 0, a = b,
rotations off by 1e-12) must be accepted.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import reference_impl as ri

C = np.array([0.1, -0.2, 0.3])
R = np.eye(3)
AXES = np.array([0.2, 0.1, 0.05])


def make(kind: str, **override):
    """A valid shape of ``kind`` with some fields replaced."""
    fields = {
        "sphere": {"center": C, "radius": 0.1},
        "capsule": {"a": C, "b": C + [0.0, 0.0, 0.2], "radius": 0.05},
        "ellipsoid": {"center": C, "rotation": R, "semi_axes": AXES},
        "elliptical_capsule": {"center": C, "rotation": R, "semi_axes": AXES, "half_length": 0.1},
    }[kind]
    fields.update(override)
    cls = {
        "sphere": ri.Sphere,
        "capsule": ri.Capsule,
        "ellipsoid": ri.Ellipsoid,
        "elliptical_capsule": ri.EllipticalCapsule,
    }[kind]
    return cls(**fields)


FIELDS = {
    "sphere": ("center", "radius"),
    "capsule": ("a", "b", "radius"),
    "ellipsoid": ("center", "rotation", "semi_axes"),
    "elliptical_capsule": ("center", "rotation", "semi_axes", "half_length"),
}
ALL_FIELDS = [(kind, field) for kind, names in FIELDS.items() for field in names]


def _valid_value(kind: str, field: str):
    return np.array(
        {
            "center": C,
            "a": C,
            "b": C + [0.0, 0.0, 0.2],
            "radius": 0.1,
            "rotation": R,
            "semi_axes": AXES,
            "half_length": 0.1,
        }[field],
        dtype=np.float64,
    )


_NUMBER = re.compile(r"[-+]?(?:inf|nan|\d+\.?\d*(?:e[-+]?\d+)?)", re.IGNORECASE)


def _shows_value(message: str, value: float) -> bool:
    """Whether a number equal to ``value`` (NaN matches NaN) appears in ``message``."""
    for token in _NUMBER.findall(message):
        number = float(token)
        if number == value or (np.isnan(value) and np.isnan(number)):
            return True
    return False


def _raises_naming(field: str, fn, *, value: float | None = None):
    """Assert ``fn()`` raises ValueError whose message names ``field`` (and shows ``value``)."""
    with pytest.raises(ValueError) as info:
        fn()
    message = str(info.value)
    assert field in message, f"message does not name the field {field!r}: {message!r}"
    if value is not None:
        shown = message.split(field, 1)[1]
        assert _shows_value(shown, value), f"message does not show the value {value!r}: {message!r}"
    return message


# -- valid boundary input ------------------------------------------------------------------------


@pytest.mark.parametrize("kind", list(FIELDS))
def test_valid_input_is_accepted(kind):
    shape = make(kind)
    assert shape.kind == kind


def test_boundary_values_are_valid():
    """half_length = 0, a = b and rotations within 1e-12 of orthonormal are legal."""
    ri.EllipticalCapsule(C, R, AXES, 0.0)
    ri.Capsule(C, C, 0.1)
    almost = R + 1e-12 * np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    ri.Ellipsoid(C, almost, AXES)


# -- NaN / inf -----------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("kind,field", ALL_FIELDS)
def test_non_finite_rejected(kind, field, bad):
    value = _valid_value(kind, field)
    value.flat[0] = bad
    _raises_naming(field, lambda: make(kind, **{field: value}), value=bad)


# -- sizes ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [0.0, -0.1])
@pytest.mark.parametrize("kind", ["sphere", "capsule"])
def test_radius_must_be_positive(kind, value):
    _raises_naming("radius", lambda: make(kind, radius=value), value=value)


@pytest.mark.parametrize("value", [0.0, -0.1])
@pytest.mark.parametrize("index", [0, 1, 2])
@pytest.mark.parametrize("kind", ["ellipsoid", "elliptical_capsule"])
def test_semi_axes_must_be_positive(kind, index, value):
    axes = AXES.copy()
    axes[index] = value
    _raises_naming("semi_axes", lambda: make(kind, semi_axes=axes), value=value)


def test_half_length_must_not_be_negative():
    _raises_naming("half_length", lambda: make("elliptical_capsule", half_length=-0.01), value=-0.01)


def test_batched_size_rule_applies_to_every_entry():
    radii = np.array([0.1, 0.2, -0.3])
    _raises_naming("radius", lambda: ri.Sphere(np.zeros((3, 3)), radii), value=-0.3)


# -- rotations -----------------------------------------------------------------------------------


def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize(
    "rotation",
    [
        np.diag([1.0, 1.0, 1.0 + 1e-6]),  # stretched
        _rz(0.3) + 1e-7 * np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),  # sheared
        2.0 * np.eye(3),
        np.zeros((3, 3)),
    ],
    ids=["stretched", "sheared", "scaled", "zero"],
)
@pytest.mark.parametrize("kind", ["ellipsoid", "elliptical_capsule"])
def test_rotation_must_be_orthonormal(kind, rotation):
    _raises_naming("rotation", lambda: make(kind, rotation=rotation))


@pytest.mark.parametrize(
    "rotation",
    [np.diag([1.0, 1.0, -1.0]), -np.eye(3), _rz(0.7)[:, [1, 0, 2]]],
    ids=["mirror-z", "point-reflection", "swapped-columns"],
)
@pytest.mark.parametrize("kind", ["ellipsoid", "elliptical_capsule"])
def test_rotation_must_have_det_plus_one(kind, rotation):
    assert np.allclose(rotation.T @ rotation, np.eye(3), rtol=0.0, atol=1e-15)  # orthonormal, det -1
    _raises_naming("rotation", lambda: make(kind, rotation=rotation))


def test_rotation_tolerance_is_1e_9():
    """1e-12 off orthonormal is accepted, 1e-8 off is rejected."""
    e = np.zeros((3, 3))
    e[0, 1] = 1.0
    ri.Ellipsoid(C, _rz(0.4) + 1e-12 * e, AXES)
    _raises_naming("rotation", lambda: ri.Ellipsoid(C, _rz(0.4) + 1e-8 * e, AXES))


def test_batched_rotation_rule_applies_to_every_entry():
    rots = np.stack([np.eye(3), _rz(0.2), np.diag([1.0, -1.0, 1.0])])
    _raises_naming("rotation", lambda: ri.Ellipsoid(np.zeros(3), rots, AXES))


# -- shapes of arrays ----------------------------------------------------------------------------

WRONG_SHAPES = {
    "center": [np.zeros(2), np.zeros(4), np.zeros((2, 4)), np.zeros((2, 3, 1)), np.float64(0.0)],
    "a": [np.zeros(2), np.zeros((3, 2))],
    "b": [np.zeros(4), np.zeros((1, 1, 3))],
    "radius": [np.full((2, 1), 0.1), np.full((1, 1, 1), 0.1)],
    "rotation": [np.eye(2), np.eye(4), np.zeros((3, 4)), np.eye(3).reshape(1, 1, 3, 3), np.ones(9)],
    "semi_axes": [np.ones(2), np.ones(4), np.ones((2, 2))],
    "half_length": [np.full((2, 1), 0.1)],
}


@pytest.mark.parametrize(
    "kind,field,value",
    [(k, f, v) for k, f in ALL_FIELDS for v in WRONG_SHAPES[f]],
    ids=lambda x: "x".join(map(str, np.shape(x))) or "scalar" if isinstance(x, np.ndarray) else str(x),
)
def test_wrong_array_shape_rejected(kind, field, value):
    _raises_naming(field, lambda: make(kind, **{field: value}))


def test_non_numeric_input_rejected():
    _raises_naming("center", lambda: ri.Sphere("origin", 0.1))
    _raises_naming("radius", lambda: ri.Sphere(C, "big"))


# -- batch sizes ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kind,override",
    [
        ("sphere", {"center": np.zeros((2, 3)), "radius": np.full(3, 0.1)}),
        ("capsule", {"a": np.zeros((2, 3)), "b": np.ones((3, 3))}),
        ("ellipsoid", {"center": np.zeros((2, 3)), "semi_axes": np.ones((4, 3))}),
        ("elliptical_capsule", {"rotation": np.stack([np.eye(3)] * 2), "half_length": np.full(5, 0.1)}),
    ],
)
def test_mismatched_batch_sizes_in_a_constructor(kind, override):
    message = _raises_naming(next(iter(override)), lambda: make(kind, **override))
    assert all(name in message for name in override), message


def test_mismatched_batch_sizes_in_signed_distance():
    """Two batches of different N are an error of ``signed_distance`` (kernel-dependent)."""
    A = ri.Sphere(np.zeros((2, 3)), np.full(2, 0.1))
    B = ri.Sphere(np.ones((3, 3)), np.full(3, 0.1))
    with pytest.raises(ValueError):
        ri.signed_distance(A, B)


# -- out=, the packed entry points --------------------------------------------------------------


def _capsules(n, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.uniform(-0.3, 0.3, (n, 3))
    return ri.Capsule(a, a + rng.uniform(-0.2, 0.2, (n, 3)), rng.uniform(0.02, 0.1, n))


def test_out_receives_the_result():
    A, B = _capsules(7, 1), _capsules(7, 2)
    out = ri.empty_result(7)
    res = ri.signed_distance(A, B, out=out)
    assert res is out
    fresh = ri.signed_distance(A, B)
    for x, y in zip(out, fresh, strict=True):
        assert np.array_equal(x, y)


@pytest.mark.parametrize("bad", [
    "not a result",
    ri.DistanceResult(np.empty(6), np.empty((6, 3)), np.empty((6, 3)), np.empty((6, 3))),
    ri.DistanceResult(np.empty(7), np.empty((7, 3), np.float32), np.empty((7, 3)), np.empty((7, 3))),
    ri.DistanceResult(np.empty(7), np.empty((3, 7)).T, np.empty((7, 3)), np.empty((7, 3))),
])
def test_out_must_match_the_batch(bad):
    with pytest.raises(ValueError, match="signed_distance: out"):
        ri.signed_distance(_capsules(7, 1), _capsules(7, 2), out=bad)


def test_out_arrays_must_not_overlap():
    shared = np.empty((7, 3))
    with pytest.raises(ValueError, match="overlap"):
        ri.signed_distance(_capsules(7, 1), _capsules(7, 2),
                           out=ri.DistanceResult(np.empty(7), shared, shared, np.empty((7, 3))))


def test_out_is_for_batches_only():
    with pytest.raises(ValueError, match="out is for batches"):
        ri.signed_distance(make("sphere"), make("capsule"), out=ri.empty_result(1))


@pytest.mark.parametrize("n", [-1, 2.5, True, "3"])
def test_empty_result_needs_a_count(n):
    with pytest.raises(ValueError, match="empty_result"):
        ri.empty_result(n)


def test_pack_posed_is_pack():
    """Posed arrays packed by pack_posed equal pack of the same shapes (the kernels' rows)."""
    rng = np.random.default_rng(3)
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    R = R * np.sign(np.linalg.det(R))
    ec = ri.EllipticalCapsule(C, R, AXES, 0.1)
    cap = make("capsule")
    sph = make("sphere")
    axis = cap.b - cap.a
    half = np.linalg.norm(axis) / 2
    zc = axis / (2 * half)
    Rc = np.linalg.qr(np.column_stack([np.cross(zc, [1, 0, 0]), np.cross(zc, np.cross(zc, [1, 0, 0])), zc]))[0]
    Rc[:, 2] = zc
    packed = ri.pack_posed(np.stack([ec.center, (cap.a + cap.b) / 2, sph.center]),
                           np.stack([R, Rc, np.eye(3)]), np.stack([AXES, np.ones(3), np.ones(3)]),
                           np.array([0.1, half, 0.0]), np.array([np.nan, 0.05, 0.1]),
                           np.array([True, False, False]), np.array([True, True, False]))
    for row, shape in enumerate((ec, cap, sph)):
        ref = ri.pack(shape)
        assert np.allclose(packed[0][row], ref[0][0], atol=1e-15)
        assert packed[1][row] == ref[1][0] and packed[2][row] == ref[2][0]
        assert np.allclose(packed[5][row], ref[5][0], atol=1e-15)
        if ref[2][0]:
            assert np.array_equal(packed[3][row], ref[3][0]) and np.array_equal(packed[4][row], ref[4][0])


def test_pack_posed_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="pack_posed"):
        ri.pack_posed(np.zeros((2, 3)), np.zeros((3, 3, 3)), np.ones((2, 3)), np.zeros(2), np.ones(2),
                      np.zeros(2, bool), np.zeros(2, bool))


def test_paper_packed_matches_the_paper_call():
    """The paper's packed entry gives the shape-based call's numbers, row by row, in both orders."""
    ec = ri.EllipticalCapsule(np.zeros((1, 3)), np.eye(3)[None], AXES[None], np.array([0.1]))
    cap = ri.Capsule(np.array([[0.4, 0.1, 0.0]]), np.array([[0.5, -0.2, 0.3]]), np.array([0.05]))
    sph = ri.Sphere(np.array([[0.0, 0.45, 0.1]]), np.array([0.07]))
    for A, B in ((ec, cap), (cap, ec), (sph, cap), (sph, ec)):
        ref = ri.paper.signed_distance(A, B)
        res = ri.paper.signed_distance_packed(ri.pack(A), ri.pack(B))
        for x, y in zip(res, ref, strict=True):
            assert np.allclose(x, y, atol=1e-14, rtol=0)


def test_paper_packed_refuses_two_elliptic_volumes():
    e = ri.pack(ri.Ellipsoid(np.zeros((2, 3)), np.stack([np.eye(3)] * 2), np.stack([AXES] * 2)))
    s = ri.pack(ri.Sphere(np.zeros((2, 3)), np.array([0.1, 0.1])))
    mixed = tuple(np.concatenate([x[:1], y[:1]]) for x, y in zip(s, e, strict=True))
    with pytest.raises(ValueError, match="row 1 pairs two elliptic volumes"):
        ri.paper.signed_distance_packed(mixed, e)
