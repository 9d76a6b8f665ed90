"""Skeleton maps: which joints of a BVH skeleton stand for the humanoid's landmarks.

A map (a TOML file, see ``cases/skeleton_maps/``) names, for each landmark of :data:`LANDMARKS`,
the BVH joint at that place; gives the BVH's world axes as the humanoid's directions (forward,
left, up) and its unit in metres; and names the joints whose global rotation is the anatomical
frame of the pelvis and the chest. Two maps ship, one per naming style of the CMU conversions;
:func:`detect_skeleton_map` picks the one whose joints all exist in a clip. Any other skeleton
needs a map file of its own (:func:`load_skeleton_map`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._toml import Fields, read_toml
from .bvh import BvhClip, global_transforms

__all__ = [
    "LANDMARKS",
    "SkeletonMap",
    "MocapLandmarks",
    "load_skeleton_map",
    "shipped_skeleton_maps",
    "detect_skeleton_map",
    "mocap_landmarks",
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

SHIPPED_MAPS_DIR = Path(__file__).resolve().parents[2] / "cases" / "skeleton_maps"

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
        so a BVH vector ``v`` is ``axes @ v`` in the humanoid's frame. A proper rotation.
    frames : dict of str to str
        ``{"pelvis": joint, "chest": joint}``: joints whose global rotation is the anatomical frame.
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
        return set(self.landmarks.values()) | set(self.frames.values())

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
    rows = []
    for key in ("forward", "left", "up"):
        rows.append(_AXES[f.str(key, choices=tuple(_AXES))])
    axes = np.array(rows, dtype=np.float64)
    if not np.isclose(np.linalg.det(axes), 1.0):
        raise f.error("up", "forward, left and up must form a right-handed frame (forward x left = up)")
    frames_f = f.table_("frames")
    frames_f.unknown(FRAMES)
    frames = {k: frames_f.str(k) for k in FRAMES}
    lm = f.table_("landmarks")
    lm.unknown(LANDMARKS)
    landmarks = {k: lm.str(k) for k in LANDMARKS}
    return SkeletonMap(
        name=f.str("name"),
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
        raise ValueError(
            f"{clip.source}: no skeleton map fits this skeleton ({detail}). Write a map file for it "
            f"(see {SHIPPED_MAPS_DIR}) and pass it explicitly."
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

    return MocapLandmarks(
        names=LANDMARKS,
        positions=pos,
        pelvis_rotation=frame_of(skeleton_map.frames["pelvis"]),
        chest_rotation=frame_of(skeleton_map.frames["chest"]),
        fps=clip.fps,
    )
