"""python-fcl adapters: agreement with closed forms, conventions, and every known trap.

Library behaviour is shown on raw python-fcl calls ("trap" tests) next to what the adapter
makes of it. Versions: see ``fcl_backend.library_version()`` (python-fcl 0.7.0.11 when written).
"""

from __future__ import annotations

import numpy as np
import pytest

fcl = pytest.importorskip("fcl")

import reference_impl as ri  # noqa: E402
from scabench.backends import NoSignedDistance, Unsupported, get_backend  # noqa: E402
from scabench.backends.fcl_backend import _bvh  # noqa: E402
from scabench.backends.tessellation import LEVEL_ORDER, tessellate  # noqa: E402
from scabench.geometry import frame_from_axis  # noqa: E402

from ._oracle import assert_convention, closed_form, oracle, random_pair, sampled_outcomes, tessellated_answers  # noqa: E402

#: FCL's GJK/EPA (libccd) tolerance is fixed at 1e-6 and not settable from python-fcl; measured
#: errors on body-sized capsule pairs reach ~3e-5 m.
GJK_ATOL = 1e-4
#: Near contact (|d| ~ 1e-12) FCL's signed path returns coincident witness points up to ~2e-4 m
#: inside the shapes while the distance itself is right.
WITNESS_ATOL = 1e-3
#: Penetrations shallower than this (m) may come back as touching from FCL's signed path.
SHALLOW = 2e-3


def raw(g1, t1, g2, t2, *, signed=True, result=None, solver=fcl.GJKSolverType.GST_LIBCCD):
    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=signed,
                                  gjk_solver_type=solver)
    result = fcl.DistanceResult() if result is None else result
    d = fcl.distance(fcl.CollisionObject(g1, t1), fcl.CollisionObject(g2, t2), request, result)
    return d, result


def tf(t, R=None):
    return fcl.Transform(np.eye(3) if R is None else R, np.asarray(t, dtype=np.float64))


# --- agreement with closed forms -------------------------------------------------------------

@pytest.mark.parametrize("pair", [("capsule", "capsule"), ("sphere", "capsule"), ("sphere", "sphere")])
def test_unsigned_request_is_analytic_where_it_answers(pair, rng):
    """fcl-unsigned: exact (1e-12) whenever it returns a distance; the rest is flagged, never 0."""
    answered = 0
    for A, B, exact, res in sampled_outcomes(get_backend("fcl-unsigned"), pair, rng, 25):
        if isinstance(res, NoSignedDistance):
            assert exact < 0 and res.code == "unsigned_sentinel" and pair != ("capsule", "capsule")
            continue
        answered += 1
        assert res.distance == pytest.approx(exact, abs=1e-12)
        assert_convention(res, A, B, atol=1e-12, surface_atol=1e-12)
    assert answered >= 10


@pytest.mark.parametrize("pair", [("capsule", "capsule"), ("sphere", "capsule"), ("sphere", "sphere")])
def test_signed_request_goes_through_gjk_epa(pair, rng):
    errors = []
    for A, B, exact, res in sampled_outcomes(get_backend("fcl"), pair, rng, 25):
        assert_convention(res, A, B, atol=GJK_ATOL, surface_atol=WITNESS_ATOL)
        if -SHALLOW < exact < 0 and abs(res.distance) < 1e-9:
            continue  # the shallow-penetration sign error, see the characterisation test below
        errors.append(abs(res.distance - exact))
    assert max(errors) < GJK_ATOL


def test_characterisation_fcl_shallow_penetration_reported_as_touching():
    """FCL's signed path reports this 0.32 mm sphere-sphere penetration as +4e-13.

    A sweep of 2000 random sphere pairs penetrating by 0-2 mm finds ~7 % reported >= 0, up to
    1.15 mm deep; coal gets every one right to 1e-15.
    """
    u = np.array([-0.0439, -0.092, 0.0282])
    u /= np.linalg.norm(u)
    A = ri.Sphere([0.0, 0.0, 0.0], 0.0678)
    B = ri.Sphere(u * (0.0678 + 0.0383 - 3.2e-4), 0.0383)
    res = get_backend("fcl").distance(A, B)
    assert closed_form(A, B) == pytest.approx(-3.2e-4, abs=1e-15)
    assert 0.0 <= res.distance < 1e-9  # wrong sign
    assert get_backend("coal").distance(A, B).distance == pytest.approx(-3.2e-4, abs=1e-15)


