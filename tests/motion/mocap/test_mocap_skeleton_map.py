"""Skeleton maps: the two CMU naming styles, detection, user map files, validation."""

from pathlib import Path

import numpy as np
import pytest
from edited_files import edited_file_error

from scabench.motion.mocap import (
    LANDMARKS,
    detect_skeleton_map,
    load_bvh,
    load_skeleton_map,
    mocap_landmarks,
    shipped_skeleton_maps,
)

TEST_DATA = Path(__file__).resolve().parents[2] / "data"
CUSTOM_BVH = TEST_DATA / "bvh" / "custom_skeleton.bvh"
CUSTOM_MAP = TEST_DATA / "skeleton_maps" / "custom.toml"


def test_shipped_maps_cover_every_landmark():
    maps = shipped_skeleton_maps()
    assert set(maps) == {"cmu_3dsmax", "cmu_motionbuilder"}
    for m in maps.values():
        assert set(m.landmarks) == set(LANDMARKS)
        assert m.unit_m == pytest.approx(0.056444)
        np.testing.assert_array_equal(m.axes, [[0, 0, 1], [1, 0, 0], [0, 1, 0]])  # Y-up, facing +Z, +X left


@pytest.mark.parametrize(
    "clip, style",
    [
        ("cmu_94_01_indian_dance", "cmu_3dsmax"),
        ("cmu_131_01_start_walk_stop", "cmu_3dsmax"),
        ("cmu_131_03_start_hop_stop", "cmu_3dsmax"),
        ("cmu_05_20_modern_dance", "cmu_motionbuilder"),
    ],
)
def test_style_is_detected_and_landmarks_are_anatomical(shipped_clip, clip, style):
    bvh = shipped_clip(clip)
    smap = detect_skeleton_map(bvh)
    assert smap.name == style
    lm = mocap_landmarks(bvh, smap, frames=slice(0, 50))
    # In the pelvis frame: left joints on +y, right on -y, shoulders above the hips, ankles below the knees.
    rel = np.einsum("tji,tlj->tli", lm.pelvis_rotation, lm.positions - lm["pelvis"][:, None])
    i = {n: lm.index(n) for n in LANDMARKS}
    assert np.all(rel[:, i["left_shoulder"], 1] > 0.1) and np.all(rel[:, i["right_shoulder"], 1] < -0.1)
    assert np.all(rel[:, i["left_hip"], 1] > 0.03) and np.all(rel[:, i["right_hip"], 1] < -0.03)
    assert np.all(rel[:, i["left_shoulder"], 2] > rel[:, i["left_hip"], 2] + 0.25)
    assert np.all(rel[:, i["left_ankle"], 2] < rel[:, i["left_knee"], 2])
    # Upper-arm length in metres: the unit conversion is right (CMU subjects, 24-31 cm).
    ua = np.linalg.norm(lm["left_elbow"] - lm["left_shoulder"], axis=1)
    assert 0.2 < ua.mean() < 0.35
    # Chest and pelvis frames are rotations.
    for R in (lm.pelvis_rotation, lm.chest_rotation):
        np.testing.assert_allclose(R @ np.transpose(R, (0, 2, 1)), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)


def test_left_shoulder_means_different_joints_in_the_two_styles():
    maps = shipped_skeleton_maps()
    assert maps["cmu_3dsmax"].landmarks["left_shoulder"] == "LeftShoulder"
    assert maps["cmu_motionbuilder"].landmarks["left_shoulder"] == "LeftArm"  # LeftShoulder is the clavicle there


def test_user_map_for_another_skeleton():
    clip = load_bvh(CUSTOM_BVH)
    with pytest.raises(ValueError, match="no skeleton map fits"):
        detect_skeleton_map(clip)
    smap = load_skeleton_map(CUSTOM_MAP)
    assert detect_skeleton_map(clip, [smap, *shipped_skeleton_maps().values()]) is smap
    lm = mocap_landmarks(clip, smap)
    # The file is Z-up, facing -Y, in cm; landmarks come out in metres, x forward, y left, z up.
    np.testing.assert_allclose(lm["left_wrist"][0], [0.0, 0.18, 0.92], atol=1e-12)
    # Frame 30: left arm out sideways (to +y), straight, at shoulder height.
    np.testing.assert_allclose(lm["left_wrist"][30], [0.0, 0.18 + 0.53, 1.45], atol=1e-12)
    np.testing.assert_allclose(lm["left_ankle"][0], [0.0, 0.09, 0.13], atol=1e-12)
    # Frame 60: the whole body moved and turned 90 deg to the left: forward becomes +y.
    np.testing.assert_allclose(lm.pelvis_rotation[60][:, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(lm["pelvis"][60], [0.20, 0.50, 1.00], atol=1e-12)


@pytest.mark.parametrize(
    "old, new, field",
    [
        ('left_wrist = "l_wr"\n', "", "landmarks.left_wrist"),
        ('up = "+z"', 'up = "+w"', "up"),
        ('left = "+x"', 'left = "-x"', "up"),  # left-handed
        ("unit_m = 0.01", "unit_m = -1", "unit_m"),
        ("unit_m = 0.01", "unit_m = 0.01\nscale = 2", "scale"),
        ('chest = "chest_j"\n\n[landmarks]', 'chest = "chest_j"\nspine = "x"\n\n[landmarks]', "frames.spine"),
    ],
)
def test_map_validation_names_the_field(tmp_path, old, new, field):
    path = tmp_path / "bad_map.toml"
    message = edited_file_error(load_skeleton_map, path, CUSTOM_MAP.read_text(), old, new)
    assert str(path) in message
    assert f": {field}:" in message, message


def test_map_with_missing_joints_is_refused():
    clip = load_bvh(CUSTOM_BVH)
    with pytest.raises(ValueError, match="needs joints"):
        mocap_landmarks(clip, shipped_skeleton_maps()["cmu_3dsmax"])
