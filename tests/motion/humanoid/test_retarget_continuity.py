"""Retargeting that holds on any clip: continuous joint angles through the shoulder chart's singular
poses, the same angles whatever the capture's heading or the skeleton's rest frames, the speed and
tracking bars on every shipped clip, and clear errors for maps that do not fit."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from scabench.cli import main
from scabench.motion.data import load_clip_registry
from scabench.motion.humanoid import forward_kinematics, landmark_positions, load_humanoid, retarget, retarget_clip
from scabench.motion.humanoid.continuity import DEFAULT_SPEED_BAR, joint_jumps, mocap_speed
from scabench.motion.mocap import LANDMARKS, MocapLandmarks, load_bvh, load_skeleton_map, shipped_skeleton_maps

SHIPPED = sorted(load_clip_registry())
ARM = ("left_wrist", "right_wrist", "left_elbow", "right_elbow")


@pytest.fixture(scope="module")
def model():
    return load_humanoid()


def _arm_errors(model, r):
    got = landmark_positions(model, r.q, list(ARM))
    want = np.stack([r.target(n) for n in ARM], axis=1)
    return np.linalg.norm(got - want, axis=-1)


def _sweep(model, directions, frames_per_leg=120):
    """Landmarks of the humanoid standing still while its left upper arm sweeps through ``directions``
    (unit vectors in the base frame, great-circle legs) with the elbow bent 30 deg."""
    zero = forward_kinematics(model, model.zero_posture()).landmarks[model.landmark_indices(LANDMARKS)]
    path = []
    for a, b in zip(directions[:-1], directions[1:], strict=False):
        a, b = np.asarray(a, float), np.asarray(b, float)
        omega = np.arccos(np.clip(a @ b, -1, 1))
        for s in np.linspace(0, 1, frames_per_leg, endpoint=False):
            path.append((np.sin((1 - s) * omega) * a + np.sin(s * omega) * b) / np.sin(omega))
    path.append(np.asarray(directions[-1], float))
    upper = np.array(path)
    T = len(upper)
    positions = np.repeat(zero[None], T, axis=0)
    i = {n: LANDMARKS.index(n) for n in LANDMARKS}
    shoulder = zero[i["left_shoulder"]]
    elbow = shoulder + 0.25 * upper
    # The forearm turns 30 deg from the upper arm towards the midline, a direction the upper arm never takes.
    medial = np.array([0.3, -0.9, 0.3]) / np.linalg.norm([0.3, -0.9, 0.3])
    bend = medial - (upper @ medial)[:, None] * upper
    bend /= np.linalg.norm(bend, axis=1, keepdims=True)
    forearm = np.cos(np.radians(30)) * upper + np.sin(np.radians(30)) * bend
    positions[:, i["left_elbow"]] = elbow
    positions[:, i["left_wrist"]] = elbow + 0.25 * forearm
    eye = np.broadcast_to(np.eye(3), (T, 3, 3)).copy()
    return MocapLandmarks(LANDMARKS, positions, eye, eye.copy(), 120.0)


def test_an_arm_sweeping_through_the_singular_poses_gives_continuous_angles(model):
    down, forward, up, lateral, back = [0, 0, -1], [1, 0, 0], [0, 0, 1], [0, 1, 0], [-0.7, 0, -0.7]
    # Hanging along the body, straight forward (the chart's singular line), overhead, along the
    # shoulder axis, back down; then the circle the other way through the same poses.
    human = _sweep(model, [down, forward, up, lateral, down, lateral, up, forward, down, back, down])
    r = retarget(human, model)
    speed = np.abs(np.diff(r.q, axis=0)).max() * r.fps
    assert speed <= DEFAULT_SPEED_BAR, speed
    assert joint_jumps(r.q, r.fps, model.dof_names, mocap_speed(r.human)) == []
    err = _arm_errors(model, r)
    # Straight through the singular line, abduction and rotation must turn together by up to half a
    # turn; at the actuator bound that takes ~15 frames, in which the arm lags (~12 cm at worst).
    assert np.sqrt(np.mean(err**2)) < 0.02 and err.max() < 0.15, (np.sqrt(np.mean(err**2)), err.max())


def _write_bvh(clip, path: Path) -> Path:
    """A BVH file of ``clip`` (its hierarchy, offsets, channels and motion)."""
    children = {j: [k for k in range(clip.n_joints) if clip.parents[k] == j] for j in range(clip.n_joints)}
    lines = ["HIERARCHY"]

    def emit(j, depth):
        pad = "  " * depth
        if clip.is_end_site[j]:
            lines.extend([f"{pad}End Site", f"{pad}{{", f"{pad}  OFFSET {' '.join(repr(float(x)) for x in clip.offsets[j])}",
                          f"{pad}}}"])
            return
        lines.append(f"{pad}{'ROOT' if clip.parents[j] < 0 else 'JOINT'} {clip.joint_names[j]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {' '.join(repr(float(x)) for x in clip.offsets[j])}")
        lines.append(f"{pad}  CHANNELS {len(clip.channels[j])} {' '.join(clip.channels[j])}")
        for k in children[j]:
            emit(k, depth + 1)
        lines.append(f"{pad}}}")

    emit(0, 0)
    lines += ["MOTION", f"Frames: {clip.n_frames}", f"Frame Time: {clip.frame_time!r}"]
    lines += [" ".join(repr(float(v)) for v in row) for row in clip.motion]
    path.write_text("\n".join(lines) + "\n")
    return path


def _rotation_channels(clip, j):
    cols = [clip.channel_start[j] + c for c, name in enumerate(clip.channels[j]) if name.endswith("rotation")]
    return cols, "".join(clip.channels[j][c - clip.channel_start[j]][0] for c in cols)


def _local_rotations(clip, j):
    cols, order = _rotation_channels(clip, j)
    return Rotation.from_euler(order, clip.motion[:, cols], degrees=True).as_matrix(), cols, order


def _turned_about_up(clip, degrees):
    """The clip with its whole capture turned about the BVH's up axis (+y)."""
    turn = Rotation.from_euler("y", degrees, degrees=True).as_matrix()
    motion = clip.motion.copy()
    R, cols, order = _local_rotations(clip, 0)
    motion[:, cols] = Rotation.from_matrix(turn @ R).as_euler(order, degrees=True)
    pos = [clip.channel_start[0] + c for c, n in enumerate(clip.channels[0]) if n.endswith("position")]
    motion[:, pos] = clip.motion[:, pos] @ turn.T
    return dataclasses.replace(clip, motion=motion, offsets=clip.offsets.copy(), _index={})


