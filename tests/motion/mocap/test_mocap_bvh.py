"""BVH parsing and forward kinematics: hand-computed poses, channel orders, line endings, errors."""

from pathlib import Path

import numpy as np
import pytest
from edited_files import edited_file_error
from scipy.spatial.transform import Rotation

from scabench.motion.mocap import global_transforms, load_bvh, parse_bvh

TEST_DATA = Path(__file__).resolve().parents[2] / "data"
CHAIN = TEST_DATA / "bvh" / "chain.bvh"

# Expected global positions in chain.bvh, joints Hips, Spine, Arm, Arm_End, Leg, Leg_End.
REST = np.array([[0, 0, 0], [0, 2, 0], [1, 2, 0], [1, -1, 0], [0.5, -1, 0], [0.5, -5, 0]], dtype=float)
EXPECTED = [
    REST,
    REST + [1, 2, 3],  # root translation
    np.array([[0, 0, 0], [-2, 0, 0], [-2, 1, 0], [1, 1, 0], [1, 0.5, 0], [5, 0.5, 0]], dtype=float),  # root Z 90
    np.array([[0, 0, 0], [0, 2, 0], [1, 2, 0], [1, 5, 0], [0.5, -1, 0], [0.5, -5, 0]], dtype=float),  # Spine X 90, Arm X 90
    np.array([[0, 0, 0], [0, 2, 0], [1, 2, 0], [4, 2, 0], [0.5, -1, 0], [0.5, -5, 0]], dtype=float),  # Arm X 90 then Z 90
]


def chain_text() -> str:
    return CHAIN.read_text()


def test_hierarchy_of_the_synthetic_chain():
    clip = load_bvh(CHAIN)
    assert clip.name == "chain"
    assert clip.joint_names == ("Hips", "Spine", "Arm", "Arm_End", "Leg", "Leg_End")
    assert clip.parents.tolist() == [-1, 0, 1, 2, 0, 4]
    assert clip.is_end_site.tolist() == [False, False, False, True, False, True]
    assert clip.channels[0] == ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
    assert clip.channels[2] == ("Xrotation", "Zrotation", "Yrotation")
    assert clip.channels[3] == ()
    assert clip.channel_start.tolist() == [0, 6, 9, 12, 12, 15]
    np.testing.assert_array_equal(clip.offsets[3], [0, -3, 0])
    assert clip.n_frames == 5 and clip.n_channels == 15
    assert clip.frame_time == pytest.approx(0.0083333)
    assert clip.fps == 120.0  # .0083333 is 1/120 written with 7 digits


def test_forward_kinematics_on_hand_computed_poses():
    positions, rotations = global_transforms(load_bvh(CHAIN))
    for frame, expected in enumerate(EXPECTED):
        np.testing.assert_allclose(positions[frame], expected, atol=1e-12, err_msg=f"frame {frame}")
    np.testing.assert_allclose(rotations[3, 2], np.diag([1.0, -1.0, -1.0]), atol=1e-12)  # Rx(90) Rx(90)


def test_rotation_channels_compose_in_file_order():
    # Arm lists "Xrotation Zrotation Yrotation": R = Rx(90) @ Rz(90), which differs from Rz(90) @ Rx(90).
    text = chain_text().replace("CHANNELS 3 Xrotation Zrotation Yrotation", "CHANNELS 3 Zrotation Xrotation Yrotation")
    swapped = global_transforms(parse_bvh(text))[0]
    # Same numbers now mean Z=90 then X=90 (columns swapped in meaning): the end site moves elsewhere.
    assert not np.allclose(swapped[4, 3], EXPECTED[4][3])
    np.testing.assert_allclose(swapped[4, 3], [1, 2, -3], atol=1e-12)  # Rz(90) Rx(90) (0, -3, 0)


