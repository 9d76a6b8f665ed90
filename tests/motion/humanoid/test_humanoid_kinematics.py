"""Forward kinematics on hand-computed poses, symmetry, and analytic Jacobians against finite differences."""

import numpy as np
import pytest

from scabench.motion.humanoid import (
    body_rotations,
    forward_kinematics,
    landmark_jacobian,
    landmark_positions,
    load_humanoid,
    orientation_jacobian,
)
from scabench.motion.humanoid.ik import rotation_vector


@pytest.fixture(scope="module")
def model():
    return load_humanoid()


def posture(model, **degrees):
    q = np.zeros(model.n_dof)
    for name, value in degrees.items():
        q[model.dof_index(name)] = np.radians(value)
    return q


def at(model, q, name):
    return landmark_positions(model, q)[model.landmark_index(name)]


ZERO_POSE = {
    "pelvis": [0, 0, 0],
    "waist": [0, 0, 0.05],
    "chest": [0, 0, 0.56],
    "head": [0, 0, 0.68],
    "left_shoulder": [0, 0.23, 0.56],
    "left_elbow": [0, 0.23, 0.31],
    "left_wrist": [0, 0.23, 0.06],
    "right_shoulder": [0, -0.23, 0.56],
    "right_wrist": [0, -0.23, 0.06],
    "left_hip": [0, 0.10, 0],
    "left_knee": [0, 0.10, -0.43],
    "left_ankle": [0, 0.10, -0.81],
    "right_ankle": [0, -0.10, -0.81],
}


def test_zero_posture(model):
    q = np.zeros(model.n_dof)
    for name, expected in ZERO_POSE.items():
        np.testing.assert_allclose(at(model, q, name), expected, atol=1e-12, err_msg=name)


# (joint angles in degrees, landmark, expected position): worked out by hand from the model file.
HAND_POSES = [
    ({"left_shoulder_abduction": 90}, "left_wrist", [0, 0.23 + 0.50, 0.56]),  # arm straight out sideways
    ({"right_shoulder_abduction": 90}, "right_wrist", [0, -0.73, 0.56]),
    ({"left_shoulder_abduction": 180}, "left_wrist", [0, 0.23, 1.06]),  # straight up
    ({"left_shoulder_flexion": 90}, "left_elbow", [0.25, 0.23, 0.56]),  # arm forward
    ({"left_shoulder_flexion": -45}, "left_elbow", [-0.25 * np.sqrt(0.5), 0.23, 0.56 - 0.25 * np.sqrt(0.5)]),
    ({"left_elbow": 90}, "left_wrist", [0.25, 0.23, 0.31]),  # forearm forward
    ({"left_elbow": 90, "left_shoulder_rotation": 90}, "left_wrist", [0, 0.23 - 0.25, 0.31]),  # internal: across the belly
    ({"right_elbow": 90, "right_shoulder_rotation": 90}, "right_wrist", [0, -0.23 + 0.25, 0.31]),
    ({"left_shoulder_abduction": 90, "left_shoulder_flexion": 90}, "left_elbow", [0.25, 0.23, 0.56]),  # chart singularity
    ({"left_knee": 90}, "left_ankle", [-0.38, 0.10, -0.43]),  # shank backwards
    ({"left_hip_flexion": 90}, "left_ankle", [0.81, 0.10, 0]),  # leg forward
    ({"right_hip_abduction": 30}, "right_knee", [0, -0.10 - 0.43 * 0.5, -0.43 * np.sqrt(0.75)]),
    ({"left_hip_flexion": 90, "left_knee": 90}, "left_ankle", [0.43, 0.10, -0.38]),  # sitting
    ({"waist_flexion": 90}, "chest", [0.51, 0, 0.05]),
    ({"waist_lateral": 90}, "left_shoulder", [-0.0, 0.51, 0.05 - 0.23]),  # lean left
    ({"waist_rotation": 90}, "left_shoulder", [-0.23, 0, 0.56]),  # turn left
    ({"waist_rotation": 90, "left_shoulder_abduction": 90}, "left_wrist", [-0.73, 0, 0.56]),
]


