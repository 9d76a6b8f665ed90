"""Continuity of a retargeted motion: how fast the mocap moves, how fast the joints move, and where
a joint moves faster than the mocap gives reason to.

A joint chart can turn a slow motion of a limb into a fast motion of a joint (near its singular
line), and an IK can jump between branches of a chart; either shows as a joint speed the mocap does
not have. The mocap's own speed is measured on the limb segments, independently of any chart: the
angular speed of each segment's direction in its parent frame (upper arm and forearm in the chest
frame, thigh and shank in the pelvis frame) and of the chest relative to the pelvis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SEGMENTS", "JointJump", "mocap_speed", "joint_jumps", "DEFAULT_SPEED_BAR"]

#: Joint speed (rad/s) above which a frame step counts as a jump: a 15 deg step at 120 fps.
DEFAULT_SPEED_BAR = 30.0

#: (proximal landmark, distal landmark, parent frame) of each limb segment.
SEGMENTS = (
    ("left_shoulder", "left_elbow", "chest"),
    ("left_elbow", "left_wrist", "chest"),
    ("right_shoulder", "right_elbow", "chest"),
    ("right_elbow", "right_wrist", "chest"),
    ("left_hip", "left_knee", "pelvis"),
    ("left_knee", "left_ankle", "pelvis"),
    ("right_hip", "right_knee", "pelvis"),
    ("right_knee", "right_ankle", "pelvis"),
)


def _angle_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angle between unit vectors along the last axis (robust near 0 and pi)."""
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.sum(u * v, axis=-1))


def mocap_speed(landmarks) -> np.ndarray:
    """Angular speed of each limb segment and of the chest between consecutive frames.

    Parameters
    ----------
    landmarks : MocapLandmarks
        Landmarks with their pelvis and chest frames (any common frame; metres).

    Returns
    -------
    ndarray, shape (T - 1, len(SEGMENTS) + 1)
        rad/s; column ``k < len(SEGMENTS)`` is segment ``SEGMENTS[k]``, the last is the chest
        relative to the pelvis. Row ``k`` is the step from frame ``k`` to ``k + 1``.
    """
    frames = {"chest": landmarks.chest_rotation, "pelvis": landmarks.pelvis_rotation}
    columns = []
    for proximal, distal, parent in SEGMENTS:
        v = landmarks[distal] - landmarks[proximal]
        v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)
        local = np.einsum("tji,tj->ti", frames[parent], v)
        columns.append(_angle_between(local[:-1], local[1:]))
    chest = np.einsum("tji,tjk->tik", landmarks.pelvis_rotation, landmarks.chest_rotation)
    step = np.einsum("tji,tjk->tik", chest[:-1], chest[1:])
    cos = np.clip(0.5 * (np.trace(step, axis1=1, axis2=2) - 1.0), -1.0, 1.0)
    columns.append(np.arccos(cos))
    return np.stack(columns, axis=1) * float(landmarks.fps)


@dataclass(frozen=True)
class JointJump:
    """A frame step in which a joint moved faster than the speed bar.

    Attributes
    ----------
    frame : int
        The frame the step leads into (the step is ``frame - 1 -> frame``).
    joint : str
    step_rad : float
        Size of the step (signed), radians.
    speed_rad_s : float
        ``|step_rad| * fps``.
    mocap_speed_rad_s : float
        Fastest segment of the mocap in the same step.
    cause : str
        ``"mocap"`` where the mocap itself moves faster than the bar, else ``"retargeting"``.
    """

    frame: int
    joint: str
    step_rad: float
    speed_rad_s: float
    mocap_speed_rad_s: float
    cause: str

    def as_dict(self) -> dict:
        return {"frame": self.frame, "joint": self.joint, "step_deg": float(np.degrees(self.step_rad)),
                "speed_rad_s": self.speed_rad_s, "mocap_speed_rad_s": self.mocap_speed_rad_s, "cause": self.cause}


def joint_jumps(q: np.ndarray, fps: float, dof_names, mocap: np.ndarray | None = None,
                bar: float = DEFAULT_SPEED_BAR) -> list[JointJump]:
    """Every (frame, joint) step faster than ``bar``, with its cause.

    Parameters
    ----------
    q : ndarray, shape (T, n_dof)
        Joint trajectory, radians.
    fps : float
    dof_names : sequence of str, length n_dof
    mocap : ndarray, shape (T - 1,) or (T - 1, S), optional
        The mocap's speed per step (:func:`mocap_speed`); without it every jump is blamed on the
        retargeting.
    bar : float
        rad/s.

    Returns
    -------
    list of JointJump
        In frame order, then joint order.
    """
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or len(dof_names) != q.shape[1]:
        raise ValueError(f"q: expected shape (T, {len(dof_names)}), got {q.shape}")
    steps = np.diff(q, axis=0)
    fast = np.abs(steps) * fps > bar
    mocap_max = np.zeros(len(steps)) if mocap is None else np.asarray(mocap, dtype=np.float64).reshape(len(steps), -1).max(axis=1)
    out = []
    for k, j in zip(*np.nonzero(fast), strict=True):
        out.append(JointJump(int(k + 1), str(dof_names[j]), float(steps[k, j]), float(abs(steps[k, j]) * fps),
                             float(mocap_max[k]), "mocap" if mocap_max[k] > bar else "retargeting"))
    return out
