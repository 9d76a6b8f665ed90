"""MuJoCo adapters (optional extra): skipped cleanly when mujoco is not installed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import reference_impl as ri  # noqa: E402
from scabench.backends import (  # noqa: E402
    NoSignedDistance,
    Unsupported,
    get_backend,
    mujoco_backend,  # noqa: E402
)
from scabench.backends.tessellation import LEVEL_ORDER  # noqa: E402
from scabench.geometry import random_rotation  # noqa: E402

from ._oracle import assert_convention, oracle, random_pair, sampled_outcomes  # noqa: E402


@pytest.mark.parametrize("pair", [("sphere", "ellipsoid"), ("capsule", "ellipsoid"), ("ellipsoid", "ellipsoid")])
def test_ellipsoid_pairs_against_the_oracle(pair, rng):
    for A, B, exact, res in sampled_outcomes(get_backend("mujoco"), pair, rng, 6, exact=oracle):
        assert abs(res.distance - exact) < (1e-6 if exact > 0 else 1e-5), (exact, res.distance)
        assert_convention(res, A, B, atol=1e-9, surface_atol=1e-5)


def test_elliptical_capsule_is_unsupported_with_the_reason():
    ec = ri.EllipticalCapsule([0, 0, 0], np.eye(3), [0.17, 0.12, 0.1], 0.2)
    out = get_backend("mujoco").distance(ec, ri.Sphere([1, 0, 0], 0.1))
    assert isinstance(out, Unsupported) and out.reason == "no elliptical capsule geom in MuJoCo; see mujoco-hull"


def test_mesh_geoms_are_posed_like_the_other_libraries_hulls():
    """MuJoCo moves meshes to their inertial frame; the adapter's poses must undo nothing wrong."""
    rng = np.random.default_rng(4)
    ec = ri.EllipticalCapsule([0.05, -0.02, 0.1], random_rotation(rng), [0.17, 0.12, 0.1], 0.2)
    for other in (ri.Capsule([0.3, 0.1, -0.1], [0.35, -0.15, 0.2], 0.04),
                  ri.Ellipsoid([-0.1, 0.3, 0.25], random_rotation(rng), [0.1, 0.07, 0.05])):
        mj = get_backend("mujoco-hull@coarse").distance(ec, other)
        coal_hull = get_backend("coal-hull@coarse").distance(ec, other)
        assert mj.distance == pytest.approx(coal_hull.distance, abs=1e-5)
        assert np.allclose(mj.point_a, coal_hull.point_a, atol=1e-3)


def test_mesh_hull_error_shrinks_with_the_level():
    rng = np.random.default_rng(9)
    A, B = random_pair("capsule", "elliptical_capsule", rng, gap_range=(0.02, 0.05))
    exact = oracle(A, B)
    errors = [get_backend(f"mujoco-hull@{lv}").distance(A, B).distance - exact for lv in LEVEL_ORDER[:3]]
    # the levels are nested (each one's vertices contain the coarser one's): the hull distance can
    # only decrease towards the exact one; a level may tie with the coarser one
    assert all(e > -1e-6 for e in errors)
    assert errors[0] >= errors[1] - 1e-6 and errors[1] >= errors[2] - 1e-6 and errors[0] > errors[2]


def test_beyond_distmax_is_reported_not_returned(monkeypatch):
    tiny = dataclasses.replace(mujoco_backend.SETTINGS, distmax_factor=0.0, distmax_margin=0.01)
    monkeypatch.setattr(mujoco_backend, "SETTINGS", tiny)
    out = get_backend("mujoco").distance(ri.Sphere([0, 0, 0], 0.1), ri.Sphere([1, 0, 0], 0.1))
    assert isinstance(out, NoSignedDistance) and out.code == "out_of_range" and out.raw_distance == 0.01


def test_options_are_validated_and_do_not_leak_between_backends():
    with pytest.raises(ValueError, match="ccd_iterations"):
        get_backend("mujoco", ccd_iterations=0)
    A = ri.Ellipsoid([0, 0, 0], np.eye(3), [0.12, 0.08, 0.05])
    B = ri.Ellipsoid([0.2, 0.05, 0.03], random_rotation(np.random.default_rng(1)), [0.1, 0.06, 0.04])
    default = get_backend("mujoco").distance(A, B).distance
    crude = get_backend("mujoco", ccd_iterations=2).distance(A, B).distance
    assert get_backend("mujoco").distance(A, B).distance == default  # the shared model was reset
    assert crude != default
    assert get_backend("mujoco", ccd_tolerance=1e-9).info["opt"]["ccd_tolerance"] == 1e-9


def test_characterisation_deep_hull_penetration_needs_more_ccd_iterations():
    """Concentric spheres as coarse hulls: the default 35 iterations stop 8 mm short of the depth."""
    A = B = ri.Sphere([0, 0, 0], 0.0625)
    truth = get_backend("fcl-hull@coarse").distance(A, B).distance  # the hull's own depth
    assert truth == pytest.approx(-0.1168891408, abs=1e-8)
    default = get_backend("mujoco-hull@coarse").distance(A, B).distance
    assert default - truth > 5e-3
    assert get_backend("mujoco-hull@coarse", ccd_iterations=100).distance(A, B).distance == pytest.approx(truth, abs=1e-8)
