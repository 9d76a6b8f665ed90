"""distance3d adapters (optional extra): one backend per solver; closed forms, signs, markers."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("distance3d")

import reference_impl as ri  # noqa: E402
from scabench.backends import NoSignedDistance, Unsupported, get_backend  # noqa: E402
from scabench.backends import distance3d_backend as d3  # noqa: E402
from scabench.backends.tessellation import tessellate  # noqa: E402

from ._oracle import assert_convention, closed_form, oracle, random_pair  # noqa: E402

#: distance3d's GJK stops at ``tolerance = 1e-10`` on the squared distance's progress; measured
#: errors on separated body-sized pairs stay below ~1e-9 m.
GJK_ATOL = 1e-8
SOLVERS = ("distance3d-gjk", "distance3d-gjk-epa", "distance3d-gjk-mpr")


def test_parallel_capsules_and_the_capsule_height_convention():
    """Capsule(pose, radius, height): axis along the pose's z, height the segment length |b - a|."""
    backend = get_backend("distance3d-gjk")
    A = ri.Capsule([-0.2, 0, 0], [0.2, 0, 0], 0.05)
    B = ri.Capsule([-0.1, 0.15, 0], [0.3, 0.15, 0], 0.04)
    assert backend.distance(A, B).distance == pytest.approx(0.06, abs=GJK_ATOL)
    C = ri.Capsule([0.4, 0, 0], [0.6, 0, 0], 0.03)
    assert backend.distance(A, C).distance == pytest.approx(0.12, abs=GJK_ATOL)


def test_sphere_against_an_axis_aligned_ellipsoid():
    E = ri.Ellipsoid([0, 0, 0], np.eye(3), [0.15, 0.08, 0.06])
    for axis, semi in ((0, 0.15), (1, 0.08), (2, 0.06)):
        c = np.zeros(3)
        c[axis] = semi + 0.15
        S = ri.Sphere(c, 0.1)
        res = get_backend("distance3d-gjk").distance(E, S)
        assert res.distance == pytest.approx(0.05, abs=1e-6)
        assert_convention(res, E, S, atol=1e-6, surface_atol=1e-6)


def test_separated_ellipsoid_pair_against_the_oracle(rng):
    A, B = random_pair("ellipsoid", "capsule", rng, gap_range=(0.02, 0.06))
    res = get_backend("distance3d-gjk").distance(A, B)
    assert res.distance == pytest.approx(oracle(A, B), abs=1e-6)


def test_gjk_alone_has_no_depth_it_is_marked_never_zero():
    A = ri.Sphere([0, 0, 0], 0.1)
    B = ri.Sphere([0.15, 0, 0], 0.1)
    out = get_backend("distance3d-gjk").distance(A, B)
    assert isinstance(out, NoSignedDistance) and out.code == "unsigned_sentinel" and out.raw_distance == 0.0


def test_characterisation_epa_on_round_primitives_outgrows_its_polytope():
    """distance3d 0.9.1's EPA (max_faces=64) does not finish on two penetrating spheres: the
    assertion is reported as a solver failure, not as a depth."""
    A = ri.Sphere([0, 0, 0], 0.1)
    B = ri.Sphere([0.15, 0.0, 0.0], 0.1)
    out = get_backend("distance3d-gjk-epa").distance(A, B)
    assert isinstance(out, NoSignedDistance) and out.code == "solver_failure" and "max_faces" in out.reason


def test_epa_on_hulls_gives_the_sign_and_the_hulls_depth():
    """On polytopes EPA terminates: its depth is the hulls' own (coal's Convex as the cross-check)."""
    pytest.importorskip("coal")
    A = ri.Sphere([0, 0, 0], 0.1)
    for B in (ri.Sphere([0.15, 0.0, 0.0], 0.1), ri.Sphere([0.19, 0.01, 0.0], 0.1)):
        res = get_backend("distance3d-hull@medium").distance(A, B)
        hull = get_backend("coal-hull@medium").distance(A, B)
        assert res.distance < 0 and res.distance == pytest.approx(hull.distance, abs=1e-8)
        # EPA gives no witnesses: the support points along its normal, on the hulls (inside the spheres)
        assert np.linalg.norm(res.point_a) <= 0.1 + 1e-12
        assert np.linalg.norm(res.point_b - B.center) <= 0.1 + 1e-12


def test_mpr_gives_the_sign_of_a_penetrating_pair_and_at_least_the_depth():
    A = ri.Sphere([0, 0, 0], 0.1)
    B = ri.Capsule([0.15, -0.2, 0.0], [0.15, 0.2, 0.0], 0.08)
    res = get_backend("distance3d-gjk-mpr").distance(A, B)
    assert res.distance < 0 and np.dot(res.normal, [1, 0, 0]) > 0.99
    # MPR's depth is measured along its portal, not minimised: never shallower than the exact one
    assert res.distance <= closed_form(A, B) + 1e-4
    assert_convention(res, A, B, atol=1e-9)


def test_solver_assertions_are_solver_failures(monkeypatch):
    def failing(*args, **kwargs):
        assert False, "Sanity check failed: 1.0"  # noqa: B011 - distance3d's own way of failing

    monkeypatch.setattr(d3.gjk, "gjk", failing)
    out = get_backend("distance3d-gjk-epa").distance(ri.Sphere([0, 0, 0], 0.1), ri.Sphere([1, 0, 0], 0.1))
    assert isinstance(out, NoSignedDistance) and out.code == "solver_failure" and "Sanity check" in out.reason


@pytest.mark.parametrize("name", (*SOLVERS, "distance3d-hull@coarse"))
def test_elliptical_capsules_only_on_the_hull(name):
    ec = ri.EllipticalCapsule([0, 0, 0], np.eye(3), [0.17, 0.12, 0.1], 0.2)
    backend = get_backend(name)
    out = backend.distance(ec, ri.Sphere([0.6, 0, 0], 0.1))
    if name.startswith("distance3d-hull"):
        exact = 0.6 - 0.17 - 0.1
        bound = tessellate(ec, "coarse").hausdorff + tessellate(ri.Sphere([0.6, 0, 0], 0.1), "coarse").hausdorff
        assert 0.0 <= out.distance - exact <= bound + GJK_ATOL
    else:
        assert isinstance(out, Unsupported) and "distance3d-hull" in out.reason
        assert not backend.supports("sphere", "elliptical_capsule")


def test_the_solver_is_validated_and_recorded():
    with pytest.raises(ValueError, match="solver"):
        d3.Distance3dPrimitiveBackend(solver="nesterov")
    assert get_backend("distance3d-gjk-mpr").info["mpr_tolerance"] == 1e-4