@pytest.mark.parametrize("pair", [("sphere", "ellipsoid"), ("capsule", "ellipsoid"), ("ellipsoid", "ellipsoid")])
def test_ellipsoid_pairs_against_the_support_function_oracle(pair, rng):
    errors = []
    for A, B, exact, res in sampled_outcomes(get_backend("fcl"), pair, rng, 8, exact=oracle):
        errors.append(abs(res.distance - exact))
        assert_convention(res, A, B, atol=GJK_ATOL, surface_atol=WITNESS_ATOL)
    # typical errors are at the solver tolerance; rare separated ellipsoid pairs are off by mm
    # (see test_characterisation_fcl_ellipsoid_gjk_error)
    assert np.median(errors) < 1e-5
    assert max(errors) < 5e-3


def test_characterisation_fcl_ellipsoid_gjk_error():
    """FCL (libccd GJK) is 3.9 mm off on this separated ellipsoid pair, and asymmetric.

    Found by random search (seed 5); coal and the reverse order give the right 63.526 mm.
    """
    A = ri.Ellipsoid([0.0, 0.0, 0.0],
                     [[-0.2647125580511738, -0.3381346680944598, -0.9031014382906573],
                      [0.30178168068270095, -0.9185168822109218, 0.2554497099192965],
                      [-0.9158903202973208, -0.20491872370815184, 0.3451858019378746]],
                     [0.14887248053136554, 0.09362993904040018, 0.132731716169043])
    B = ri.Ellipsoid([-0.12070241330055619, 0.055581995663225796, 0.2364211383541559],
                     [[-0.03652427897733457, 0.03921061612428839, -0.9985632201459951],
                      [-0.7856050646173331, 0.6164591499312418, 0.05294146686338047],
                      [0.6176493013780404, 0.7864099719924742, 0.008288332643787921]],
                     [0.15924743816420028, 0.06548610846201489, 0.0622455554577872])
    exact = oracle(A, B)
    assert exact == pytest.approx(0.0635261382, abs=1e-9)
    forward = get_backend("fcl").distance(A, B).distance
    backward = get_backend("fcl").distance(B, A).distance
    assert forward - exact > 3e-3
    assert abs(backward - exact) < 1e-5


def test_zero_length_capsule_equals_sphere():
    cap = ri.Capsule([0.1, 0.0, 0.0], [0.1, 0.0, 0.0], 0.05)
    sph = ri.Sphere([0.1, 0.0, 0.0], 0.05)
    other = ri.Capsule([0.25, -0.1, 0.05], [0.25, 0.2, 0.05], 0.04)
    for name in ("fcl", "fcl-unsigned"):
        backend = get_backend(name)
        a, b = backend.distance(cap, other), backend.distance(sph, other)
        assert a.distance == pytest.approx(closed_form(sph, other), abs=GJK_ATOL)
        assert a.distance == pytest.approx(b.distance, abs=GJK_ATOL)


def test_elliptical_capsule_is_unsupported_with_the_reason():
    ec = ri.EllipticalCapsule([0, 0, 0], np.eye(3), [0.17, 0.12, 0.1], 0.2)
    sph = ri.Sphere([1, 0, 0], 0.1)
    for name in ("fcl", "fcl-unsigned"):
        backend = get_backend(name)
        assert not backend.supports("elliptical_capsule", "sphere")
        out = backend.distance(ec, sph)
        assert isinstance(out, Unsupported)
        assert out.reason == "no elliptical capsule primitive in FCL; see fcl-mesh / fcl-hull"
    assert get_backend("fcl-hull").supports("elliptical_capsule", "elliptical_capsule")


def test_witness_points_and_normal_follow_our_convention_in_rotated_frames():
    """nearest_points[0] is on o1 and [1] on o2, world frame; normal from A towards B."""
    R = frame_from_axis(np.array([0.0, 0.6, 0.8]))
    A = ri.Ellipsoid([0.0, 0.0, 0.0], R, [0.12, 0.08, 0.05])
    for offset in (0.3, 0.1):  # separated, penetrating
        B = ri.Capsule([offset + 0.05, -0.1, 0.0], [offset + 0.05, 0.1, 0.0], 0.04)
        for name in ("fcl", "fcl-hull@fine"):
            res = get_backend(name).distance(A, B)
            assert res.normal[0] > 0.9  # B lies along +x of A
            assert_convention(res, A, B, atol=GJK_ATOL)
            assert np.sign(res.distance) == np.sign(oracle(A, B))


# --- traps -----------------------------------------------------------------------------------

