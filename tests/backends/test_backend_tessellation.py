"""Tessellations: inscribed, closed, convex, cached, with a measured Hausdorff error that shrinks."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import reference_impl as ri
from scabench.backends.tessellation import (
    LEVEL_ORDER,
    LEVELS,
    SETTINGS,
    local_mesh,
    sampled_hausdorff,
    tessellate,
)
from scabench.geometry import random_rotation

from ._oracle import on_surface

try:
    import rtree  # noqa: F401

    HAVE_RTREE = True
except ImportError:
    HAVE_RTREE = False

R = random_rotation(np.random.default_rng(3))
SHAPES = {
    "sphere": ri.Sphere([0.1, -0.2, 0.3], 0.05),
    "capsule": ri.Capsule([0.0, 0.0, 0.0], [0.1, 0.2, 0.15], 0.04),
    "ellipsoid": ri.Ellipsoid([0.2, 0.1, 0.0], R, [0.17, 0.12, 0.06]),
    "elliptical_capsule": ri.EllipticalCapsule([0.0, 0.3, -0.1], R, [0.17, 0.12, 0.1], 0.2),
}


def test_there_are_at_least_three_levels_coarse_to_fine():
    assert len(LEVEL_ORDER) >= 3
    sizes = [LEVELS[lv].n_around * LEVELS[lv].n_lat for lv in LEVEL_ORDER]
    assert sizes == sorted(sizes)


@pytest.mark.parametrize("kind", list(SHAPES))
@pytest.mark.parametrize("level", LEVEL_ORDER[:3])
def test_vertices_lie_on_the_exact_surface_and_the_mesh_is_a_closed_convex_polytope(kind, level):
    shape = SHAPES[kind]
    t = tessellate(shape, level)
    residual = max(abs(on_surface(shape, v)) for v in t.vertices)
    assert residual < 1e-14
    mesh = t.to_trimesh()
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0  # outward orientation
    assert mesh.volume == pytest.approx(mesh.convex_hull.volume, rel=1e-9)  # convex
    assert t.contains(t.frame.translation[None])[0]


@pytest.mark.parametrize("kind", list(SHAPES))
def test_hausdorff_error_shrinks_quadratically_with_refinement(kind):
    h = [tessellate(SHAPES[kind], lv).hausdorff for lv in LEVEL_ORDER]
    assert all(x > 0 for x in h)
    ratios = [h[i] / h[i + 1] for i in range(len(h) - 1)]
    # halving the angular step roughly quarters the gap (second-order chord error)
    assert all(2.5 < r < 5.0 for r in ratios), ratios


@pytest.mark.parametrize("kind,level", [("ellipsoid", "coarse"), ("elliptical_capsule", "medium"),
                                        ("capsule", "medium")])
def test_hausdorff_agrees_with_dense_surface_sampling(kind, level):
    """The documented accuracy: the support-function measurement vs trimesh closest-point sampling."""
    mesh = tessellate(SHAPES[kind], level).mesh
    # without rtree the exact point-mesh distance is a slower branch and bound: sample less
    n = SETTINGS.validation_samples if HAVE_RTREE else SETTINGS.validation_samples // 5
    sampled = sampled_hausdorff(mesh, n_samples=n, seed=1)
    assert sampled <= mesh.hausdorff * (1 + 1e-9)  # sampling only finds a lower bound
    assert sampled == pytest.approx(mesh.hausdorff, rel=SETTINGS.validation_rtol)


def test_hausdorff_is_at_least_the_cylinder_band_gap_and_independent_of_the_half_length():
    lv = LEVELS["coarse"]
    r = 0.04
    band_gap = r * (1 - np.cos(np.pi / lv.n_around))
    h_sphere = local_mesh([r, r, r], 0.0, "coarse").hausdorff
    h_capsule = local_mesh([r, r, r], 0.3, "coarse").hausdorff
    assert h_capsule >= band_gap * (1 - 1e-12)
    assert h_capsule == pytest.approx(h_sphere, rel=1e-9)
    # scale invariance
    assert local_mesh([2 * r] * 3, 0.0, "coarse").hausdorff == pytest.approx(2 * h_sphere, rel=1e-9)


def test_tessellations_are_cached_per_size_and_shared_between_poses():
    a = tessellate(ri.Capsule([0, 0, 0], [0, 0, 0.25], 0.04), "fine")
    b = tessellate(ri.Capsule([1, 2, 3], [1.25, 2, 3], 0.04), "fine")
    assert a.mesh is b.mesh
    assert not np.allclose(a.vertices, b.vertices)
    assert not a.mesh.vertices.flags.writeable


def test_zero_length_capsule_is_tessellated_as_its_sphere():
    cap = tessellate(ri.Capsule([0.1, 0.2, 0.3], [0.1, 0.2, 0.3], 0.05), "medium")
    sph = tessellate(ri.Sphere([0.1, 0.2, 0.3], 0.05), "medium")
    assert cap.mesh is sph.mesh
    assert np.allclose(cap.vertices, sph.vertices)


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="level"):
        tessellate(SHAPES["sphere"], "ultra")
    with pytest.raises(ValueError, match="single shape"):
        tessellate(ri.Sphere(np.zeros((2, 3)), [0.1, 0.1]), "coarse")
    with pytest.raises(ValueError, match="semi_axes"):
        local_mesh([0.1, 0.0, 0.1], 0.0)
    with pytest.raises(ValueError, match="half_length"):
        local_mesh([0.1, 0.1, 0.1], -1.0)


def test_point_signed_distance_is_negative_inside_unlike_trimesh():
    """Trap: trimesh.proximity.signed_distance is positive inside; scabench's is negative inside."""
    sphere = ri.Sphere([0.0, 0.0, 0.0], 0.1)
    t = tessellate(sphere, "fine")
    pts = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.2, 0.0, 0.0], [0.0, 0.0, -0.3]])
    exact = np.linalg.norm(pts, axis=1) - 0.1
    scabench_sd = t.signed_distance(pts)
    assert np.all(np.sign(scabench_sd) == np.sign(exact))
    assert np.allclose(scabench_sd, exact, rtol=0.0, atol=t.hausdorff)
    pytest.importorskip("rtree", reason="trimesh.proximity.signed_distance needs rtree")
    theirs = trimesh.proximity.signed_distance(t.to_trimesh(), pts)
    assert np.allclose(theirs, -scabench_sd, rtol=0.0, atol=1e-12)
