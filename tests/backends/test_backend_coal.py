"""coal adapters: closed-form agreement, conventions, and every known trap (coal 3.0.3 when written)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

coal = pytest.importorskip("coal")

from scipy.spatial.transform import Rotation  # noqa: E402

import reference_impl as ri  # noqa: E402
from scabench.backends import (  # noqa: E402
    NoSignedDistance,
    Unsupported,
    coal_backend,  # noqa: E402
    get_backend,
)
from scabench.backends.coal_backend import _bvh  # noqa: E402
from scabench.backends.tessellation import LEVEL_ORDER, tessellate  # noqa: E402
from scabench.geometry import frame_from_axis  # noqa: E402

from ._oracle import assert_convention, closed_form, oracle, random_pair, sampled_outcomes, tessellated_answers  # noqa: E402

DBL_MAX = sys.float_info.max
GJK_TOLERANCE = coal.DistanceRequest().gjk_tolerance  # 1e-6
EPA_TOLERANCE = coal.DistanceRequest().epa_tolerance  # 1e-6


def euler(degrees):
    return Rotation.from_euler("xyz", degrees, degrees=True).as_matrix()


def raw(g1, T1, g2, T2, *, result=None, **request):
    req = coal.DistanceRequest()
    for k, v in request.items():
        setattr(req, k, v)
    result = coal.DistanceResult() if result is None else result
    d = coal.distance(g1, T1, g2, T2, req, result)
    return d, result


def T(t, R=None):
    return coal.Transform3s(np.eye(3) if R is None else np.asarray(R), np.asarray(t, dtype=np.float64))


# --- agreement with closed forms -------------------------------------------------------------

def test_special_capsule_configurations_match_the_closed_form():
    backend = get_backend("coal")
    A = ri.Capsule([0, 0, -0.2], [0, 0, 0.2], 0.04)
    cases = {
        "parallel": ri.Capsule([0.07, 0, -0.1], [0.07, 0, 0.3], 0.04),
        "coaxial": ri.Capsule([0, 0, 0.25], [0, 0, 0.5], 0.04),
        "crossing": ri.Capsule([-0.2, 0.01, 0], [0.2, 0.01, 0], 0.03),
        "degenerate": ri.Capsule([0.05, 0.05, 0.1], [0.05, 0.05, 0.1], 0.02),
    }
    for name, B in cases.items():
        assert backend.distance(A, B).distance == pytest.approx(closed_form(A, B), abs=1e-12), name


@pytest.mark.parametrize("pair", [("sphere", "ellipsoid"), ("capsule", "ellipsoid"), ("ellipsoid", "ellipsoid")])
def test_ellipsoid_pairs_within_the_gjk_and_epa_tolerances(pair, rng):
    for A, B, exact, res in sampled_outcomes(get_backend("coal"), pair, rng, 8, exact=oracle):
        tol = 2 * GJK_TOLERANCE if exact > 0 else 50 * EPA_TOLERANCE
        assert abs(res.distance - exact) < tol, (exact, res.distance)
        assert_convention(res, A, B, atol=1e-9, surface_atol=1e-5)
        assert np.sign(res.distance) == np.sign(exact)


def test_tighter_gjk_tolerance_tightens_separated_ellipsoids(rng):
    loose, tight = get_backend("coal"), get_backend("coal", gjk_tolerance=1e-10)
    for _ in range(5):
        A, B = random_pair("ellipsoid", "ellipsoid", rng, gap_range=(0.01, 0.1))
        exact = oracle(A, B)
        assert abs(tight.distance(A, B).distance - exact) < 1e-8
        assert abs(loose.distance(A, B).distance - exact) < 2 * GJK_TOLERANCE


def test_zero_length_capsule_equals_sphere():
    backend = get_backend("coal")
    cap = ri.Capsule([0.1, 0.0, 0.0], [0.1, 0.0, 0.0], 0.05)
    sph = ri.Sphere([0.1, 0.0, 0.0], 0.05)
    other = ri.Ellipsoid([0.25, 0.05, 0.0], frame_from_axis(np.array([0.0, 0.6, 0.8])), [0.1, 0.06, 0.04])
    assert backend.distance(cap, other).distance == backend.distance(sph, other).distance


def test_elliptical_capsule_is_unsupported_with_the_reason():
    ec = ri.EllipticalCapsule([0, 0, 0], np.eye(3), [0.17, 0.12, 0.1], 0.2)
    out = get_backend("coal").distance(ri.Sphere([1, 0, 0], 0.1), ec)
    assert isinstance(out, Unsupported)
    assert out.reason == "no elliptical capsule primitive in coal; see coal-mesh / coal-hull"


def test_nearest_points_and_normal_conventions():
    """coal: getNearestPoint1 on o1, 2 on o2 (world), normal from o1 to o2, p2 - p1 = d * normal."""
    R = euler([20, 30, 40])
    for offset in (0.35, 0.15):  # separated, penetrating
        d, res = raw(coal.Ellipsoid(0.12, 0.08, 0.05), T([0.1, 0.2, 0.3], R),
                     coal.Capsule(0.04, 0.2), T([0.1 + offset, 0.2, 0.3]))
        p1, p2, n = res.getNearestPoint1(), res.getNearestPoint2(), res.normal
        assert np.allclose(p2 - p1, d * n, rtol=0.0, atol=1e-9)
        assert n[0] > 0.9
    A = ri.Ellipsoid([0.1, 0.2, 0.3], R, [0.12, 0.08, 0.05])
    B = ri.Capsule([0.2, 0.2, 0.2], [0.2, 0.2, 0.4], 0.04)
    res = get_backend("coal").distance(A, B)
    assert res.distance < 0 and res.normal[0] > 0.9
    assert_convention(res, A, B, atol=1e-9, surface_atol=1e-6)


# --- traps -----------------------------------------------------------------------------------

EPA_FAILURES = {
    # ellipsoid-capsule, body-sized, epa_tolerance = 1e-8
    "ellipsoid-capsule 1e-8": (
        1e-8, ri.Ellipsoid([0, 0, 0], euler([67, 116, 114]), [0.117, 0.195, 0.075]),
        ri.Capsule(np.array([-0.111, -0.04, 0.015]) - 0.191 * euler([248, 260, 180])[:, 2],
                   np.array([-0.111, -0.04, 0.015]) + 0.191 * euler([248, 260, 180])[:, 2], 0.0615)),
    # ellipsoid-ellipsoid, metre-sized, epa_tolerance = 1e-8
    "ellipsoid-ellipsoid 1e-8 (m)": (
        1e-8, ri.Ellipsoid([0, 0, 0], euler([62, 121, 270]), [1.749, 1.011, 1.605]),
        ri.Ellipsoid([-1.239, 0.65, 0.456], euler([220, 194, 130]), [0.604, 0.588, 1.66])),
    # ellipsoid-ellipsoid, body-sized, epa_tolerance = 1e-9
    "ellipsoid-ellipsoid 1e-9": (
        1e-9, ri.Ellipsoid([0, 0, 0], euler([134, 218, 16]), [0.179, 0.101, 0.138]),
        ri.Ellipsoid([0.004, 0.037, 0.174], euler([128, 255, 209]), [0.119, 0.191, 0.144])),
}


@pytest.mark.parametrize("case", list(EPA_FAILURES))
def test_trap_epa_returns_minus_dbl_max_with_small_epa_tolerance(case):
    eps, A, B = EPA_FAILURES[case]
    ga, fa = coal_backend._primitive(A)
    gb, fb = coal_backend._primitive(B)
    d, res = raw(ga, coal_backend._transform(fa), gb, coal_backend._transform(fb), epa_tolerance=eps)
    assert d == -DBL_MAX  # -1.797e308, reproduced in coal 3.0.3
    assert np.max(np.abs(res.getNearestPoint1())) > 1e300
    out = get_backend("coal", epa_tolerance=eps).distance(A, B)
    assert isinstance(out, NoSignedDistance) and out.code == "solver_failure" and out.raw_distance == -DBL_MAX
    assert "epa_tolerance" in out.reason
    good = get_backend("coal").distance(A, B)  # the default tolerance answers
    assert good.distance < 0
    if A.semi_axes.max() < 1.0:  # the oracle is tuned for body-sized shapes
        assert good.distance == pytest.approx(oracle(A, B), abs=50 * EPA_TOLERANCE)


def test_trap_epa_failure_detection_on_injected_values(monkeypatch):
    """The detection does not depend on reproducing the failure: inject -DBL_MAX, NaN, garbage."""
    backend = get_backend("coal")
    A, B = ri.Sphere([0, 0, 0], 0.1), ri.Sphere([0.15, 0, 0], 0.1)

    class Fake:
        def __init__(self, p1):
            self.p1 = np.array(p1, dtype=float)
            self.normal = np.array([1.0, 0, 0])

        def getNearestPoint1(self):
            return self.p1

        def getNearestPoint2(self):
            return np.array([0.05, 0, 0])

    for value, p1, code in ((-DBL_MAX, [6.9e307, 0, 0], "solver_failure"),
                            (float("nan"), [0.1, 0, 0], "solver_failure"),
                            (-0.05, [5.0, 0, 0], "invalid_output")):
        monkeypatch.setattr(type(backend), "_query", lambda self, *a, v=value, p=p1: (v, Fake(p)))
        out = backend.distance(A, B)
        assert isinstance(out, NoSignedDistance) and out.code == code, (value, out)


def test_trap_reused_result_keeps_the_smallest_distance_on_the_gjk_path():
    e = coal.Ellipsoid(0.5, 0.4, 0.3)
    result = coal.DistanceResult()
    d_near, _ = raw(e, T([0, 0, 0]), e, T([1.2, 0, 0]), result=result)
    d_far, _ = raw(e, T([0, 0, 0]), e, T([3.0, 0, 0]), result=result)
    assert d_near == pytest.approx(0.2, abs=1e-6) and d_far == pytest.approx(2.0, abs=1e-6)
    assert result.min_distance == pytest.approx(0.2, abs=1e-6)  # the result object is stale
    backend = get_backend("coal")
    E = ri.Ellipsoid([0, 0, 0], np.eye(3), [0.5, 0.4, 0.3])
    backend.distance(E, ri.Ellipsoid([1.2, 0, 0], np.eye(3), [0.5, 0.4, 0.3]))
    far = backend.distance(E, ri.Ellipsoid([3.0, 0, 0], np.eye(3), [0.5, 0.4, 0.3]))
    assert far.distance == pytest.approx(2.0, abs=1e-6)


def test_trap_bvh_bvh_is_zero_on_penetration_and_the_hull_is_signed():
    A, B = ri.Sphere([0, 0, 0], 0.1), ri.Sphere([0.15, 0, 0], 0.1)
    ta, tb = tessellate(A, "medium"), tessellate(B, "medium")
    d, res = raw(_bvh(ta.mesh), T(ta.frame.translation), _bvh(tb.mesh), T(tb.frame.translation))
    assert d == 0.0
    assert abs(np.linalg.norm(res.normal) - 1.0) > 0.5  # no normal (zero or uninitialised memory)
    out = get_backend("coal-mesh").distance(A, B)
    assert isinstance(out, NoSignedDistance) and out.code == "bvh_penetration"
    hull = get_backend("coal-hull").distance(A, B)
    assert hull.distance == pytest.approx(-0.05, abs=ta.hausdorff + tb.hausdorff + 1e-6)


def test_trap_shape_fully_inside_a_mesh_is_flagged():
    ec = ri.EllipticalCapsule([0, 0, 0], euler([10, 20, 30]), [0.17, 0.12, 0.1], 0.2)
    inner = ri.Capsule([0.0, 0.0, -0.05], [0.0, 0.02, 0.05], 0.02)
    ta, tb = tessellate(ec, "medium"), tessellate(inner, "medium")
    d, _ = raw(_bvh(ta.mesh), coal_backend._transform(ta.frame), _bvh(tb.mesh), coal_backend._transform(tb.frame))
    assert d > 0.01  # positive: the triangle soup has no inside
    out = get_backend("coal-mesh").distance(ec, inner)
    assert isinstance(out, NoSignedDistance) and out.code == "contained"
    assert get_backend("coal-mesh").distance(inner, ec).code == "contained"
    hull = get_backend("coal-hull@fine").distance(ec, inner)
    assert hull.distance == pytest.approx(oracle(ec, inner), abs=2e-3) and hull.distance < -0.1


def test_options_are_validated():
    with pytest.raises(ValueError, match="gjk_max_iterations"):
        get_backend("coal", gjk_max_iterations=0)
    backend = get_backend("coal", gjk_variant="NesterovAcceleration", epa_tolerance=1e-7)
    assert backend.info["request"]["gjk_variant"] == "NesterovAcceleration"
    assert backend.info["request"]["epa_tolerance"] == 1e-7


# --- tessellated backends converge -----------------------------------------------------------

@pytest.mark.parametrize("pair", [("sphere", "capsule"), ("elliptical_capsule", "elliptical_capsule"),
                                  ("capsule", "elliptical_capsule")])
def test_mesh_and_hull_errors_shrink_and_stay_within_the_hausdorff_bound(pair):
    rng = np.random.default_rng(11)
    A, B = random_pair(*pair, rng, gap_range=(0.02, 0.05))
    exact = closed_form(A, B) if set(pair) <= {"sphere", "capsule"} else oracle(A, B)
    for kind in ("coal-mesh", "coal-hull"):
        errors = []
        for distance, info in tessellated_answers(kind, A, B, LEVEL_ORDER[:3]):
            assert exact - 2 * GJK_TOLERANCE <= distance <= exact + info["hausdorff_a"] + info["hausdorff_b"]
            errors.append(distance - exact)
        # nested levels: non-increasing, strictly better from coarse to fine
        assert errors[0] >= errors[1] - 2e-6 and errors[1] >= errors[2] - 2e-6 and errors[0] > errors[2], (kind, errors)


def test_hull_penetration_error_shrinks_too():
    A = ri.Ellipsoid([0, 0, 0], euler([10, 20, 30]), [0.12, 0.08, 0.06])
    B = ri.EllipticalCapsule([0.15, 0.05, 0.02], euler([70, 10, 40]), [0.08, 0.05, 0.04], 0.1)
    exact = oracle(A, B)
    assert exact < 0
    errors = [get_backend(f"coal-hull@{lv}").distance(A, B).distance - exact for lv in LEVEL_ORDER[:3]]
    assert all(e > -50 * EPA_TOLERANCE for e in errors)  # inscribed hulls: never deeper
    assert errors[0] >= errors[1] - 1e-5 and errors[1] >= errors[2] - 1e-5 and errors[0] > errors[2]


def test_characterisation_deep_hull_penetration_needs_more_epa_iterations():
    """Concentric spheres as medium hulls: coal's default epa_max_iterations (64) stops 5.4 mm short.

    The hull's depth is bracketed by the exact one: -0.125 <= sd <= -0.125 + 2 H; FCL and coal with
    256 iterations land there, coal's default does not (and reports no failure).
    """
    A = B = ri.Sphere([0, 0, 0], 0.0625)
    h = tessellate(A, "medium").hausdorff
    deep = get_backend("coal-hull@medium", epa_max_iterations=256).distance(A, B).distance
    assert -0.125 <= deep <= -0.125 + 2 * h
    default = get_backend("coal-hull@medium").distance(A, B).distance
    assert default > -0.125 + 2 * h + 5e-3