def test_mixed_line_endings_parse_identically():
    text = chain_text()
    lines = text.split("\n")
    endings = ["\r\n", "\n", "\r"]
    mixed = "".join(line + endings[i % 3] for i, line in enumerate(lines[:-1]))
    a, b = parse_bvh(text), parse_bvh(mixed)
    assert a.joint_names == b.joint_names
    np.testing.assert_array_equal(a.motion, b.motion)
    # Line numbers stay right with mixed endings: break line 36 (a motion row).
    broken = mixed.replace("0 0 0 0 0 0 0 0 90 90 0 0 0 0 0", "0 0 0 0 0 0 0 0 90 x 0 0 0 0 0")
    with pytest.raises(ValueError, match=r"line 36\b"):
        parse_bvh(broken, source="mixed.bvh")


def test_position_channels_on_a_child_and_zero_channel_joints():
    text = """HIERARCHY
ROOT A
{
  OFFSET 0 0 0
  CHANNELS 3 Zrotation Xposition Yrotation
  JOINT B {
    OFFSET 1 0 0
    CHANNELS 6 Xrotation Yrotation Zrotation Xposition Yposition Zposition
    JOINT C
    {
      OFFSET 0 1 0
      CHANNELS 0
      End Site {
        OFFSET 0 0 1
      }
    }
  }
}
MOTION
Frames: 1
Frame Time: 0.5
90 2 0 0 0 0 0 0 5
"""
    clip = parse_bvh(text)
    assert clip.joint_names == ("A", "B", "C", "C_End")
    assert clip.fps == 2.0
    p = global_transforms(clip)[0][0]
    # A: position (2, 0, 0), rotation Rz(90). B = A + Rz(90)((1,0,0) + (0,0,5)) = (2,1,5). C = B + Rz(90)(0,1,0).
    np.testing.assert_allclose(p, [[2, 0, 0], [2, 1, 5], [1, 1, 5], [1, 1, 6]], atol=1e-12)


MALFORMED = [
    # (description, old text, new text, line of the error, words in the message)
    ("bad number in motion", "1 2 3 0 0 0 0 0 0 0 0 0 0 0 0", "1 2 3 0 0 abc 0 0 0 0 0 0 0 0 0", 34, "abc"),
    ("short motion row", "1 2 3 0 0 0 0 0 0 0 0 0 0 0 0", "1 2 3 0 0 0 0 0 0 0 0 0 0 0", 34, "14 values"),
    ("non-finite value", "1 2 3 0 0 0 0 0 0 0 0 0 0 0 0", "1 2 3 0 nan 0 0 0 0 0 0 0 0 0 0", 34, "finite"),
    ("too few frames", "Frames: 5", "Frames: 6", 37, "declares 6 frames"),
    ("too many frames", "Frames: 5", "Frames: 4", 37, "more motion lines"),
    ("unknown channel", "CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Wrotation Xrotation", 9, "Wrotation"),
    ("channel count", "CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 4 Zrotation Xrotation Yrotation", 23, "declares 4"),
    ("short offset", "OFFSET 1.0 0.0 0.0", "OFFSET 1.0 0.0", 12, "3 numbers"),
    ("bad offset", "OFFSET 0.5 -1.0 0.0", "OFFSET 0.5 -1,0 0.0", 22, "-1,0"),
    ("missing brace", "\tJOINT Leg\n\t{", "\tJOINT Leg\n", 22, "expected '{'"),
    ("no MOTION", "MOTION\n", "\n", 31, "expected MOTION"),
    ("bad frame time", "Frame Time: .0083333", "Frame Time: fast", 32, "fast"),
    ("tiny frame time", "Frame Time: .0083333", "Frame Time: 1e-320", 32, "between"),
    ("huge frame time", "Frame Time: .0083333", "Frame Time: 1e300", 32, "between"),
    ("huge frame count", "Frames: 5", "Frames: 100000000", 37, "declares 100000000 frames but the file has 5"),
    ("missing CHANNELS", "\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n", "", 27, "no CHANNELS"),
    ("stray token", "\tJOINT Spine", "\tJOINTS Spine", 6, "JOINTS"),
]