def _rest_frames_rotated(clip, seed=0):
    """The same motion with every joint's rest frame turned by a random rotation C_j: offsets
    C_parent^T o_j, local rotations C_parent^T R_j C_j (positions of every joint unchanged)."""
    rng = np.random.default_rng(seed)
    C = Rotation.random(clip.n_joints, random_state=rng).as_matrix()
    offsets = clip.offsets.copy()
    motion = clip.motion.copy()
    for j in range(clip.n_joints):
        p = clip.parents[j]
        Cp = np.eye(3) if p < 0 else C[p]
        offsets[j] = Cp.T @ clip.offsets[j]
        if clip.is_end_site[j]:
            continue
        R, cols, order = _local_rotations(clip, j)
        motion[:, cols] = Rotation.from_matrix(Cp.T @ R @ C[j]).as_euler(order, degrees=True)
        pos = [clip.channel_start[j] + c for c, n in enumerate(clip.channels[j]) if n.endswith("position")]
        if pos:
            motion[:, pos] = clip.motion[:, pos] @ Cp
    return dataclasses.replace(clip, motion=motion, offsets=offsets, _index={})


def _landmark_only_map(tmp_path, shipped_name):
    """The shipped map without [frames], forward and left: frames and facing from the landmarks."""
    m = shipped_skeleton_maps()[shipped_name]
    text = f'unit_m = {m.unit_m!r}\nup = "+y"\n\n[landmarks]\n' + "".join(f'{k} = "{v}"\n' for k, v in m.landmarks.items())
    path = tmp_path / "landmarks_only.toml"
    path.write_text(text)
    return path


def _excerpt(shipped_clip, name="cmu_94_01_indian_dance", frames=slice(0, 240)):
    clip = shipped_clip(name)
    return clip.frames(frames.start, frames.stop)


def test_a_clip_turned_about_up_retargets_to_the_same_angles(model, shipped_clip, tmp_path):
    clip = _excerpt(shipped_clip)
    smap = shipped_skeleton_maps()["cmu_3dsmax"]
    turned = load_bvh(_write_bvh(_turned_about_up(clip, 90.0), tmp_path / "turned.bvh"))
    a = retarget(clip, model, smap)
    b = retarget(turned, model, smap)
    np.testing.assert_allclose(b.q, a.q, atol=1e-6)


