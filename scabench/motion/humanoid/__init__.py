"""The Table II humanoid: model file, kinematics, collision volumes, inverse kinematics, retargeting."""

from scabench.motion.humanoid.ik import IKOptions, IKResult, IKTargets, fit_posture, track
from scabench.motion.humanoid.kinematics import (
    Frames,
    body_rotations,
    forward_kinematics,
    landmark_jacobian,
    landmark_positions,
    orientation_jacobian,
)
from scabench.motion.humanoid.model import DEFAULT_MODEL, Humanoid, Joint, Parameter, Volume, load_humanoid
from scabench.motion.humanoid.retarget import Retargeted, RetargetOptions, retarget, retarget_clip
from scabench.motion.humanoid.volumes import (
    PairBatch,
    VolumePoses,
    collision_pairs,
    pair_batches,
    shape_batch,
    volume_poses,
)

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
