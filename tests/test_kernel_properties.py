"""Hypothesis properties of the exact kernels, each over every pair type.

Tolerances scale with the shapes' size (1e-9 m up to 50 cm). Where an optimum need not be unique
(penetration, parallel faces, concentric bodies) a property asks for an *optimal* normal
(``g(normal) >= d - tol`` with the independent support-function objective :func:`oracle.g_value`)
and for valid witness points, never for one particular choice; exact equality of witnesses is
only asked where they are unique (separated pairs of strictly convex shapes).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from oracle import closest_points, g_value, shape_size, surface_residual
from pairgen import EQUIVALENCES, translate
from strategies import pairs, points, rotations, round_shapes, shapes, unit_vectors

import reference_impl as ri
from reference_impl import PAIR_KINDS
from reference_impl._kernels.one_ellipsoid import exhaustive_solve, fast_solve, h_value

KERNEL_TOL = 1e-9
PAIR_IDS = ["-".join(k) for k in PAIR_KINDS]
SMOOTH = ("sphere", "ellipsoid")  # strictly convex with unique witness points when separated


def tol(*shapes_) -> float:
    """1e-9 m for shapes up to 50 cm, growing linearly with the largest shape."""
    return KERNEL_TOL * max(1.0, max(float(np.max(shape_size(s))) for s in shapes_) / 0.5)


def sd(A, B):
    return ri.signed_distance(A, B)


def assert_witnesses_valid(A, B, res, eps: float):
    """Witness consistency: finite, |normal| = 1, point_b - point_a = d normal, points on the surfaces,
    normal optimal."""
    d = float(res.distance)
    pa, pb, n = (np.asarray(x, dtype=np.float64) for x in (res.point_a, res.point_b, res.normal))
    assert np.isfinite(d) and np.all(np.isfinite(pa)) and np.all(np.isfinite(pb)) and np.all(np.isfinite(n))
    assert abs(np.linalg.norm(n) - 1.0) <= 1e-12, f"|normal| = {np.linalg.norm(n)!r}"
    assert abs(np.linalg.norm(pb - pa) - abs(d)) <= eps, "|point_b - point_a| != |d|"
    assert np.linalg.norm(pb - pa - d * n) <= eps, "point_b - point_a is not d * normal"
    assert surface_residual(A, pa)[0] <= eps, f"point_a is {surface_residual(A, pa)[0]:.3g} m off A's surface"
    assert surface_residual(B, pb)[0] <= eps, f"point_b is {surface_residual(B, pb)[0]:.3g} m off B's surface"
    assert g_value(A, B, n) >= d - eps, f"normal not optimal: g(normal) = {g_value(A, B, n)!r} < d = {d!r}"


# -- symmetry ------------------------------------------------------------------------------------


@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=PAIR_IDS)
@given(data=st.data())
def test_symmetry(kinds, data):
    """d(A, B) = d(B, A); the swapped result's points and negated normal are witnesses of (A, B)."""
    A, B = data.draw(pairs(*kinds))
    eps = tol(A, B)
    ab, ba = sd(A, B), sd(B, A)
    assert abs(ab.distance - ba.distance) <= eps
    assert surface_residual(A, ba.point_b)[0] <= eps and surface_residual(B, ba.point_a)[0] <= eps
    assert g_value(A, B, -np.asarray(ba.normal)) >= ab.distance - eps
    if kinds[0] in SMOOTH and kinds[1] in SMOOTH and ab.distance > 1e-6:
        assert np.allclose(ba.point_a, ab.point_b, rtol=0.0, atol=1e-6)
        assert np.allclose(ba.point_b, ab.point_a, rtol=0.0, atol=1e-6)
        assert np.allclose(ba.normal, -np.asarray(ab.normal), rtol=0.0, atol=1e-6)


# -- reparametrisations of the same body ---------------------------------------------------------


def reversed_form(shape):
    """The same body with different parameters: a capsule's segment reversed, an ellipsoidal body's
    frame turned by 180 degrees about its local x axis (axis z -> -z)."""
    flip = np.diag([1.0, -1.0, -1.0])
    if shape.kind == "sphere":
        return ri.Sphere(shape.center, shape.radius)
    if shape.kind == "capsule":
        return ri.Capsule(shape.b, shape.a, shape.radius)
    if shape.kind == "ellipsoid":
        return ri.Ellipsoid(shape.center, shape.rotation @ flip, shape.semi_axes)
    return ri.EllipticalCapsule(shape.center, shape.rotation @ flip, shape.semi_axes, shape.half_length)


