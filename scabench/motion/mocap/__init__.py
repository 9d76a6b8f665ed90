"""Motion capture: BVH loading and forward kinematics, and skeleton maps to the humanoid's landmarks.

Landmark trajectories can also come from a CSV or NPZ file (:mod:`.landmark_file`).

BVH library evaluation, on the 3602-frame clip cmu_94_01_indian_dance: ``bvhio`` 1.5.4
loads in 4.1 s; ``bvh`` 0.3 parses in 0.25 s but has no forward kinematics; ``pybvh`` 0.9.0 is fast
and correct on these files but rejects BVH files with other channel layouts and reports malformed
motion rows without the file's line number. :mod:`.bvh` is this project's own small parser
(0.07 s load, 0.09 s global positions of all 38 joints, vectorised over frames).
"""

from scabench.motion.mocap.bvh import BvhClip, global_transforms, joint_positions, load_bvh, parse_bvh
from scabench.motion.mocap.landmark_file import load_landmarks
from scabench.motion.mocap.skeleton_map import (
    LANDMARKS,
    MocapLandmarks,
    SkeletonMap,
    detect_skeleton_map,
    load_skeleton_map,
    mocap_landmarks,
    shipped_skeleton_maps,
)

__all__ = [
    "BvhClip",
    "load_bvh",
    "parse_bvh",
    "load_landmarks",
    "global_transforms",
    "joint_positions",
    "LANDMARKS",
    "SkeletonMap",
    "MocapLandmarks",
    "load_skeleton_map",
    "shipped_skeleton_maps",
    "detect_skeleton_map",
    "mocap_landmarks",
]