@pytest.mark.parametrize("angles, landmark, expected", HAND_POSES, ids=[f"{p[1]}-{i}" for i, p in enumerate(HAND_POSES)])
def test_hand_computed_poses(model, angles, landmark, expected):
    np.testing.assert_allclose(at(model, posture(model, **angles), landmark), expected, atol=1e-12)


def test_left_and_right_are_mirror_images(model):
    rng = np.random.default_rng(1)
    names = model.dof_names
    swap = {n: n.replace("left_", "right_") if n.startswith("left_") else n.replace("right_", "left_") for n in names}
    mirror_sign = {"waist_lateral": -1, "waist_rotation": -1}  # the only joints whose positive sense flips in a mirror
    for _ in range(5):
        q = rng.uniform(model.lower, model.upper)
        qm = np.array([mirror_sign.get(n, 1) * q[names.index(swap[n])] for n in names])
        a, b = landmark_positions(model, q), landmark_positions(model, qm)
        for k, name in enumerate(model.landmark_names):
            other = name.replace("left_", "#").replace("right_", "left_").replace("#", "right_")
            np.testing.assert_allclose(a[k] * [1, -1, 1], b[model.landmark_index(other)], atol=1e-12)


def test_batch_equals_single(model):
    rng = np.random.default_rng(2)
    q = rng.uniform(model.lower, model.upper, size=(7, model.n_dof))
    batch = forward_kinematics(model, q)
    for t in range(7):
        single = forward_kinematics(model, q[t])
        np.testing.assert_array_equal(batch.landmarks[t], single.landmarks)
        np.testing.assert_array_equal(batch.rotations[t], single.rotations)
    R = batch.rotations
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_landmark_jacobians_match_finite_differences(model, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.lower, model.upper)
    h = 1e-6
    for name in model.landmark_names:
        J = landmark_jacobian(model, q, name)
        fd = np.empty_like(J)
        for i in range(model.n_dof):
            e = np.zeros(model.n_dof)
            e[i] = h
            fd[:, i] = (at(model, q + e, name) - at(model, q - e, name)) / (2 * h)
        np.testing.assert_allclose(J, fd, atol=1e-8, err_msg=name)


@pytest.mark.parametrize("body", ["upper_body", "left_forearm", "right_shank", "head"])
def test_orientation_jacobian_matches_finite_differences(model, body):
    rng = np.random.default_rng(5)
    q = rng.uniform(model.lower, model.upper)
    J = orientation_jacobian(model, q, body)
    R0 = body_rotations(model, q, body)
    h = 1e-6
    for i in range(model.n_dof):
        e = np.zeros(model.n_dof)
        e[i] = h
        omega = rotation_vector(body_rotations(model, q + e, body) @ R0.T) / h
        np.testing.assert_allclose(J[:, i], omega, atol=1e-5, err_msg=model.dof_names[i])


def test_jacobian_batch_and_structure(model):
    rng = np.random.default_rng(6)
    q = rng.uniform(model.lower, model.upper, size=(3, model.n_dof))
    J = landmark_jacobian(model, q, "left_wrist")
    assert J.shape == (3, 3, model.n_dof)
    np.testing.assert_array_equal(J[1], landmark_jacobian(model, q[1], "left_wrist"))
    # The left wrist depends on the waist and the left arm only.
    moving = {model.dof_names[i] for i in np.flatnonzero(np.abs(J[0]).sum(axis=0) > 0)}
    assert moving == {n for n in model.dof_names if n.startswith(("waist", "left_shoulder", "left_elbow"))}


def test_unknown_names_raise(model):
    with pytest.raises(KeyError, match="no landmark 'left_hand'"):
        landmark_jacobian(model, np.zeros(model.n_dof), "left_hand")
    with pytest.raises(KeyError, match="no body"):
        orientation_jacobian(model, np.zeros(model.n_dof), "torso")