@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=PAIR_IDS)
@given(data=st.data())
def test_reversal_changes_nothing(kinds, data):
    """Reversing a capsule's segment (or an elliptical capsule's axis) does not change the answer."""
    A, B = data.draw(pairs(*kinds))
    eps = tol(A, B)
    base = sd(A, B)
    for A2, B2 in ((reversed_form(A), B), (A, reversed_form(B)), (reversed_form(A), reversed_form(B))):
        res = sd(A2, B2)
        assert abs(res.distance - base.distance) <= eps
        assert_witnesses_valid(A2, B2, res, eps)


@pytest.mark.parametrize("half", [2.2251e-316, 5e-324, 1e-200, 1e-160])
def test_a_vanishing_segment_on_a_capsules_axis_gets_an_exact_normal(half):
    """A capsule whose segment is a few subnormals long, its centre on another capsule's axis: the
    normal is perpendicular to that axis to rounding (a cross product among the subnormals carries too
    few bits: it was 1.5e-8 off, and ``g(normal)`` fell 2.5e-9 m short of the depth), in both orders."""
    A = ri.Capsule(a=[-1 / 6, -1 / 6, 13 / 12], b=[1 / 6, 1 / 6, 11 / 12], radius=0.25)
    B = ri.Capsule(a=[0.0, -half, 1.0], b=[0.0, half, 1.0], radius=0.25)
    for X, Y in ((A, B), (B, A), (reversed_form(A), B)):
        res = sd(X, Y)
        assert abs(res.distance + 0.5) <= 1e-15
        assert_witnesses_valid(X, Y, res, 1e-14)


# -- a walk that cycles ---------------------------------------------------------------------------


@pytest.mark.parametrize("half_length", [5e-10, 1e-12])
@pytest.mark.parametrize("tilt", [4e-8, 1e-6])
def test_a_tiny_capsule_at_the_centre_keeps_its_witnesses(half_length, tilt):
    """A capsule far shorter than the ellipsoid, at its centre and tilted a little off its long axis:
    the optimum lies in an open region a hair's breadth from the capsule's kink circle, and the
    active-set walk cycles between the two. The circle's direction there passes the value
    certificate; only the exact answer keeps ``point_b - point_a = d normal``."""
    R = np.array([[0.6, 0.0, 0.8], [0.0, 1.0, 0.0], [-0.8, 0.0, 0.6]])
    axis = R @ np.array([tilt, 0.0, 1.0]) / np.hypot(tilt, 1.0)
    centre = np.array([0.0, 0.0, 1.0])
    A = ri.Capsule(centre + half_length * axis, centre - half_length * axis, 0.25)
    for B in (ri.EllipticalCapsule(centre, R, [0.125, 0.25, 0.25], 0.0), ri.Ellipsoid(centre, R, [0.125, 0.25, 0.25])):
        for X, Y in ((A, B), (B, A)):
            res = sd(X, Y)
            assert abs(res.distance + 0.375) <= KERNEL_TOL
            assert_witnesses_valid(X, Y, res, KERNEL_TOL)


def test_a_walk_that_does_not_settle_still_bounds_the_minimum():
    """The same problem in the ellipsoid's frame, straight to the one-ellipsoid fast path: it refuses,
    and the value it returns is that of its last direction, so at least the minimum (the two-ellipsoid
    inner bodies read it to rule a body out without the exhaustive search)."""
    problem = (0.0, 0.0, 0.0, 0.25, 0.125, 0.25, 0.25, 0.0, 2e-17, 0.0, -5e-10)
    ok, hv, u0, u1, u2, _xi1, _xi2 = fast_solve(*problem)
    assert not ok
    assert abs(np.linalg.norm([u0, u1, u2]) - 1.0) <= 1e-15
    assert hv == h_value(u0, u1, u2, *problem)
    assert hv >= exhaustive_solve(*problem)[0] - 1e-16


# -- rigid motions -------------------------------------------------------------------------------


