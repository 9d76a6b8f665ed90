"""pybullet adapters (optional extra): closed forms, conventions, the margin, unsupported pairs."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybullet")

import reference_impl as ri  # noqa: E402
from scabench.backends import NoSignedDistance, Unsupported, get_backend  # noqa: E402
from scabench.backends import pybullet_backend as pb  # noqa: E402
from scabench.backends.tessellation import tessellate  # noqa: E402

from ._oracle import assert_convention, closed_form, oracle, random_pair, random_rotation  # noqa: E402

#: pybullet is built in double precision; its sphere / capsule pairs are analytic (measured
#: agreement with the closed form ~1e-16 m).
PRIMITIVE_ATOL = 1e-12


def test_parallel_capsules_and_the_capsule_axis_convention():
    """GEOM_CAPSULE's axis is local z and its height the segment length: capsules along x and y."""
    backend = get_backend("pybullet")
    for axis in (np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0])):
        side = np.cross(axis, [0.3, 0.4, 0.5])
        side /= np.linalg.norm(side)
        A = ri.Capsule(-0.2 * axis, 0.2 * axis, 0.05)
        B = ri.Capsule(0.15 * side - 0.1 * axis, 0.15 * side + 0.3 * axis, 0.04)
        res = backend.distance(A, B)
        assert res.distance == pytest.approx(0.15 - 0.09, abs=PRIMITIVE_ATOL)
        # end to end along the axis: the caps' extent checks height = |b - a|, not the overall length
        C = ri.Capsule(0.4 * axis, 0.6 * axis, 0.03)
        assert backend.distance(A, C).distance == pytest.approx(0.4 - 0.2 - 0.05 - 0.03, abs=PRIMITIVE_ATOL)


def test_penetration_is_negative_with_the_witness_points_on_the_surfaces():
    A = ri.Sphere([0, 0, 0], 0.1)
    B = ri.Capsule([0.15, -0.2, 0.0], [0.15, 0.2, 0.0], 0.08)
    res = get_backend("pybullet").distance(A, B)
    assert res.distance == pytest.approx(0.15 - 0.18, abs=PRIMITIVE_ATOL)
    assert np.allclose(res.normal, [1, 0, 0], atol=1e-12)  # from A towards B (contactNormalOnB negated)
    assert np.allclose(res.point_a, [0.1, 0, 0], atol=1e-12) and np.allclose(res.point_b, [0.07, 0, 0], atol=1e-12)
    assert_convention(res, A, B, atol=1e-12, surface_atol=1e-12)


def test_zero_length_capsule_is_its_sphere():
    backend = get_backend("pybullet")
    A = ri.Capsule([0.1, 0.2, 0.3], [0.1, 0.2, 0.3], 0.05)
    B = ri.Sphere([0.4, 0.2, 0.3], 0.05)
    assert backend.distance(A, B).distance == pytest.approx(0.2, abs=PRIMITIVE_ATOL)


@pytest.mark.parametrize("kinds", [("ellipsoid", "sphere"), ("capsule", "ellipsoid"),
                                   ("elliptical_capsule", "capsule"), ("sphere", "elliptical_capsule")])
def test_ellipsoid_pairs_are_unsupported_never_zero(kinds, rng):
    backend = get_backend("pybullet")
    A, B = random_pair(*kinds, rng)
    out = backend.distance(A, B)
    assert isinstance(out, Unsupported) and not backend.supports(*kinds)
    assert "pybullet-hull" in out.reason and out.backend == "pybullet"


def test_hull_of_a_sphere_against_an_axis_aligned_ellipsoid_within_hausdorff_and_margin():
    """pybullet-hull: the error is bounded by the two tessellations' Hausdorff errors plus the
    collision margin pybullet adds around each hull (1 mm by default)."""
    margin = pb.hull_margin()
    assert margin == pytest.approx(1e-3)  # pybullet 3.2.7's default for GEOM_MESH
    A = ri.Sphere([0, 0, 0], 0.1)
    B = ri.Ellipsoid([0.35, 0, 0], np.eye(3), [0.15, 0.08, 0.06])
    exact = 0.35 - 0.15 - 0.1  # along the ellipsoid's longest axis
    for level in ("coarse", "medium", "fine"):
        res = get_backend(f"pybullet-hull@{level}").distance(A, B)
        bound = tessellate(A, level).hausdorff + tessellate(B, level).hausdorff + 2 * margin + 1e-9
        assert abs(res.distance - exact) <= bound, (level, res.distance, exact, bound)
        # the hulls are inscribed, the margins inflate them: the margin dominates on this pair
        assert res.distance < exact
        assert_convention(res, A, B, atol=1e-9)


def test_hull_pose_matches_coal_hull_up_to_the_margin(rng):
    ec = ri.EllipticalCapsule([0.05, -0.02, 0.1], random_rotation(rng), [0.17, 0.12, 0.1], 0.2)
    other = ri.Ellipsoid([-0.1, 0.45, 0.25], random_rotation(rng), [0.1, 0.07, 0.05])
    margin = pb.hull_margin()
    ours = get_backend("pybullet-hull@coarse").distance(ec, other)
    exact = oracle(ec, other)
    bound = tessellate(ec, "coarse").hausdorff + tessellate(other, "coarse").hausdorff + 2 * margin
    assert abs(ours.distance - exact) <= bound


def test_beyond_the_query_distance_is_reported_not_returned(monkeypatch):
    import dataclasses

    monkeypatch.setattr(pb, "SETTINGS", dataclasses.replace(pb.SETTINGS, query_factor=0.0, query_margin=0.01))
    out = get_backend("pybullet").distance(ri.Sphere([0, 0, 0], 0.1), ri.Sphere([1, 0, 0], 0.1))
    assert isinstance(out, NoSignedDistance) and out.code == "out_of_range"


def test_a_full_body_cache_resets_the_world_and_answers_stay_right(monkeypatch):
    import dataclasses

    rng = np.random.default_rng(7)  # sizes no other test has cached
    monkeypatch.setattr(pb, "SETTINGS", dataclasses.replace(pb.SETTINGS, cache_size=4))
    backend = get_backend("pybullet")
    for _ in range(12):
        A, B = random_pair("sphere", "capsule", rng)
        assert backend.distance(A, B).distance == pytest.approx(closed_form(A, B), abs=PRIMITIVE_ATOL)
    client = pb._client()
    assert len(client.bodies) <= 4
    assert pb.pybullet.getNumBodies(physicsClientId=client.id) == len(client.bodies)


def test_the_hull_records_its_margin_and_level():
    backend = get_backend("pybullet-hull@fine")
    assert backend.info["collision_margin_m"] == pytest.approx(1e-3) and backend.info["tessellation"] == "fine"
