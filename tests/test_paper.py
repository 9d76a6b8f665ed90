"""The paper-faithful variant: exact where the paper's method is exact, and its documented over-estimate."""

import numpy as np
import pytest

import reference_impl as ri

TORSO = ri.EllipticalCapsule([0, 0, 0], np.eye(3), [0.17, 0.12, 0.10], 0.2)
ROUND_TORSO = ri.EllipticalCapsule([0, 0, 0], np.eye(3), [0.15, 0.15, 0.10], 0.2)


def _limb_batch(rng, n, direction):
    x = rng.uniform(0.2, 0.45, n)
    y = rng.uniform(-0.2, 0.2, n)
    z = rng.uniform(-0.15, 0.15, n)
    mid = np.stack([x, y, z], axis=1)
    return ri.Capsule(mid - 0.3 * direction, mid + 0.3 * direction, np.full(n, 0.04))


def test_circular_cross_section_matches_exact():
    rng = np.random.default_rng(3)
    for direction in (np.array([0.0, 1.0, 0.0]), np.array([0.6, 0.8, 0.0]), np.array([0.0, np.sqrt(0.91), 0.3])):
        limbs = _limb_batch(rng, 200, direction)
        exact = ri.signed_distance(ROUND_TORSO, limbs).distance
        paper = ri.paper.signed_distance(ROUND_TORSO, limbs).distance
        # Keep the whole limb within the cylinder's z-range: beyond it the paper only looks at the
        # caps and the end points, and misses the closest point on the cylinder's rim.
        mid_z = 0.5 * (limbs.arrays()["a"][:, 2] + limbs.arrays()["b"][:, 2])
        inside = np.abs(mid_z) < 0.05 if direction[2] else np.ones(len(mid_z), bool)
        np.testing.assert_allclose(paper[inside], exact[inside], rtol=0, atol=1e-12)


def test_limb_perpendicular_to_axis_mid_cylinder_matches_exact():
    rng = np.random.default_rng(4)
    limbs = _limb_batch(rng, 300, np.array([0.0, 1.0, 0.0]))
    exact = ri.signed_distance(TORSO, limbs).distance
    paper = ri.paper.signed_distance(TORSO, limbs).distance
    np.testing.assert_allclose(paper, exact, rtol=0, atol=1e-12)


def test_capsule_pairs_match_exact_including_parallel():
    rng = np.random.default_rng(5)
    n = 500
    a0, a1 = rng.normal(size=(n, 3)) * 0.2, rng.normal(size=(n, 3)) * 0.2
    b0 = rng.normal(size=(n, 3)) * 0.2
    b1 = b0 + (a1 - a0) * rng.uniform(0.2, 2.0, (n, 1))  # parallel axes
    for B in (ri.Capsule(b0, b1, 0.03), ri.Capsule(b0, rng.normal(size=(n, 3)) * 0.2, 0.03)):
        A = ri.Capsule(a0, a1, 0.05)
        np.testing.assert_allclose(ri.paper.signed_distance(A, B).distance, ri.signed_distance(A, B).distance,
                                   rtol=0, atol=1e-12)


def test_affine_turning_point_over_estimates_the_gap():
    """A limb crossing diagonally 10 cm from a 34 x 24 cm torso: the paper reports ~4.7 mm too much.

    The turning point of eq (8) minimises (x/a)^2 + (y/b)^2 along the projected axis, which is not
    the point closest to the ellipse in the Euclidean metric, so the distance from it is larger.
    """
    ang = np.deg2rad(40.0)
    d = np.array([np.cos(ang), np.sin(ang), 0.0])
    nrm = np.array([-d[1], d[0], 0.0])
    limb = ri.Capsule(0.29 * nrm - 0.3 * d, 0.29 * nrm + 0.3 * d, 0.04)
    exact = ri.signed_distance(TORSO, limb).distance
    paper = ri.paper.signed_distance(TORSO, limb).distance
    assert exact == pytest.approx(0.1072, abs=1e-3)
    assert paper - exact == pytest.approx(4.68e-3, abs=0.05e-3)
    assert paper > exact


def test_witness_conventions_hold_for_the_paper_variant():
    ang = np.deg2rad(40.0)
    d = np.array([np.cos(ang), np.sin(ang), 0.0])
    nrm = np.array([-d[1], d[0], 0.0])
    for off in (0.29, 0.15):  # separated and penetrating
        limb = ri.Capsule(off * nrm - 0.3 * d, off * nrm + 0.3 * d, 0.04)
        for A, B in ((TORSO, limb), (limb, TORSO)):
            res = ri.paper.signed_distance(A, B)
            np.testing.assert_allclose(res.point_b - res.point_a, res.distance * res.normal, rtol=0, atol=1e-12)
            assert np.linalg.norm(res.normal) == pytest.approx(1.0, abs=1e-12)


def test_undefined_pairs_raise():
    E = ri.Ellipsoid([0, 0, 0], np.eye(3), [0.1, 0.2, 0.3])
    with pytest.raises(NotImplementedError, match="paper defines no distance"):
        ri.paper.signed_distance(E, TORSO)
    assert not ri.paper.supports("ellipsoid", "elliptical_capsule")
    assert ri.paper.supports("capsule", "elliptical_capsule")


def test_capsule_witnesses_match_exact_for_every_candidate_kind():
    """Common normal, end point against axis (both ways) and end point to end point."""
    rng = np.random.default_rng(9)
    n = 400
    A = ri.Capsule(rng.normal(size=(n, 3)) * 0.2, rng.normal(size=(n, 3)) * 0.2, 0.03)
    B = ri.Capsule(rng.normal(size=(n, 3)) * 0.2, rng.normal(size=(n, 3)) * 0.2, 0.05)
    paper, exact = ri.paper.signed_distance(A, B), ri.signed_distance(A, B)
    np.testing.assert_allclose(paper.point_b - paper.point_a, paper.distance[:, None] * paper.normal, rtol=0,
                               atol=1e-12)
    separated = exact.distance > 1e-6
    np.testing.assert_allclose(paper.normal[separated], exact.normal[separated], rtol=0, atol=1e-9)