def moved(shape, Q: np.ndarray, t: np.ndarray):
    """The shape under the rigid motion x -> Q x + t."""
    if shape.kind == "sphere":
        return ri.Sphere(Q @ shape.center + t, shape.radius)
    if shape.kind == "capsule":
        return ri.Capsule(Q @ shape.a + t, Q @ shape.b + t, shape.radius)
    if shape.kind == "ellipsoid":
        return ri.Ellipsoid(Q @ shape.center + t, Q @ shape.rotation, shape.semi_axes)
    return ri.EllipticalCapsule(Q @ shape.center + t, Q @ shape.rotation, shape.semi_axes, shape.half_length)


@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=PAIR_IDS)
@given(data=st.data())
def test_rigid_motion_invariance(kinds, data):
    A, B = data.draw(pairs(*kinds))
    Q = data.draw(rotations())
    t = data.draw(points(1.0))
    A2, B2 = moved(A, Q, t), moved(B, Q, t)
    eps = tol(A, B)
    base, res = sd(A, B), sd(A2, B2)
    assert abs(res.distance - base.distance) <= eps
    assert_witnesses_valid(A2, B2, res, eps)
    assert g_value(A2, B2, Q @ np.asarray(base.normal)) >= res.distance - eps  # the moved normal is optimal
    if kinds[0] in SMOOTH and kinds[1] in SMOOTH and base.distance > 1e-6:
        assert np.allclose(res.point_a, Q @ base.point_a + t, rtol=0.0, atol=1e-6)
        assert np.allclose(res.normal, Q @ base.normal, rtol=0.0, atol=1e-6)


# -- translations --------------------------------------------------------------------------------


@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=PAIR_IDS)
@given(data=st.data())
def test_lipschitz_under_translation(kinds, data):
    """|d(A, B + t) - d(A, B)| <= |t|."""
    A, B = data.draw(pairs(*kinds))
    t = data.draw(unit_vectors()) * data.draw(st.floats(0.0, 0.3, allow_nan=False))
    eps = tol(A, B)
    d0 = sd(A, B).distance
    d1 = sd(A, translate(B, t)).distance
    assert abs(d1 - d0) <= np.linalg.norm(t) + 2 * eps


@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=PAIR_IDS)
@given(data=st.data())
def test_translation_along_the_normal(kinds, data):
    """Moving B by ``-d * normal`` makes the shapes touch; moving a separated B further out along
    the normal by s raises d by exactly s."""
    A, B = data.draw(pairs(*kinds))
    eps = tol(A, B)
    res = sd(A, B)
    n = np.asarray(res.normal)
    touching = sd(A, translate(B, -res.distance * n)).distance
    assert abs(touching) <= 2 * eps, f"after moving B by -d*normal: d = {touching!r} (was {res.distance!r})"
    if res.distance > 0:
        s = data.draw(st.floats(0.0, 0.3, allow_nan=False))
        assert abs(sd(A, translate(B, s * n)).distance - (res.distance + s)) <= 2 * eps


# -- inflation -----------------------------------------------------------------------------------


def inflated(shape, delta: float):
    """A round shape (sphere, capsule, or an ellipsoid / elliptical capsule with a = b = c) grown by delta."""
    if shape.kind == "sphere":
        return ri.Sphere(shape.center, shape.radius + delta)
    if shape.kind == "capsule":
        return ri.Capsule(shape.a, shape.b, shape.radius + delta)
    axes = np.asarray(shape.semi_axes) + delta
    if shape.kind == "ellipsoid":
        return ri.Ellipsoid(shape.center, shape.rotation, axes)
    return ri.EllipticalCapsule(shape.center, shape.rotation, axes, shape.half_length)


@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=PAIR_IDS)
@given(data=st.data())
def test_exact_inflation(kinds, data):
    """Growing the radius of a round A by delta lowers d by exactly delta (penetration included).

    For ellipsoid and elliptical-capsule A the round case (a = b = c) is used: an ellipsoid grown
    on every semi-axis is a Minkowski sum with a ball only when it is a sphere.
    """
    A, B = data.draw(pairs(*kinds, round_a=True))
    delta = data.draw(st.floats(0.0, 0.1, allow_nan=False))
    A2 = inflated(A, delta)
    eps = tol(A2, B)
    assert abs(sd(A2, B).distance - (sd(A, B).distance - delta)) <= 2 * eps
    assert abs(sd(B, A2).distance - (sd(B, A).distance - delta)) <= 2 * eps


