"""The suite's one generator module: rotations from quaternions and axes, seeded random rotations and
shapes (the streams the case families regenerate from), and the body-sized timing batches."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from reference_impl.shapes import SHAPE_KINDS
from scabench.geometry import (
    body_sized_batch,
    frame_from_axis,
    quaternion_to_matrix,
    random_rotation,
    random_rotations,
    random_shape,
)

#: Rounding slack of a product of a few unit-size doubles.
EPS = 1e-14


def _assert_rotation(R: np.ndarray) -> None:
    """``R`` (shape (..., 3, 3)) is orthonormal with determinant +1."""
    eye = np.broadcast_to(np.eye(3), R.shape)
    np.testing.assert_allclose(np.swapaxes(R, -1, -2) @ R, eye, atol=EPS)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=EPS)


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' formula ``I + sin(t) K + (1 - cos(t)) K^2``, K the cross-product matrix of the unit axis."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def _unit_quaternions(seed: int, n: int) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


# ---------------------------------------------------------------------------------------------
# quaternion_to_matrix
# ---------------------------------------------------------------------------------------------


def test_quaternions_give_proper_rotations():
    R = quaternion_to_matrix(_unit_quaternions(1, 200))
    assert R.shape == (200, 3, 3)
    _assert_rotation(R)


def test_identity_quaternion_and_antipodal_quaternions():
    np.testing.assert_array_equal(quaternion_to_matrix([1.0, 0.0, 0.0, 0.0]), np.eye(3))
    q = _unit_quaternions(2, 50)
    np.testing.assert_allclose(quaternion_to_matrix(-q), quaternion_to_matrix(q), atol=0, rtol=0)


@pytest.mark.parametrize("seed", range(5))
def test_quaternion_matches_axis_angle(seed):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(-np.pi, np.pi)
    q = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])
    np.testing.assert_allclose(quaternion_to_matrix(q), _axis_angle(axis, angle), atol=EPS)


@pytest.mark.parametrize("axis, angle, expected", [
    ([0, 0, 1], np.pi / 2, [[0, -1, 0], [1, 0, 0], [0, 0, 1]]),  # x -> y: columns are the rotated axes
    ([1, 0, 0], np.pi, [[1, 0, 0], [0, -1, 0], [0, 0, -1]]),
])
def test_quaternion_known_rotations(axis, angle, expected):
    q = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * np.asarray(axis, float)])
    np.testing.assert_allclose(quaternion_to_matrix(q), expected, atol=EPS)


def test_batch_rows_equal_single_calls():
    q = _unit_quaternions(3, 17)
    batch = quaternion_to_matrix(q)
    for i in range(len(q)):
        np.testing.assert_array_equal(batch[i], quaternion_to_matrix(q[i]))
    assert quaternion_to_matrix(q[0]).shape == (3, 3)
    assert quaternion_to_matrix(q[:1]).shape == (1, 3, 3)
    assert quaternion_to_matrix(list(q[0])).shape == (3, 3)  # plain lists are accepted too


# ---------------------------------------------------------------------------------------------
# frame_from_axis
# ---------------------------------------------------------------------------------------------


def _axes_along_and_near_world_axes() -> list[np.ndarray]:
    rng = np.random.default_rng(4)
    axes = []
    for i in range(3):
        for sign in (1.0, -1.0):
            e = np.zeros(3)
            e[i] = sign
            axes.append(e)
            for tilt in (1e-12, 1e-6, 1e-2):
                v = e + tilt * rng.normal(size=3)
                axes.append(v / np.linalg.norm(v))
    diag = np.ones(3) / np.sqrt(3.0)  # equidistant from every world axis: argmin ties
    axes += [diag, -diag]
    axes += [v / np.linalg.norm(v) for v in rng.normal(size=(20, 3))]
    return axes


@pytest.mark.parametrize("axis", _axes_along_and_near_world_axes(), ids=lambda a: np.array2string(a, precision=3))
def test_frame_from_axis_is_a_rotation_with_the_axis_as_third_column(axis):
    R = frame_from_axis(axis)
    assert R.shape == (3, 3)
    np.testing.assert_array_equal(R[:, 2], axis)
    _assert_rotation(R)
    np.testing.assert_array_equal(frame_from_axis(axis.copy()), R)  # deterministic


# ---------------------------------------------------------------------------------------------
# random_rotation(s)
# ---------------------------------------------------------------------------------------------


def test_random_rotations_are_seeded_rotations():
    a = random_rotations(np.random.default_rng(5), 64)
    b = random_rotations(np.random.default_rng(5), 64)
    c = random_rotations(np.random.default_rng(6), 64)
    assert a.shape == (64, 3, 3)
    _assert_rotation(a)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    one = random_rotation(np.random.default_rng(5))
    _assert_rotation(one)
    np.testing.assert_array_equal(one, random_rotation(np.random.default_rng(5)))


def test_one_random_rotation_is_the_batch_of_one_up_to_rounding():
    """The same four normal draws (the generator ends in the same state), but not necessarily the same
    bits: the single call normalises with ``norm(q)``, the batch with ``norm(q, axis=1)``, which may round
    differently by a few ulp (whether they do depends on numpy's vectorised code paths on the CPU)."""
    for seed in range(64):
        rng_one, rng_batch = np.random.default_rng(seed), np.random.default_rng(seed)
        one = random_rotation(rng_one)
        batch = random_rotations(rng_batch, 1)
        assert batch.shape == (1, 3, 3)
        np.testing.assert_allclose(batch[0], one, rtol=0, atol=4e-15)
        assert rng_one.bit_generator.state == rng_batch.bit_generator.state


def test_batched_rotations_are_successive_single_draws():
    rng_one, rng_batch = np.random.default_rng(7), np.random.default_rng(7)
    singles = np.array([random_rotation(rng_one) for _ in range(10)])
    np.testing.assert_allclose(random_rotations(rng_batch, 10), singles, rtol=0, atol=4e-15)
    assert rng_one.bit_generator.state == rng_batch.bit_generator.state


# ---------------------------------------------------------------------------------------------
# random_shape
# ---------------------------------------------------------------------------------------------

SIZE_BOUNDS = [(0.01, 0.5), (0.2, 0.2), (1e-3, 2.0)]


def _half_sizes(shape) -> tuple[list[float], list[float]]:
    """The drawn half-sizes of a shape (radii, semi-axes) and its half segment lengths."""
    if shape.kind == "sphere":
        return [float(shape.radius)], []
    if shape.kind == "capsule":
        return [float(shape.radius)], [0.5 * float(np.linalg.norm(shape.b - shape.a))]
    semi = [float(v) for v in shape.semi_axes]
    return semi, ([float(shape.half_length)] if shape.kind == "elliptical_capsule" else [])


def _center(shape) -> np.ndarray:
    return 0.5 * (shape.a + shape.b) if shape.kind == "capsule" else shape.center


@pytest.mark.parametrize("size_min, size_max", SIZE_BOUNDS)
@pytest.mark.parametrize("kind", SHAPE_KINDS)
def test_random_shape_sizes_are_half_the_drawn_sizes(kind, size_min, size_max):
    rng = np.random.default_rng(8)
    tol = 1e-12 * size_max  # exp(log(x)) may move x by an ulp
    for _ in range(40):
        shape = random_shape(kind, rng, size_min, size_max)
        assert shape.kind == kind and not shape.batched
        halves, half_lengths = _half_sizes(shape)
        assert all(size_min / 2 - tol <= h <= size_max / 2 + tol for h in halves), halves
        assert all(0.0 <= h <= size_max / 2 + tol for h in half_lengths), half_lengths
        np.testing.assert_allclose(_center(shape), 0.0, atol=1e-15)
        if kind in ("ellipsoid", "elliptical_capsule"):
            _assert_rotation(shape.rotation)


@pytest.mark.parametrize("kind", SHAPE_KINDS)
def test_random_shape_is_seeded(kind):
    first = [random_shape(kind, np.random.default_rng(9), 0.01, 0.5) for _ in range(2)]
    assert first[0] == first[1]
    assert random_shape(kind, np.random.default_rng(10), 0.01, 0.5) != first[0]


def test_random_shape_sizes_spread_over_the_range():
    """Log-uniform: both ends of a 100:1 range are reached (a quarter of the draws below 1/sqrt(10) of it)."""
    rng = np.random.default_rng(11)
    radii = np.array([random_shape("sphere", rng, 0.01, 1.0).radius for _ in range(400)])
    assert radii.min() < 0.01 and radii.max() > 0.4
    assert 0.15 < np.mean(radii < 0.5 * 10 ** -1.5) < 0.35


# ---------------------------------------------------------------------------------------------
# body_sized_batch
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", SHAPE_KINDS)
def test_body_sized_batch_shapes_and_ranges(kind):
    n = 300
    batch = body_sized_batch(kind, n, np.random.default_rng(12), radius_max=0.15)
    assert batch.kind == kind and batch.batched and len(batch) == n
    arrays = batch.arrays()
    if kind == "sphere":
        assert arrays["center"].shape == (n, 3) and arrays["radius"].shape == (n,)
        assert np.all((arrays["radius"] >= 0.01) & (arrays["radius"] < 0.15))
        centers = arrays["center"]
    elif kind == "capsule":
        assert arrays["a"].shape == arrays["b"].shape == (n, 3)
        assert np.all((arrays["radius"] >= 0.01) & (arrays["radius"] < 0.1))
        centers = 0.5 * (arrays["a"] + arrays["b"])
    else:
        assert arrays["rotation"].shape == (n, 3, 3) and arrays["semi_axes"].shape == (n, 3)
        _assert_rotation(arrays["rotation"])
        assert np.all((arrays["semi_axes"] >= 0.02) & (arrays["semi_axes"] < 0.2))
        if kind == "elliptical_capsule":
            assert arrays["half_length"].shape == (n,)
            assert np.all((arrays["half_length"] >= 0.0) & (arrays["half_length"] < 0.2))
        centers = arrays["center"]
    # centres are N(0, 0.3 m) per coordinate: "within about 30 cm of the origin"
    assert 0.2 < np.std(centers) < 0.4 and np.abs(np.mean(centers, axis=0)).max() < 0.1
    again = body_sized_batch(kind, n, np.random.default_rng(12), radius_max=0.15)
    assert again == batch


def test_body_sized_batch_radius_max_only_bounds_spheres():
    radii = body_sized_batch("sphere", 500, np.random.default_rng(13), radius_max=0.02).radius
    assert radii.max() < 0.02 and radii.min() >= 0.01


def test_rotations_do_not_load_the_kernels():
    """Rotations alone import neither the reference kernels nor numba (only ``random_shape`` and
    ``body_sized_batch`` build shapes)."""
    code = (
        "import sys, numpy as np\n"
        "from scabench.geometry import quaternion_to_matrix, frame_from_axis, random_rotation, random_rotations\n"
        "rng = np.random.default_rng(0)\n"
        "random_rotation(rng); random_rotations(rng, 3); frame_from_axis(np.array([0.0, 0.0, 1.0]))\n"
        "quaternion_to_matrix([1.0, 0.0, 0.0, 0.0])\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('reference_impl', 'numba')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