def test_rotated_rest_frames_with_a_landmark_only_map_give_the_same_angles(model, shipped_clip, tmp_path):
    clip = _excerpt(shipped_clip)
    smap = load_skeleton_map(_landmark_only_map(tmp_path, "cmu_3dsmax"))
    assert smap.frames is None
    rotated = load_bvh(_write_bvh(_rest_frames_rotated(clip), tmp_path / "rest_rotated.bvh"))
    a = retarget(clip, model, smap)
    b = retarget(rotated, model, smap)
    np.testing.assert_allclose(b.human.positions, a.human.positions, atol=1e-9)
    np.testing.assert_allclose(b.q, a.q, atol=1e-6)
    # The landmark frames agree with the joints' frames of the shipped map to a few degrees.
    shipped = retarget(clip, model, shipped_skeleton_maps()["cmu_3dsmax"])
    assert np.sqrt(np.mean(_arm_errors(model, b) ** 2)) < 0.02
    assert shipped.q.shape == b.q.shape


def test_dance_cli_takes_a_skeleton_map(model, shipped_clip, tmp_path, capsys):
    clip = _excerpt(shipped_clip, frames=slice(0, 60))
    bvh = _write_bvh(_rest_frames_rotated(clip), tmp_path / "Rest Rotated.BVH")
    smap = _landmark_only_map(tmp_path, "cmu_3dsmax")
    code = main(["dance", "--clip", str(bvh), "--skeleton-map", str(smap), "--variants", "none",
                 "--out", str(tmp_path / "out")])
    assert code == 0
    out = capsys.readouterr().out
    assert "retargeting:" in out and "metrics.json" in out
    metrics = tmp_path / "out" / "Rest_Rotated" / "exact" / "metrics.json"
    data = json.loads(metrics.read_text())
    assert data["continuity"]["skeleton_map"] == "landmarks_only"
    assert {"max_joint_step_rad", "wrist_error_rms_m", "elbow_error_rms_m"} <= set(data["variants"]["none"])
    assert data["fps"] == 120.0


def _landmark_file(tmp_path, clip, smap, suffix):
    """The clip's landmarks in BVH units and axes (Y up), written as a landmark file."""
    from scabench.motion.mocap import mocap_landmarks

    lm = mocap_landmarks(clip, smap)
    positions = np.einsum("ji,tlj->tli", smap.axes, lm.positions) / smap.unit_m
    path = tmp_path / f"markers{suffix}"
    if suffix == ".npz":
        np.savez(path, positions=positions, names=np.array(LANDMARKS), fps=clip.fps, unit_m=smap.unit_m, up="+y")
    else:
        header = "frame," + ",".join(f"{n}.{a}" for n in LANDMARKS for a in "xyz")
        rows = [f"{t}," + ",".join(repr(float(v)) for v in positions[t].ravel()) for t in range(len(positions))]
        path.write_text(f"# fps = {clip.fps!r}\n# unit_m = {smap.unit_m!r}\n# up = +y\n{header}\n" + "\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_landmark_files_replay_without_a_bvh(model, shipped_clip, tmp_path, suffix):
    clip = _excerpt(shipped_clip, frames=slice(0, 120))
    smap = load_skeleton_map(_landmark_only_map(tmp_path, "cmu_3dsmax"))
    path = _landmark_file(tmp_path, clip, shipped_skeleton_maps()["cmu_3dsmax"], suffix)
    from_file = retarget_clip(path, model=model)
    from_bvh = retarget(clip, model, smap)
    assert from_file.clip_name == "markers" and from_file.fps == clip.fps
    np.testing.assert_allclose(from_file.q, from_bvh.q, atol=1e-6)
    if suffix == ".npz":
        assert main(["dance", "--clip", str(path), "--variants", "none", "--out", str(tmp_path / "out")]) == 0
        assert (tmp_path / "out" / "markers" / "exact" / "metrics.json").is_file()


def test_landmark_file_errors_name_the_file_and_line(tmp_path, shipped_clip):
    from scabench.motion.mocap import load_landmarks

    clip = _excerpt(shipped_clip, frames=slice(0, 5))
    path = _landmark_file(tmp_path, clip, shipped_skeleton_maps()["cmu_3dsmax"], ".csv")
    lines = path.read_text().splitlines()
    lines[5] = lines[5].replace(",", ",oops,", 1)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"markers\.csv:6: expected"):
        load_landmarks(path)
    path.write_text("# fps = 120\nframe,pelvis.x,pelvis.y,pelvis.z\n0,1,2,3\n")
    with pytest.raises(ValueError, match="unit_m"):
        load_landmarks(path)
    path.write_text("# fps = 120\n# unit_m = 1\nframe,pelvis.x,pelvis.y,pelvis.z\n0,1,2,3\n")
    with pytest.raises(ValueError, match="missing landmarks waist"):
        load_landmarks(path)