def test_trap_reused_distance_result_only_decreases_and_the_adapter_does_not_reuse():
    s = fcl.Sphere(0.5)
    result = fcl.DistanceResult()
    d_near, _ = raw(s, tf([0, 0, 0]), s, tf([1.2, 0, 0]), result=result)
    d_far, _ = raw(s, tf([0, 0, 0]), s, tf([3.0, 0, 0]), result=result)
    assert d_near == pytest.approx(0.2, abs=1e-5) and d_far == pytest.approx(2.0, abs=1e-5)
    assert result.min_distance == pytest.approx(0.2, abs=1e-5)  # stale: never increases
    assert np.allclose(result.nearest_points[1], [0.7, 0, 0], atol=1e-4)  # stale witness too

    backend = get_backend("fcl")
    near = backend.distance(ri.Sphere([0, 0, 0], 0.5), ri.Sphere([1.2, 0, 0], 0.5))
    far = backend.distance(ri.Sphere([0, 0, 0], 0.5), ri.Sphere([3.0, 0, 0], 0.5))
    assert near.distance == pytest.approx(0.2, abs=1e-5) and far.distance == pytest.approx(2.0, abs=1e-5)
    assert np.allclose(far.point_b, [2.5, 0, 0], atol=1e-4)


def test_trap_gjk_solver_type_is_ignored():
    """The binding hands gjk_solver_type to the C++ constructor's rel_err slot: libccd always runs."""
    R = frame_from_axis(np.array([0.0, 0.6, 0.8]))
    cases = [
        (fcl.Ellipsoid(1.0, 0.5, 0.3), tf([0, 0, 0]), fcl.Ellipsoid(1.0, 0.5, 0.3), tf([1.7, 0.1, 0], R)),  # pen
        (fcl.Ellipsoid(1.0, 0.5, 0.3), tf([0, 0, 0]), fcl.Capsule(0.2, 1.0), tf([1.5, 0.3, 0.2], R)),  # sep
        (fcl.Capsule(0.5, 2.0), tf([0, 0, 0]), fcl.Capsule(0.5, 2.0), tf([0.7, 0.0, 0.0])),
    ]
    for g1, t1, g2, t2 in cases:
        libccd, r1 = raw(g1, t1, g2, t2, solver=fcl.GJKSolverType.GST_LIBCCD)
        indep, r2 = raw(g1, t1, g2, t2, solver=fcl.GJKSolverType.GST_INDEP)
        assert libccd == indep  # bit for bit
        assert np.array_equal(r1.nearest_points[0], r2.nearest_points[0])
    with pytest.raises(ValueError, match="gjk_solver_type"):
        get_backend("fcl", gjk_solver_type=fcl.GJKSolverType.GST_INDEP)


def test_trap_unsigned_request_returns_minus_one_on_penetration():
    d, _ = raw(fcl.Sphere(0.5), tf([0, 0, 0]), fcl.Sphere(0.5), tf([0.7, 0, 0]), signed=False)
    assert d == -1.0  # not -0.3
    out = get_backend("fcl-unsigned").distance(ri.Sphere([0, 0, 0], 0.5), ri.Sphere([0.7, 0, 0], 0.5))
    assert isinstance(out, NoSignedDistance) and out.code == "unsigned_sentinel" and out.raw_distance == -1.0
    # capsule-capsule stays analytic and signed on the unsigned path
    A = ri.Capsule([0, 0, -1], [0, 0, 1], 0.5)
    B = ri.Capsule([0.7, 0, -1], [0.7, 0, 1], 0.5)
    assert get_backend("fcl-unsigned").distance(A, B).distance == pytest.approx(-0.3, abs=1e-12)
    assert get_backend("fcl").distance(A, B).distance == pytest.approx(-0.3, abs=GJK_ATOL)


def test_trap_mesh_mesh_distance_is_zero_when_penetrating():
    A = ri.Sphere([0, 0, 0], 0.1)
    B = ri.Sphere([0.15, 0, 0], 0.1)
    ta, tb = tessellate(A, "medium"), tessellate(B, "medium")
    d, _ = raw(_bvh(ta.mesh), tf(ta.frame.translation), _bvh(tb.mesh), tf(tb.frame.translation))
    assert d == 0.0  # fcl #221 / #491: unsigned
    out = get_backend("fcl-mesh").distance(A, B)
    assert isinstance(out, NoSignedDistance) and out.code == "bvh_penetration" and out.raw_distance == 0.0
    hull = get_backend("fcl-hull").distance(A, B)  # the convex hull path is signed
    assert hull.distance == pytest.approx(-0.05, abs=ta.hausdorff + tb.hausdorff + GJK_ATOL)


