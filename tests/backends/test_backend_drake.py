"""Drake adapters (optional extra): closed forms, conventions, refusals as markers."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pydrake")

import reference_impl as ri  # noqa: E402
from scabench.backends import Unsupported, get_backend  # noqa: E402
from scabench.backends import drake_backend as db  # noqa: E402
from scabench.backends.tessellation import tessellate  # noqa: E402

from ._oracle import assert_convention, oracle, random_pair, sampled_outcomes  # noqa: E402

#: Drake's sphere-sphere and sphere-capsule are analytic; capsule-capsule and the ellipsoid pairs go
#: through FCL's GJK/EPA inside Drake (tolerance 1e-6), measured errors up to ~1e-5 m on body sizes.
ANALYTIC_ATOL = 1e-12
GJK_ATOL = 1e-4


def test_parallel_capsules_and_the_capsule_axis_convention():
    """Capsule(radius, length): axis local z, length the segment length |b - a|."""
    backend = get_backend("drake")
    A = ri.Capsule([-0.2, 0, 0], [0.2, 0, 0], 0.05)
    B = ri.Capsule([-0.1, 0.15, 0], [0.3, 0.15, 0], 0.04)
    assert backend.distance(A, B).distance == pytest.approx(0.06, abs=GJK_ATOL)
    C = ri.Capsule([0.4, 0, 0], [0.6, 0, 0], 0.03)  # end to end along the axis
    assert backend.distance(A, C).distance == pytest.approx(0.12, abs=GJK_ATOL)


def test_sphere_against_an_axis_aligned_ellipsoid():
    backend = get_backend("drake")
    E = ri.Ellipsoid([0, 0, 0], np.eye(3), [0.15, 0.08, 0.06])
    for axis, semi in ((0, 0.15), (1, 0.08), (2, 0.06)):
        c = np.zeros(3)
        c[axis] = semi + 0.1 + 0.05  # 5 cm beyond the surface along a principal axis
        res = backend.distance(E, ri.Sphere(c, 0.1))
        assert res.distance == pytest.approx(0.05, abs=1e-6)
        assert_convention(res, E, ri.Sphere(c, 0.1), atol=1e-6, surface_atol=1e-6)


def test_penetration_is_negative_with_the_witness_points_on_the_surfaces():
    A = ri.Sphere([0, 0, 0], 0.1)
    B = ri.Capsule([0.15, -0.2, 0.0], [0.15, 0.2, 0.0], 0.08)
    res = get_backend("drake").distance(A, B)
    assert res.distance == pytest.approx(-0.03, abs=ANALYTIC_ATOL)
    assert np.allclose(res.normal, [1, 0, 0], atol=1e-12)  # from A towards B (-nhat_BA_W)
    assert_convention(res, A, B, atol=1e-12, surface_atol=1e-12)


@pytest.mark.parametrize("pair", [("sphere", "ellipsoid"), ("capsule", "ellipsoid"), ("ellipsoid", "ellipsoid")])
def test_ellipsoid_pairs_against_the_oracle(pair, rng):
    for A, B, exact, res in sampled_outcomes(get_backend("drake"), pair, rng, 4, exact=oracle):
        assert abs(res.distance - exact) < GJK_ATOL, (exact, res.distance)
        assert_convention(res, A, B, atol=GJK_ATOL)


def test_elliptical_capsule_is_unsupported_never_zero():
    ec = ri.EllipticalCapsule([0, 0, 0], np.eye(3), [0.17, 0.12, 0.1], 0.2)
    backend = get_backend("drake")
    out = backend.distance(ec, ri.Sphere([1, 0, 0], 0.1))
    assert isinstance(out, Unsupported) and "drake-hull" in out.reason
    assert not backend.supports("elliptical_capsule", "sphere") and backend.supports("ellipsoid", "capsule")


def test_a_refused_pair_is_unsupported_with_drakes_message(monkeypatch):
    """Drake throws for shape pairs it does not support: the message is kept, no number is made up."""
    class Refusing:
        def ComputeSignedDistancePairClosestPoints(self, a, b):  # noqa: N802 - Drake's name
            raise RuntimeError("Signed distance queries between shapes 'Ellipsoid' and\n'Ellipsoid' are not supported")

    monkeypatch.setattr(db._Scene, "prepare", lambda self, geoms: Refusing())
    monkeypatch.setattr(db, "_REFUSED", {})
    A = ri.Ellipsoid([0, 0, 0], np.eye(3), [0.1, 0.08, 0.06])
    B = ri.Ellipsoid([0.5, 0, 0], np.eye(3), [0.1, 0.08, 0.06])
    backend = get_backend("drake")
    out = backend.distance(A, B)
    assert isinstance(out, Unsupported) and "are not supported" in out.reason and "\n" not in out.reason
    assert backend.info["refused"] == {"ellipsoid-ellipsoid": out.reason.split(": ", 1)[1]}
    assert isinstance(backend.distance(A, B), Unsupported)  # remembered: not asked again


def test_hull_against_the_exact_distance_within_the_hausdorff_bound(rng):
    A, B = random_pair("capsule", "elliptical_capsule", rng, gap_range=(0.02, 0.05))
    exact = oracle(A, B)
    for level in ("coarse", "medium"):
        res = get_backend(f"drake-hull@{level}").distance(A, B)
        bound = tessellate(A, level).hausdorff + tessellate(B, level).hausdorff + GJK_ATOL
        assert -GJK_ATOL <= res.distance - exact <= bound  # inscribed hulls: never closer than the shapes
        assert_convention(res, A, B, atol=GJK_ATOL)


def test_shapes_change_between_queries_of_one_scene(rng):
    """One scene per pair of shape types: a new size must be taken, the old one must not linger."""
    backend = get_backend("drake")
    first = backend.distance(ri.Sphere([0, 0, 0], 0.1), ri.Sphere([0.5, 0, 0], 0.1))
    second = backend.distance(ri.Sphere([0, 0, 0], 0.2), ri.Sphere([0.5, 0, 0], 0.05))
    third = backend.distance(ri.Sphere([0, 0, 0], 0.1), ri.Sphere([0.5, 0, 0], 0.1))
    assert (first.distance, second.distance, third.distance) == pytest.approx((0.3, 0.25, 0.3), abs=1e-12)