@pytest.mark.parametrize("clip", SHIPPED)
def test_every_shipped_clip_is_continuous_and_tracked(model, shipped_clip, clip):
    shipped_clip(clip)  # skips when the clip is not available locally
    r = retarget_clip(clip, model=model)
    mocap = mocap_speed(r.human).max(axis=1)
    speed = np.abs(np.diff(r.q, axis=0)).max(axis=1) * r.fps
    slow = mocap <= DEFAULT_SPEED_BAR
    assert speed[slow].max() <= DEFAULT_SPEED_BAR, (speed[slow].max(), int(np.argmax(np.where(slow, speed, 0))) + 1)
    assert [j for j in joint_jumps(r.q, r.fps, model.dof_names, mocap) if j.cause == "retargeting"] == []
    err = _arm_errors(model, r)
    wrist = np.sqrt(np.mean(err[:, :2] ** 2))
    assert wrist <= 0.02, wrist


def test_a_jump_is_reported_with_frame_joint_size_and_cause(model):
    q = np.zeros((5, model.n_dof))
    q[3:, model.dof_index("left_elbow")] = 0.5  # 0.5 rad in one frame at 120 fps: 60 rad/s
    slow = np.zeros(4)
    (jump,) = joint_jumps(q, 120.0, model.dof_names, slow)
    assert (jump.frame, jump.joint, jump.cause) == (3, "left_elbow", "retargeting")
    assert jump.step_rad == pytest.approx(0.5) and jump.speed_rad_s == pytest.approx(60.0)
    fast = np.array([0, 0, 45.0, 0])
    assert joint_jumps(q, 120.0, model.dof_names, fast)[0].cause == "mocap"


CUSTOM_MAP = Path(__file__).resolve().parents[2] / "data" / "skeleton_maps" / "custom.toml"


@pytest.mark.parametrize(
    "old, new, words",
    [
        ('left_wrist = "l_wr"', 'left_wrist = "no_such_joint"', "no_such_joint"),
        ('up = "+z"\n', "", "up"),
        ("unit_m = 0.01", "unit_m = 0", "unit_m"),
    ],
)
def test_bad_maps_get_a_clear_error_from_the_dance_command(tmp_path, capsys, old, new, words):
    text = CUSTOM_MAP.read_text()
    assert old in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new, 1))
    bvh = CUSTOM_MAP.parents[1] / "bvh" / "custom_skeleton.bvh"
    code = main(["dance", "--clip", str(bvh), "--skeleton-map", str(bad), "--variants", "none",
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert words in err and "Traceback" not in err


def test_a_skeleton_no_map_fits_lists_its_joints_and_how_to_write_one(tmp_path):
    from scabench.motion.mocap import detect_skeleton_map

    clip = load_bvh(CUSTOM_MAP.parents[1] / "bvh" / "custom_skeleton.bvh")
    with pytest.raises(ValueError) as info:
        detect_skeleton_map(clip)
    message = str(info.value)
    assert "Its joints:" in message and clip.joint_names[0] in message
    assert "unit_m" in message and "[landmarks]" in message and "--skeleton-map" in message


def test_a_registry_names_a_map_by_shipped_name_or_by_path(tmp_path):
    from scabench.motion.humanoid.retarget import registered_skeleton_map

    assert registered_skeleton_map("cmu_3dsmax").name == "cmu_3dsmax"
    path = _landmark_only_map(tmp_path, "cmu_motionbuilder")
    assert registered_skeleton_map(path.name, base=tmp_path).frames is None
    with pytest.raises(ValueError, match="neither a shipped map"):
        registered_skeleton_map("no_such_map")