def test_trap_shape_inside_a_mesh_is_flagged_not_reported_separated():
    ec = ri.EllipticalCapsule([0, 0, 0], np.eye(3), [0.17, 0.12, 0.1], 0.2)
    inner = ri.Sphere([0.0, 0.0, 0.05], 0.03)
    ta, tb = tessellate(ec, "medium"), tessellate(inner, "medium")
    d, _ = raw(_bvh(ta.mesh), tf(ta.frame.translation), _bvh(tb.mesh), tf(tb.frame.translation))
    assert d > 0.05  # the triangle soup says "separated"
    out = get_backend("fcl-mesh").distance(ec, inner)
    assert isinstance(out, NoSignedDistance) and out.code == "contained" and out.raw_distance == d
    hull = get_backend("fcl-hull@fine").distance(ec, inner)
    assert hull.distance == pytest.approx(oracle(ec, inner), abs=1e-3)
    assert hull.distance < -0.1


def test_trap_primitive_against_bvh_returns_garbage_and_the_mesh_backend_never_asks():
    """FCL sphere-vs-BVH: local-frame witnesses when separated, an uninitialised number when penetrating."""
    R = frame_from_axis(np.array([0.6, 0.0, 0.8]))
    E = ri.Ellipsoid([0.3, 0.1, 0.2], R, [0.1, 0.07, 0.05])
    t = tessellate(E, "medium")
    mesh_tf = fcl.Transform(R, np.array([0.3, 0.1, 0.2]))
    d, res = raw(fcl.Sphere(0.05), tf([0.05, 0.1, 0.2]), _bvh(t.mesh), mesh_tf)
    assert d > 0 and np.linalg.norm(res.nearest_points[0] - [0.05, 0.1, 0.2]) > 0.06  # not on the sphere
    d, res = raw(fcl.Sphere(0.05), tf([0.3, 0.1, 0.2]), _bvh(t.mesh), mesh_tf)
    assert 0 <= d < 1e-300  # neither 0 nor a depth: uninitialised memory
    # the adapter tessellates both shapes: witnesses on the shapes, penetration flagged
    sph = ri.Sphere([0.05, 0.1, 0.2], 0.05)
    res = get_backend("fcl-mesh").distance(sph, E)
    assert_convention(res, sph, E, atol=1e-9, surface_atol=t.hausdorff + 1e-3)
    out = get_backend("fcl-mesh").distance(ri.Sphere([0.3, 0.1, 0.2], 0.05), E)
    assert isinstance(out, NoSignedDistance)


# --- tessellated backends converge -----------------------------------------------------------

@pytest.mark.parametrize("pair", [("capsule", "capsule"), ("ellipsoid", "elliptical_capsule"),
                                  ("capsule", "elliptical_capsule")])
def test_mesh_and_hull_errors_shrink_and_stay_within_the_hausdorff_bound(pair):
    rng = np.random.default_rng(7)
    A, B = random_pair(*pair, rng, gap_range=(0.02, 0.05))  # separated, so the BVH answers too
    exact = closed_form(A, B) if set(pair) == {"capsule"} else oracle(A, B)
    for kind in ("fcl-mesh", "fcl-hull"):
        errors = []
        for distance, info in tessellated_answers(kind, A, B, LEVEL_ORDER[:3]):
            bound = info["hausdorff_a"] + info["hausdorff_b"]
            assert exact - GJK_ATOL <= distance <= exact + bound + GJK_ATOL  # inscribed: never closer
            errors.append(distance - exact)
        # nested levels: non-increasing, strictly better from coarse to fine
        assert errors[0] >= errors[1] - GJK_ATOL and errors[1] >= errors[2] - GJK_ATOL and errors[0] > errors[2], (kind, errors)


def test_nearly_concentric_spheres_are_not_sent_to_fcl_signed():
    """python-fcl 0.7.0.11's signed sphere-sphere (GJK/EPA) never returns for centres <= 1e-4 m apart."""
    import reference_impl as ri
    from scabench.backends import NoSignedDistance, get_backend

    backend = get_backend("fcl")
    for a, b in ((ri.Sphere([0, 0, 0], 0.05), ri.Sphere([0, 0, 1e-5], 0.03)),
                 (ri.Capsule([0, 0, 0], [0, 0, 0], 0.05), ri.Sphere([0, 0, 0], 0.03))):
        out = backend.distance(a, b)
        assert isinstance(out, NoSignedDistance) and out.code == "solver_failure"
        assert "does not terminate" in out.reason
    assert backend.distance(ri.Sphere([0, 0, 0], 0.05), ri.Sphere([0, 0, 0.01], 0.03)).distance < 0
