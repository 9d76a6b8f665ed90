"""Motion transfer from a BVH clip to the humanoid: steps 1-4 of the paper's Sec. IV.D.

1. **Scale** (step 1): each human segment's unit vector times the humanoid's segment length,
   chained from the humanoid's own shoulder and hip joints, gives the elbow, wrist, knee and ankle
   targets, in the base (pelvis) frame (x forward, y left, z up) once the skeleton map has brought
   the clip into it and the pelvis position and orientation (``base_frame="pelvis"``) or heading
   only (``base_frame="heading"``) are removed. Arm directions are taken relative to the chest.
2. **Initial posture** (step 2): least-squares fit of all joint angles to frame 0's targets
   within the joint limits (the paper adjusted them by hand).
3. **IK** (steps 3-4): the weighted DLS IK of :mod:`.ik`, integrated frame by frame.

Two passes: pass 1 tracks the chest orientation with the waist joints alone, and its achieved chest
frames and shoulder positions carry the arm targets; pass 2 tracks everything with all joints.
Details: docs/motion.md#retargeting
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from scabench.motion.humanoid.ik import IKOptions, IKResult, IKTargets, fit_posture, track
from scabench.motion.humanoid.kinematics import forward_kinematics
from scabench.motion.humanoid.model import Humanoid
from scabench.motion.mocap.bvh import BvhClip
from scabench.motion.mocap.skeleton_map import MocapLandmarks, SkeletonMap, detect_skeleton_map, mocap_landmarks

__all__ = ["RetargetOptions", "Retargeted", "retarget", "retarget_clip", "registered_skeleton_map", "base_frame_landmarks",
           "ARM_CHAINS", "LEG_CHAINS"]

#: (root joint, middle, end) landmarks of each limb, as both the model and the skeleton maps name them.
ARM_CHAINS = (("left_shoulder", "left_elbow", "left_wrist"), ("right_shoulder", "right_elbow", "right_wrist"))
LEG_CHAINS = (("left_hip", "left_knee", "left_ankle"), ("right_hip", "right_knee", "right_ankle"))


@dataclass(frozen=True)
class RetargetOptions:
    """Options of :func:`retarget`.

    Attributes
    ----------
    base_frame : str
        ``"pelvis"`` (remove the whole pelvis orientation) or ``"heading"`` (remove yaw only).
    legs : bool
        Track the legs too (the case study needs only the arms and torso).
    ik : IKOptions
    n_starts : int
        Starts of the frame-0 least-squares fit.
    seed : int
        Seed of the random starts.
    """

    base_frame: str = "pelvis"
    legs: bool = True
    ik: IKOptions = field(default_factory=IKOptions)
    n_starts: int = 8
    seed: int = 0

    def __post_init__(self):
        if self.base_frame not in ("pelvis", "heading"):
            raise ValueError(f"base_frame: expected 'pelvis' or 'heading', got {self.base_frame!r}")


@dataclass(frozen=True, eq=False)
class Retargeted:
    """A clip transferred to the humanoid.

    Attributes
    ----------
    q : ndarray, shape (T, n_dof)
        Joint trajectory (radians), in ``model.dof_names`` order.
    fps : float
        Frame rate of the clip (not resampled).
    target_names : tuple of str, length K
        Landmarks with a position target (elbows, wrists, and knees, ankles if legs were tracked).
    targets : ndarray, shape (T, K, 3)
        Their scaled target positions in the base frame, metres.
    chest_body : str
        Body with the orientation target.
    chest_rotation : ndarray, shape (T, 3, 3)
        Its target orientation in the base frame (the waist pass's achieved chest frame).
    human : MocapLandmarks
        The clip's landmarks in the base frame (metres, not scaled), for reference.
    initial_fit_rms : float
        RMS residual of the frame-0 fit, metres.
    clip_name, skeleton_map, model_hash : str
    ik : IKResult
        The full-body pass (``ik.weights`` holds the joint-limit weights).
    """

    q: np.ndarray
    fps: float
    target_names: tuple
    targets: np.ndarray
    chest_body: str
    chest_rotation: np.ndarray
    human: MocapLandmarks
    initial_fit_rms: float
    clip_name: str
    skeleton_map: str
    model_hash: str
    ik: IKResult

    @property
    def dt(self) -> float:
        return 1.0 / self.fps

    @property
    def n_frames(self) -> int:
        return self.q.shape[0]

    def target(self, name: str) -> np.ndarray:
        """Target trajectory of one landmark, shape (T, 3)."""
        return self.targets[:, self.target_names.index(name)]

    def tracking_errors(self, model: Humanoid, q=None) -> np.ndarray:
        """Distance from each target to the humanoid's landmark, shape (T, K), metres.

        ``q`` defaults to :attr:`q`; pass a modified trajectory (e.g. after collision avoidance)
        to measure how far it strays from the targets.
        """
        q = self.q if q is None else q
        lm = forward_kinematics(model, q).landmarks[:, model.landmark_indices(self.target_names)]
        return np.linalg.norm(lm - self.targets, axis=-1)


def _heading_frames(R: np.ndarray) -> np.ndarray:
    """Yaw-only frames of orientations R (T, 3, 3): forward axis projected on the floor."""
    f = R[:, :, 0].copy()
    f[:, 2] = 0.0
    norm = np.linalg.norm(f, axis=1)
    # A pelvis pitched straight up or down: take the heading from its left axis instead.
    bad = norm < 1e-6
    if np.any(bad):
        left = R[bad, :, 1]
        f[bad] = np.stack([left[:, 1], -left[:, 0], np.zeros(bad.sum())], axis=1)
        norm[bad] = np.linalg.norm(f[bad], axis=1)
    f /= norm[:, None]
    up = np.broadcast_to([0.0, 0.0, 1.0], f.shape)
    return np.stack([f, np.cross(up, f), up], axis=2)


def base_frame_landmarks(landmarks: MocapLandmarks, base_frame: str = "pelvis") -> MocapLandmarks:
    """Re-express mocap landmarks in the humanoid's base frame (pelvis at the origin).

    Parameters
    ----------
    landmarks : MocapLandmarks
        From :func:`scabench.motion.mocap.skeleton_map.mocap_landmarks` (world frame).
    base_frame : {"pelvis", "heading"}

    Returns
    -------
    MocapLandmarks
        Positions relative to the pelvis landmark, rotated by the base frame's inverse; the pelvis
        and chest frames likewise (``pelvis_rotation`` is the identity for ``"pelvis"``).
    """
    Rp = landmarks.pelvis_rotation
    base = Rp if base_frame == "pelvis" else _heading_frames(Rp)
    origin = landmarks["pelvis"]
    rel = landmarks.positions - origin[:, None, :]
    positions = np.einsum("tji,tlj->tli", base, rel)
    bt = np.transpose(base, (0, 2, 1))
    return MocapLandmarks(
        names=landmarks.names,
        positions=positions,
        pelvis_rotation=bt @ Rp,
        chest_rotation=bt @ landmarks.chest_rotation,
        fps=landmarks.fps,
    )


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-9):
        raise ValueError(f"{what}: zero-length segment in the mocap (coincident joints)")
    return v / n


def retarget(
    clip: BvhClip | MocapLandmarks,
    model: Humanoid,
    skeleton_map: SkeletonMap | None = None,
    options: RetargetOptions | None = None,
    frames=None,
) -> Retargeted:
    """Transfer a clip to the humanoid (scaling, frame-0 fit, DLS IK per frame).

    Parameters
    ----------
    clip : BvhClip or MocapLandmarks
        A loaded clip, or landmark trajectories already extracted (world frame, metres).
    model : Humanoid
    skeleton_map : SkeletonMap, optional
        Default: detected from the clip's joint names.
    options : RetargetOptions, optional
    frames : slice or array of int, optional
        Frames of the clip to use (default all).

    Returns
    -------
    Retargeted
    """
    options = options or RetargetOptions()
    world, clip_name, map_name = _world_landmarks(clip, skeleton_map, frames)
    T = world.positions.shape[0]
    if T < 1:
        raise ValueError("frames: no frames selected")
    human = base_frame_landmarks(world, options.base_frame)
    dt = 1.0 / human.fps

    chest_body = model.bodies[model.landmark_body[model.landmark_index("chest")]]
    chest_b = model.body_index(chest_body)
    waist_dofs = [d for d in range(model.n_dof) if model.body_joint_mask[chest_b, _joint_of_dof(model, d)]]
    if not waist_dofs:
        raise ValueError(f"{model.source}: no joint moves the chest body {chest_body!r}")

    # Pass 1: the waist alone follows the chest orientation.
    chest_targets = IKTargets((), np.zeros((T, 0, 3)), (chest_body,), human.chest_rotation[:, None])
    q_start, _ = fit_posture(model, chest_targets, active=waist_dofs, n_starts=options.n_starts,
                             seed=options.seed, options=options.ik)
    waist = track(model, chest_targets, q_start, dt, options.ik, active=waist_dofs)
    fk = forward_kinematics(model, waist.q)
    chest_rotation = fk.rotations[:, chest_b]

    # Step 1: scaled segment directions chained from the humanoid's joints.
    chains = ARM_CHAINS + (LEG_CHAINS if options.legs else ())
    names, targets = _chained_targets(model, human, chains, fk.landmarks, chest_rotation)

    # Steps 2-4: frame-0 fit of every joint, then the DLS IK through all frames.
    full = IKTargets(tuple(names), targets, (chest_body,), chest_rotation[:, None])
    active = None if options.legs else _upper_body_dofs(model)
    q0, rms = fit_posture(model, full, q_init=waist.q[0], active=active, n_starts=options.n_starts,
                          seed=options.seed, options=options.ik)
    result = track(model, full, q0, dt, options.ik, active=active)
    return Retargeted(
        q=result.q,
        fps=human.fps,
        target_names=tuple(names),
        targets=targets,
        chest_body=chest_body,
        chest_rotation=chest_rotation,
        human=human,
        initial_fit_rms=rms,
        clip_name=clip_name,
        skeleton_map=map_name,
        model_hash=model.content_hash,
        ik=result,
    )


def _world_landmarks(clip, skeleton_map, frames) -> tuple[MocapLandmarks, str, str]:
    """The clip's landmark trajectories in the world frame, with the clip's and the map's names."""
    if isinstance(clip, MocapLandmarks):
        world = clip
        if frames is not None:
            world = MocapLandmarks(world.names, world.positions[frames], world.pelvis_rotation[frames],
                                   world.chest_rotation[frames], world.fps)
        return world, "<landmarks>", "<none>"
    skeleton_map = skeleton_map or detect_skeleton_map(clip)
    return mocap_landmarks(clip, skeleton_map, frames), clip.name, skeleton_map.name


def _chained_targets(model: Humanoid, human, chains, landmarks: np.ndarray, chest_rotation: np.ndarray):
    """IK position targets: the human's segment directions at the humanoid's segment lengths.

    Each chain (root, middle, end) is laid out from the humanoid's own root landmark (``landmarks``,
    shape (T, L, 3), after the waist pass); arm directions are taken relative to the human chest and
    re-applied to the humanoid's (``chest_rotation``, shape (T, 3, 3)). Returns the target names and
    the targets, shape (T, 2 * len(chains), 3).
    """
    zero = forward_kinematics(model, model.zero_posture()).landmarks
    names, targets = [], []
    to_chest = np.transpose(human.chest_rotation, (0, 2, 1))
    for chain in chains:
        ia, ib, ic = (human.index(n) for n in chain)
        u1 = _unit(human.positions[:, ib] - human.positions[:, ia], f"{chain[0]}-{chain[1]}")
        u2 = _unit(human.positions[:, ic] - human.positions[:, ib], f"{chain[1]}-{chain[2]}")
        if chain in ARM_CHAINS:
            u1 = np.einsum("tij,tjk,tk->ti", chest_rotation, to_chest, u1)
            u2 = np.einsum("tij,tjk,tk->ti", chest_rotation, to_chest, u2)
        ma, mb, mc = (model.landmark_index(n) for n in chain)
        middle = landmarks[:, ma] + np.linalg.norm(zero[mb] - zero[ma]) * u1
        names += [chain[1], chain[2]]
        targets += [middle, middle + np.linalg.norm(zero[mc] - zero[mb]) * u2]
    return names, np.stack(targets, axis=1)


def _joint_of_dof(model: Humanoid, dof: int) -> int:
    return int(np.flatnonzero(model.joint_dof == dof)[0])


def _upper_body_dofs(model: Humanoid) -> list[int]:
    """Joints that move the chest or an arm landmark."""
    bodies = {model.landmark_body[model.landmark_index(n)] for chain in ARM_CHAINS for n in chain}
    bodies.add(model.landmark_body[model.landmark_index("chest")])
    return [d for d in range(model.n_dof) if any(model.body_joint_mask[b, _joint_of_dof(model, d)] for b in bodies)]


def retarget_clip(
    name_or_path,
    model: Humanoid | None = None,
    options: RetargetOptions | None = None,
    skeleton_map: SkeletonMap | None = None,
) -> Retargeted:
    """Load a clip (a registered name or a BVH path) and :func:`retarget` it.

    For a registered clip, frames before its ``first_frame`` (a calibration T-pose) are dropped
    and its registered skeleton map (a shipped map's name or a map file's path) is used unless
    ``skeleton_map`` is given; otherwise the map is detected from the joint names.

    Parameters
    ----------
    name_or_path : str or path-like
        E.g. ``"cmu_94_01_indian_dance"``, ``"my_clip.bvh"``, or a landmark file (``.csv`` or ``.npz``,
        :func:`scabench.motion.mocap.load_landmarks`).
    model : Humanoid, optional
        Default :func:`scabench.motion.humanoid.load_humanoid` of ``cases/humanoid.toml``.
    options : RetargetOptions, optional
    skeleton_map : SkeletonMap, optional

    Returns
    -------
    Retargeted
    """
    import os

    from scabench.motion.data import load_clip, load_clip_registry
    from scabench.motion.humanoid.model import load_humanoid
    from scabench.motion.mocap.landmark_file import LANDMARK_SUFFIXES, load_landmarks

    model = model or load_humanoid()
    if os.fspath(name_or_path).lower().endswith(LANDMARK_SUFFIXES):
        if not os.path.isfile(name_or_path):
            raise ValueError(f"{os.fspath(name_or_path)}: no such landmark file")
        landmarks = load_landmarks(name_or_path)
        return dataclasses.replace(retarget(landmarks, model, None, options), clip_name=Path(name_or_path).stem,
                                   skeleton_map="<landmark file>")
    registry = load_clip_registry()
    clip = load_clip(name_or_path, registry=registry)
    entry = registry.get(os.fspath(name_or_path))
    frames = None
    if entry is not None:
        frames = slice(entry.first_frame, None)
        if skeleton_map is None and entry.skeleton_map:
            skeleton_map = registered_skeleton_map(entry.skeleton_map)
    return retarget(clip, model, skeleton_map, options, frames)


def registered_skeleton_map(name_or_path: str, base=None) -> SkeletonMap:
    """A clip registry's ``skeleton_map``: a shipped map's name, or a map file's path.

    A relative path is taken from ``base`` (default: the folder of the shipped clip registry).
    """
    from scabench.motion.data import CLIPS_REGISTRY
    from scabench.motion.mocap.skeleton_map import load_skeleton_map, shipped_skeleton_maps

    shipped = shipped_skeleton_maps()
    if name_or_path in shipped:
        return shipped[name_or_path]
    path = Path(name_or_path)
    if not path.is_absolute():
        path = Path(base if base is not None else Path(CLIPS_REGISTRY).parent) / path
    if path.suffix.lower() != ".toml" or not path.is_file():
        raise ValueError(f"skeleton_map: {name_or_path!r} is neither a shipped map ({', '.join(sorted(shipped))}) "
                         f"nor a map file")
    return load_skeleton_map(path)