# -- witnesses -----------------------------------------------------------------------------------


@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=PAIR_IDS)
@given(data=st.data())
def test_witness_consistency(kinds, data):
    A, B = data.draw(pairs(*kinds))
    assert_witnesses_valid(A, B, sd(A, B), tol(A, B))


# -- sign vs an independent overlap test ---------------------------------------------------------


@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=PAIR_IDS)
@settings(max_examples=max(10, settings.default.max_examples // 2))
@given(data=st.data())
def test_sign_agrees_with_overlap_test(kinds, data):
    """Where |d| > 1e-6 the sign matches a primal closest-point search (:func:`oracle.closest_points`):
    penetrating pairs have a common point, separated pairs do not, and the kernel never reports a
    gap larger than two feasible points' distance."""
    A, B = data.draw(pairs(*kinds))
    d = float(sd(A, B).distance)
    assume(abs(d) > 1e-6)
    gap = float(closest_points(A, B)[0][0])
    if d < 0:
        assert gap <= 1e-9, f"kernel says penetrating (d = {d!r}) but the closest-point search finds a gap {gap!r}"
    else:
        assert gap > 0.5 * d, f"kernel says separated (d = {d!r}) but the closest-point search reaches {gap!r}"
        assert d <= gap + 1e-9, f"kernel gap {d!r} exceeds the distance {gap!r} of two feasible points"


# -- equivalent forms ----------------------------------------------------------------------------


def _equivalent(name: str, draw):
    c = draw(points(0.8))
    r = draw(st.floats(0.005, 0.25, allow_nan=False))
    R = draw(rotations())
    if name == "zero-length capsule == sphere":
        return ri.Capsule(c, c, r), ri.Sphere(c, r), c
    if name == "half_length=0 elliptical capsule == ellipsoid":
        axes = np.array([r, draw(st.floats(0.005, 0.25)), draw(st.floats(0.005, 0.25))])
        return ri.EllipticalCapsule(c, R, axes, 0.0), ri.Ellipsoid(c, R, axes), c
    if name == "a=b=c elliptical capsule == capsule":
        h = draw(st.floats(0.0, 0.25, allow_nan=False))
        return ri.EllipticalCapsule(c, R, [r, r, r], h), ri.Capsule(c - h * R[:, 2], c + h * R[:, 2], r), c
    if name == "a=b=c ellipsoid == sphere":
        return ri.Ellipsoid(c, R, [r, r, r]), ri.Sphere(c, r), c
    raise ValueError(name)



@pytest.mark.parametrize("other", ("sphere", "capsule", "ellipsoid", "elliptical_capsule"))
@pytest.mark.parametrize("name", EQUIVALENCES)
@given(data=st.data())
def test_equivalent_forms(name, other, data):
    special, plain, c = _equivalent(name, data.draw)
    offset = data.draw(unit_vectors()) * data.draw(st.floats(0.0, 0.6, allow_nan=False))
    X = data.draw(shapes(other, c + offset))
    eps = tol(special, X)
    for first in (True, False):
        rs = sd(special, X) if first else sd(X, special)
        rp = sd(plain, X) if first else sd(X, plain)
        assert abs(rs.distance - rp.distance) <= 2 * eps
        pair = (special, X) if first else (X, special)
        assert_witnesses_valid(*pair, rs, eps)


@pytest.mark.parametrize("kind", ("ellipsoid", "elliptical_capsule"))
@given(data=st.data())
def test_round_shapes_are_what_they_claim(kind, data):
    """Sanity of the inflation strategy: a round ellipsoidal body equals its circular counterpart."""
    A = data.draw(round_shapes(kind))
    X = data.draw(shapes("sphere"))
    if kind == "ellipsoid":
        plain = ri.Sphere(A.center, A.semi_axes[0])
    else:
        z = A.rotation[:, 2]
        plain = ri.Capsule(A.center - A.half_length * z, A.center + A.half_length * z, A.semi_axes[0])
    assert abs(sd(A, X).distance - sd(plain, X).distance) <= 2 * tol(A, X)
