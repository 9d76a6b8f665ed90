"""World poses of the collision volumes and the batches handed to reference_impl."""

import numpy as np
import pytest

import reference_impl as ri
from scabench.motion.humanoid import load_humanoid, pair_batches, shape_batch, volume_poses
from scabench.motion.humanoid.kinematics import landmark_positions


@pytest.fixture(scope="module")
def model():
    return load_humanoid()


def test_zero_posture_poses(model):
    poses = volume_poses(model, np.zeros(model.n_dof))
    i = poses.index
    np.testing.assert_allclose(poses.center[i("upper_torso")], [0, 0, 0.05 + 0.255], atol=1e-12)
    np.testing.assert_allclose(poses.rotation[i("upper_torso")], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(poses.center[i("lower_torso")], [0, 0, 0.025], atol=1e-12)
    np.testing.assert_allclose(poses.center[i("shoulder_girdle")], [0, 0, 0.56], atol=1e-12)
    np.testing.assert_allclose(poses.center[i("head")], [0, 0, 0.76], atol=1e-12)
    # Capsule end points are the joints.
    np.testing.assert_allclose(poses.a[i("left_upper_arm")], [0, 0.23, 0.56], atol=1e-12)
    np.testing.assert_allclose(poses.b[i("left_upper_arm")], [0, 0.23, 0.31], atol=1e-12)
    np.testing.assert_allclose(poses.b[i("right_shank")], [0, -0.10, -0.81], atol=1e-12)


def test_capsules_and_spheres_follow_the_landmarks(model):
    rng = np.random.default_rng(0)
    q = rng.uniform(model.lower, model.upper, size=(5, model.n_dof))
    poses = volume_poses(model, q)
    lm = landmark_positions(model, q)
    L = model.landmark_index
    for side in ("left", "right"):
        np.testing.assert_allclose(poses.a[:, poses.index(f"{side}_forearm")], lm[:, L(f"{side}_elbow")], atol=1e-12)
        np.testing.assert_allclose(poses.b[:, poses.index(f"{side}_forearm")], lm[:, L(f"{side}_wrist")], atol=1e-12)
        np.testing.assert_allclose(poses.center[:, poses.index(f"{side}_wrist_joint")], lm[:, L(f"{side}_wrist")], atol=1e-12)
        np.testing.assert_allclose(poses.b[:, poses.index(f"{side}_thigh")], lm[:, L(f"{side}_knee")], atol=1e-12)
    # The torso axis turns with the waist: local z of the upper torso is the waist-to-chest direction.
    axis = lm[:, L("chest")] - lm[:, L("waist")]
    np.testing.assert_allclose(poses.rotation[:, poses.index("upper_torso"), :, 2], axis / 0.51, atol=1e-12)
    R = poses.rotation
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)


def test_pair_batches_build_reference_shapes(model):
    rng = np.random.default_rng(1)
    T = 4
    poses = volume_poses(model, rng.uniform(model.lower, model.upper, size=(T, model.n_dof)))
    batches = pair_batches(model, poses)
    covered = np.sort(np.concatenate([b.pair_index for b in batches]))
    np.testing.assert_array_equal(covered, np.arange(len(model.pairs)))
    for b in batches:
        assert len(b.shape_a) == len(b.shape_b) == T * len(b.pair_index)
        assert (b.shape_a.kind, b.shape_b.kind) == b.kinds
        assert b.kinds in ri.PAIR_KINDS
        assert b.unflatten(np.zeros(T * len(b.pair_index))).shape == (T, len(b.pair_index))
        for k, row in enumerate(b.pair_index):
            assert {b.volume_a[k], b.volume_b[k]} == set(model.pairs[row])
    by_kinds = {b.kinds: b for b in batches}
    ec = by_kinds[("capsule", "elliptical_capsule")]
    first = ec.shape_b[0]
    vol = ec.volume_b[0]
    np.testing.assert_allclose(first.center, poses.center[0, vol])
    np.testing.assert_allclose(first.semi_axes, model.volumes[vol].semi_axes)


def test_shape_batch_rejects_mixed_kinds(model):
    poses = volume_poses(model, np.zeros(model.n_dof))
    with pytest.raises(ValueError, match="one kind"):
        shape_batch(poses, [poses.index("head"), poses.index("neck")])
    single = shape_batch(poses, [poses.index("left_upper_arm")])
    np.testing.assert_allclose(single.a[0], [0, 0.23, 0.56])