@pytest.mark.parametrize("what, old, new, line, words", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_file_names_file_and_line(tmp_path, what, old, new, line, words):
    path = tmp_path / "broken.bvh"
    message = edited_file_error(load_bvh, path, chain_text(), old, new)
    assert str(path) in message
    assert f"line {line}:" in message, message
    assert words in message, message


def test_empty_and_truncated_files(tmp_path):
    path = tmp_path / "empty.bvh"
    path.write_text("")
    with pytest.raises(ValueError, match=r"empty\.bvh, line 1: unexpected end of file"):
        load_bvh(path)
    path.write_text("\n".join(chain_text().split("\n")[:12]))
    with pytest.raises(ValueError, match=r"line 12: unexpected end of file"):
        load_bvh(path)


def test_non_utf8_file_gives_line(tmp_path):
    path = tmp_path / "latin.bvh"
    data = CHAIN.read_bytes().replace(b"JOINT Leg", b"JOINT L\xe9g")
    path.write_bytes(data)
    with pytest.raises(ValueError, match=r"latin\.bvh, line 20: not UTF-8"):
        load_bvh(path)


def test_frame_slicing_keeps_skeleton():
    clip = load_bvh(CHAIN)
    sub = clip.frames(2, 4)
    assert sub.n_frames == 2
    np.testing.assert_allclose(global_transforms(sub)[0], np.array(EXPECTED[2:4]), atol=1e-12)
    assert clip.frames(step=2).fps == pytest.approx(60.0)


@pytest.mark.parametrize(
    "name, frames, n_joints",
    [
        ("cmu_94_01_indian_dance", 3602, 38),
        ("cmu_05_20_modern_dance", 1096, 38),
        ("cmu_131_01_start_walk_stop", 994, 38),
        ("cmu_131_03_start_hop_stop", 1102, 38),
    ],
)
def test_shipped_clips_load_with_their_frame_counts(shipped_clip, name, frames, n_joints):
    clip = shipped_clip(name)
    assert clip.n_frames == frames
    assert clip.n_joints == n_joints
    assert clip.fps == 120.0
    assert clip.n_channels == 96


def test_shipped_clip_fk_matches_an_independent_per_frame_implementation(shipped_clip):
    """94_01 mixes ZYX and ZXY channel orders; compare with scipy's intrinsic Euler angles."""
    clip = shipped_clip("cmu_94_01_indian_dance")
    frames = np.random.default_rng(4).choice(clip.n_frames, size=5, replace=False)
    positions = global_transforms(clip, frames)[0]
    for k, f in enumerate(frames):
        rot = [None] * clip.n_joints
        pos = [None] * clip.n_joints
        for j in range(clip.n_joints):
            values = clip.motion[f, clip.channel_start[j] : clip.channel_start[j] + len(clip.channels[j])]
            t = clip.offsets[j].copy()
            order, angles = "", []
            for name, v in zip(clip.channels[j], values, strict=True):
                if name.endswith("position"):
                    t["XYZ".index(name[0])] += v
                else:
                    order += name[0]
                    angles.append(v)
            local = Rotation.from_euler(order, angles, degrees=True) if order else Rotation.identity()
            p = clip.parents[j]
            if p < 0:
                pos[j], rot[j] = t, local
            else:
                pos[j], rot[j] = pos[p] + rot[p].apply(t), rot[p] * local
        np.testing.assert_allclose(positions[k], np.array(pos), atol=1e-9)


def test_longest_clip_loads_and_poses(shipped_clip):
    """The longest clip end to end (its speed is a benchmark: tests/benchmarks/test_bench_motion.py)."""
    from scabench.motion.data import clip_path

    shipped_clip("cmu_94_01_indian_dance")  # skip when absent
    clip = load_bvh(clip_path("cmu_94_01_indian_dance", download=False))
    positions, _ = global_transforms(clip)
    assert positions.shape == (3602, 38, 3)
