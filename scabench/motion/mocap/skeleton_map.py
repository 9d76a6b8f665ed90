"""Skeleton maps: which joints of a BVH skeleton stand for the humanoid's landmarks.

A map (a TOML file, see ``cases/skeleton_maps/``) names, for each landmark of :data:`LANDMARKS`,
the BVH joint at that place, and gives the BVH's unit in metres and its up axis. Optionally it
gives the world's forward and left axes and ``[frames]``, the joints whose global rotation is the
anatomical frame of the pelvis and the chest (their rest pose must then be aligned with the
axes). Without ``[frames]`` those frames come from landmark positions alone (:func:`landmark_frames`:
the hip line, the shoulder line and the spine), so a skeleton whose joints' rest frames point
anywhere (many exporters put every bone along its local x axis) works too. Two maps ship, one per
naming style of the CMU conversions; :func:`detect_skeleton_map` picks the one whose joints all
exist in a clip. Any other skeleton needs a map file of its own (:func:`load_skeleton_map`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scabench import resources
from scabench._toml import Fields, read_toml
from scabench.motion.mocap.bvh import BvhClip, global_transforms

__all__ = [
    "LANDMARKS",
    "SkeletonMap",
    "MocapLandmarks",
    "load_skeleton_map",
    "shipped_skeleton_maps",
    "detect_skeleton_map",
    "mocap_landmarks",
    "landmark_frames",
]

#: The landmarks every map must provide (the humanoid model has the same names).
LANDMARKS = (
    "pelvis",
    "waist",
    "chest",
    "neck",
    "head",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
    "left_hip",
    "left_knee",
    "left_ankle",
    "right_hip",
    "right_knee",
    "right_ankle",
)

FRAMES = ("pelvis", "chest")

SHIPPED_MAPS_DIR = resources.skeleton_maps_dir()

_AXES = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}


@dataclass(frozen=True, eq=False)
class SkeletonMap:
    """A mapping from a BVH skeleton's joints to the humanoid's landmarks.

    Attributes
    ----------
    name, description, source : str
    unit_m : float
        Metres per BVH unit.
    axes : ndarray, shape (3, 3)
        Rows are the humanoid's x (forward), y (left) and z (up) directions in BVH coordinates,
        so a BVH vector ``v`` is ``axes @ v`` in the humanoid's frame. A proper rotation. Without
        ``forward`` and ``left`` in the file, x and y are any completion of ``up`` (the facing then
        comes from the landmarks).
    frames : dict of str to str, or None
        ``{"pelvis": joint, "chest": joint}``: joints whose global rotation is the anatomical frame;
        None: the frames come from the landmarks (:func:`landmark_frames`).
    landmarks : dict of str to str
        Landmark name (all of :data:`LANDMARKS`) to BVH joint name.
    """

    name: str
    description: str
    source: str
    unit_m: float
    axes: np.ndarray
    frames: dict
    landmarks: dict

    def joints(self) -> set[str]:
        """Every BVH joint the map refers to."""
        return set(self.landmarks.values()) | set((self.frames or {}).values())

    def missing_joints(self, clip: BvhClip) -> list[str]:
        """Joints the map needs that ``clip`` lacks (sorted)."""
        return sorted(j for j in self.joints() if not clip.has_joint(j))

    def matches(self, clip: BvhClip) -> bool:
        return not self.missing_joints(clip)


def load_skeleton_map(path: str | os.PathLike) -> SkeletonMap:
    """Load and validate a skeleton-map TOML file.

    Raises
    ------
    ValueError
        Naming the file and the field, for a missing landmark, an unknown field, bad axes, etc.
    """
    path = Path(path)
    f = Fields(read_toml(path), str(path))
    f.unknown({"schema_version", "name", "description", "unit_m", "forward", "left", "up", "frames", "landmarks"})
    if f.raw("schema_version", 1) != 1:
        raise f.error("schema_version", f"unsupported version {f.raw('schema_version')!r} (this code reads 1)")
    up = np.array(_AXES[f.str("up", choices=tuple(_AXES))], dtype=np.float64)
    if f.has("forward") or f.has("left"):
        forward = np.array(_AXES[f.str("forward", choices=tuple(_AXES))], dtype=np.float64)
        left = np.array(_AXES[f.str("left", choices=tuple(_AXES))], dtype=np.float64)
        axes = np.array([forward, left, up])
        if not np.isclose(np.linalg.det(axes), 1.0):
            raise f.error("up", "forward, left and up must form a right-handed frame (forward x left = up)")
    else:
        # Any right-handed completion of up: the facing comes from the landmarks.
        forward = np.roll(np.abs(up), 1)
        axes = np.array([forward, np.cross(up, forward), up])
    if f.has("frames"):
        frames_f = f.table_("frames")
        frames_f.unknown(FRAMES)
        frames = {k: frames_f.str(k) for k in FRAMES}
    else:
        frames = None
    lm = f.table_("landmarks")
    lm.unknown(LANDMARKS)
    missing = [k for k in LANDMARKS if not lm.has(k)]
    if missing:
        raise lm.error(missing[0], f"missing; a map names a joint for every landmark ({', '.join(missing)} missing). "
                                   f"The landmarks are: {', '.join(LANDMARKS)}")
    landmarks = {k: lm.str(k) for k in LANDMARKS}
    return SkeletonMap(
        name=f.str("name", path.stem),
        description=f.str("description", ""),
        source=str(path),
        unit_m=f.number("unit_m", positive=True),
        axes=axes,
        frames=frames,
        landmarks=landmarks,
    )


def shipped_skeleton_maps() -> dict[str, SkeletonMap]:
    """The maps under ``cases/skeleton_maps/``, by name."""
    maps = [load_skeleton_map(p) for p in sorted(SHIPPED_MAPS_DIR.glob("*.toml"))]
    return {m.name: m for m in maps}


def detect_skeleton_map(clip: BvhClip, candidates=None) -> SkeletonMap:
    """The one candidate map whose joints all exist in ``clip``.

    Parameters
    ----------
    clip : BvhClip
    candidates : iterable of SkeletonMap, optional
        Default: :func:`shipped_skeleton_maps`.

    Raises
    ------
    ValueError
        If no map or more than one map fits; the message lists what each map is missing.
    """
    candidates = list(candidates if candidates is not None else shipped_skeleton_maps().values())
    fitting = [m for m in candidates if m.matches(clip)]
    if len(fitting) == 1:
        return fitting[0]
    if not fitting:
        detail = "; ".join(f"{m.name} lacks {', '.join(m.missing_joints(clip)[:6])}" for m in candidates)
        joints = [n for n, end in zip(clip.joint_names, clip.is_end_site, strict=True) if not end]
        raise ValueError(
            f"{clip.source}: no skeleton map fits this skeleton ({detail}). Its joints: {', '.join(joints)}. "
            f"Write a map file for it: `unit_m` (metres per BVH unit), `up` (e.g. \"+y\") and a [landmarks] "
            f"table naming the joint at each of {', '.join(LANDMARKS)}; see the maps in {SHIPPED_MAPS_DIR}. "
            f"Pass it with --skeleton-map (or `skeleton_map` in a clip registry)."
        )
    raise ValueError(f"{clip.source}: several skeleton maps fit ({', '.join(m.name for m in fitting)}); pass one explicitly")


@dataclass(frozen=True, eq=False)
class MocapLandmarks:
    """Landmark trajectories of a clip in the humanoid's axes and units (world frame, not re-based).

    Attributes
    ----------
    names : tuple of str
        :data:`LANDMARKS`.
    positions : ndarray, shape (T, L, 3)
        Metres, axes x forward, y left, z up (of the capture volume).
    pelvis_rotation, chest_rotation : ndarray, shape (T, 3, 3)
        Anatomical frames (columns: forward, left, up of the body part) in the same axes.
    fps : float
    """

    names: tuple[str, ...]
    positions: np.ndarray
    pelvis_rotation: np.ndarray
    chest_rotation: np.ndarray
    fps: float

    def index(self, name: str) -> int:
        return self.names.index(name)

    def __getitem__(self, name: str) -> np.ndarray:
        """Trajectory of one landmark, shape (T, 3)."""
        return self.positions[:, self.names.index(name)]


def mocap_landmarks(clip: BvhClip, skeleton_map: SkeletonMap, frames=None) -> MocapLandmarks:
    """Landmark positions and pelvis/chest frames of ``clip`` per frame, in metres and humanoid axes.

    Parameters
    ----------
    clip : BvhClip
    skeleton_map : SkeletonMap
    frames : slice or array of int, optional

    Returns
    -------
    MocapLandmarks
    """
    missing = skeleton_map.missing_joints(clip)
    if missing:
        raise ValueError(f"{clip.source}: skeleton map {skeleton_map.name} needs joints {', '.join(missing)}")
    positions, rotations = global_transforms(clip, frames)
    A = skeleton_map.axes
    idx = [clip.joint_index(skeleton_map.landmarks[n]) for n in LANDMARKS]
    pos = skeleton_map.unit_m * np.einsum("ij,tlj->tli", A, positions[:, idx])

    def frame_of(joint: str) -> np.ndarray:
        # A joint's rest frame is the BVH axes, which become the humanoid's axes: R_h = A R A^T.
        return A @ rotations[:, clip.joint_index(joint)] @ A.T

    names = LANDMARKS
    if skeleton_map.frames is None:
        pelvis, chest = landmark_frames(names, pos, source=clip.source)
    else:
        pelvis, chest = frame_of(skeleton_map.frames["pelvis"]), frame_of(skeleton_map.frames["chest"])
    return MocapLandmarks(names=names, positions=pos, pelvis_rotation=pelvis, chest_rotation=chest, fps=clip.fps)


def _frame_from_lines(left: np.ndarray, up: np.ndarray, what: str, source: str) -> np.ndarray:
    """Right-handed frames (columns forward, left, up) from a left line and an upward line, (T, 3) each."""
    y_norm = np.linalg.norm(left, axis=-1, keepdims=True)
    if np.any(y_norm < 1e-9):
        raise ValueError(f"{source}: the {what} frame needs two distinct joints across the body (coincident)")
    y = left / y_norm
    z = up - np.sum(up * y, axis=-1, keepdims=True) * y
    z_norm = np.linalg.norm(z, axis=-1, keepdims=True)
    if np.any(z_norm < 1e-9):
        raise ValueError(f"{source}: the {what} frame's spine line is parallel to its left-right line")
    z = z / z_norm
    return np.stack([np.cross(y, z), y, z], axis=-1)


def landmark_frames(names, positions: np.ndarray, source: str = "<landmarks>") -> tuple[np.ndarray, np.ndarray]:
    """Pelvis and chest frames from landmark positions alone.

    Pelvis: left along the hip line (right hip to left hip), up along the spine line (pelvis to
    chest) made orthogonal to it. Chest: left along the shoulder line, up along the spine line
    (waist to chest). Forward completes each frame (left x up). These are the anatomical frames of a
    standing body whatever the rest frames of the skeleton's joints are.

    Parameters
    ----------
    names : sequence of str
        Landmark names (all of :data:`LANDMARKS`).
    positions : ndarray, shape (T, L, 3)
        In the humanoid's axes (z up), metres.
    source : str
        For error messages.

    Returns
    -------
    pelvis, chest : ndarray, shape (T, 3, 3)
        Columns: forward, left, up of the body part.
    """
    at = {n: positions[:, i] for i, n in enumerate(names)}
    pelvis = _frame_from_lines(at["left_hip"] - at["right_hip"], at["chest"] - at["pelvis"], "pelvis", source)
    spine = at["chest"] - at["waist"]
    # Conversions that put the lumbar joint at the root leave the waist on the pelvis: use the pelvis then.
    short = np.linalg.norm(spine, axis=-1) < 1e-6
    spine[short] = (at["chest"] - at["pelvis"])[short]
    chest = _frame_from_lines(at["left_shoulder"] - at["right_shoulder"], spine, "chest", source)
    return pelvis, chest
