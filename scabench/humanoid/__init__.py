"""The Table II humanoid: model file, kinematics, collision volumes, inverse kinematics, retargeting."""

from .ik import IKOptions, IKResult, IKTargets, fit_posture, track
from .kinematics import (
    Frames,
    body_rotations,
    forward_kinematics,
    landmark_jacobian,
    landmark_positions,
    orientation_jacobian,
)
from .model import DEFAULT_MODEL, Humanoid, Joint, Parameter, Volume, load_humanoid
from .retarget import Retargeted, RetargetOptions, retarget, retarget_clip
from .volumes import PairBatch, VolumePoses, collision_pairs, pair_batches, shape_batch, volume_poses

__all__ = [
    "DEFAULT_MODEL",
    "Humanoid",
    "Joint",
    "Parameter",
    "Volume",
    "load_humanoid",
    "Frames",
    "forward_kinematics",
    "landmark_positions",
    "landmark_jacobian",
    "orientation_jacobian",
    "body_rotations",
    "VolumePoses",
    "PairBatch",
    "volume_poses",
    "collision_pairs",
    "shape_batch",
    "pair_batches",
    "IKOptions",
    "IKTargets",
    "IKResult",
    "track",
    "fit_posture",
    "RetargetOptions",
    "Retargeted",
    "retarget",
    "retarget_clip",
]
