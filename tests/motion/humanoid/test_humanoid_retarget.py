"""Retargeting: base-frame conversion, scaling, the frame-0 fit and the IK, on synthetic and real motion."""

from pathlib import Path

import numpy as np
import pytest

from scabench.motion.humanoid import RetargetOptions, forward_kinematics, load_humanoid, retarget, retarget_clip
from scabench.motion.humanoid.retarget import base_frame_landmarks
from scabench.motion.mocap import LANDMARKS, MocapLandmarks, load_bvh, load_skeleton_map

TEST_DATA = Path(__file__).resolve().parents[2] / "data"
ARMS = ("left_elbow", "left_wrist", "right_elbow", "right_wrist")


@pytest.fixture(scope="module")
def model():
    return load_humanoid()


def humanoid_motion(model, n_frames=180, seed=0):
    """Landmarks of a smooth motion of the humanoid itself, seen from a moving, turning capture frame."""
    rng = np.random.default_rng(seed)
    lo = model.lower + 0.2 * (model.upper - model.lower)
    hi = model.upper - 0.2 * (model.upper - model.lower)
    t = np.linspace(0, 1.5, n_frames)[:, None]
    q = lo + (hi - lo) * (0.5 + 0.5 * np.sin(2 * np.pi * rng.uniform(0.2, 0.6, model.n_dof) * t + rng.uniform(0, 6, model.n_dof)))
    fk = forward_kinematics(model, q)
    yaw = np.linspace(0, 2.0, n_frames)
    c, s = np.cos(yaw), np.sin(yaw)
    world = np.zeros((n_frames, 3, 3))
    world[:, 0, 0], world[:, 0, 1], world[:, 1, 0], world[:, 1, 1], world[:, 2, 2] = c, -s, s, c, 1
    offset = np.stack([np.linspace(0, 2, n_frames), np.linspace(1, 0, n_frames), np.full(n_frames, 0.9)], axis=1)
    lm = fk.landmarks[:, model.landmark_indices(LANDMARKS)]
    positions = np.einsum("tij,tlj->tli", world, lm) + offset[:, None]
    chest = world @ fk.rotations[:, model.body_index("upper_body")]
    return q, MocapLandmarks(LANDMARKS, positions, world.copy(), chest, 120.0)


def test_base_frame_removes_translation_and_heading(model):
    _, world = humanoid_motion(model, 30)
    base = base_frame_landmarks(world, "pelvis")
    np.testing.assert_allclose(base["pelvis"], 0.0, atol=1e-12)
    np.testing.assert_allclose(base.pelvis_rotation, np.broadcast_to(np.eye(3), (30, 3, 3)), atol=1e-12)
    heading = base_frame_landmarks(world, "heading")  # the capture frame only turns about the vertical here
    np.testing.assert_allclose(heading.positions, base.positions, atol=1e-12)


def test_motion_of_the_humanoid_itself_is_reproduced(model):
    q_true, world = humanoid_motion(model)
    result = retarget(world, model)
    assert result.q.shape == q_true.shape and result.fps == 120.0
    err = result.tracking_errors(model)
    assert err.max() < 3e-3, err.max()
    # Same lengths, so the targets are the humanoid's own landmarks (up to the waist pass's lag,
    # which carries the arm targets).
    lm = forward_kinematics(model, q_true).landmarks[:, model.landmark_indices(result.target_names)]
    np.testing.assert_allclose(result.targets, lm, atol=1e-3)
    np.testing.assert_allclose(result.chest_rotation, forward_kinematics(model, q_true).rotations[:, model.body_index("upper_body")], atol=1e-3)
    assert result.initial_fit_rms < 1e-6


def test_segment_directions_are_kept_and_lengths_scaled(model):
    clip = load_bvh(TEST_DATA / "bvh" / "custom_skeleton.bvh")
    smap = load_skeleton_map(TEST_DATA / "skeleton_maps" / "custom.toml")
    result = retarget(clip, model, smap)
    # Frames 30-44: the test skeleton holds its left arm straight out sideways (53 cm); the humanoid's is 50 cm.
    wrist = result.target("left_wrist")[40]
    shoulder = forward_kinematics(model, result.q[40]).landmarks[model.landmark_index("left_shoulder")]
    # The arm targets hang from the waist pass's chest; the full pass holds the chest to ~1e-5 m.
    np.testing.assert_allclose(wrist - shoulder, [0, 0.50, 0], atol=1e-5)
    assert result.tracking_errors(model)[:, :4].max() < 0.01
    assert result.q[40, model.dof_index("left_shoulder_abduction")] == pytest.approx(np.pi / 2, abs=0.01)
    # Frames 45-60 move and turn the whole body: the posture does not change.
    np.testing.assert_allclose(result.targets[60], result.targets[40], atol=1e-9)
    np.testing.assert_allclose(result.q[60], result.q[40], atol=1e-6)
    assert result.skeleton_map == "test_custom" and result.fps == 100.0


def test_retargeting_a_real_clip_excerpt(model, shipped_clip):
    clip = shipped_clip("cmu_94_01_indian_dance").frames(0, 480)
    result = retarget(clip, model)
    err = result.tracking_errors(model)
    wrists = [result.target_names.index("left_wrist"), result.target_names.index("right_wrist")]
    assert np.sqrt(np.mean(err[:, wrists] ** 2)) < 0.005
    assert err[:, wrists].max() < 0.02
    assert np.all(result.q >= model.lower) and np.all(result.q <= model.upper)
    assert result.target_names[:4] == ARMS
    assert result.skeleton_map == "cmu_3dsmax" and result.model_hash == model.content_hash
    # The humanoid's arm segments point where the dancer's do (in the chest frame).
    fk = forward_kinematics(model, result.q)
    h = result.human
    for side in ("left", "right"):
        u_h = h[f"{side}_wrist"] - h[f"{side}_elbow"]
        u_h = np.einsum("tji,tj->ti", h.chest_rotation, u_h / np.linalg.norm(u_h, axis=1)[:, None])
        lm = fk.landmarks
        u_r = lm[:, model.landmark_index(f"{side}_wrist")] - lm[:, model.landmark_index(f"{side}_elbow")]
        u_r = np.einsum("tji,tj->ti", fk.rotations[:, model.body_index("upper_body")], u_r / 0.25)
        assert np.degrees(np.arccos(np.clip(np.sum(u_h * u_r, axis=1), -1, 1))).max() < 5


def test_arms_only(model, shipped_clip):
    clip = shipped_clip("cmu_131_03_start_hop_stop").frames(0, 120)
    result = retarget(clip, model, options=RetargetOptions(legs=False))
    assert result.target_names == ARMS
    legs = [i for i, n in enumerate(model.dof_names) if "hip" in n or "knee" in n]
    np.testing.assert_array_equal(result.q[:, legs], 0.0)


def test_full_clip_retargets_and_tracks(model, shipped_clip):
    """The longest clip end to end (its speed is a benchmark: tests/benchmarks/test_bench_motion.py)."""
    shipped_clip("cmu_94_01_indian_dance")  # skips when the clip is absent
    result = retarget_clip("cmu_94_01_indian_dance", model)
    assert result.q.shape == (3602, model.n_dof)
    err = result.tracking_errors(model)[:, :4]
    assert np.sqrt(np.mean(err**2)) < 0.005


def test_registered_t_pose_frame_is_skipped(model, shipped_clip):
    shipped_clip("cmu_05_20_modern_dance")
    result = retarget_clip("cmu_05_20_modern_dance", model, options=RetargetOptions(legs=False))
    assert result.n_frames == 1095
    assert result.skeleton_map == "cmu_motionbuilder"
