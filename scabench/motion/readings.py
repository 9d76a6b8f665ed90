"""The readings of the paper's avoidance and joining, each a named variant with the sentence it rests on.

Where the paper can be read more than one way, each plausible reading is implemented and reported
side by side; this module only names them (light, so the command line can list them). The laws
themselves are :mod:`reference_impl.avoidance`; applying them to a motion is :mod:`.dance`.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Reading", "READINGS", "VARIANTS", "JOINED_BASE", "SCOPES"]


@dataclass(frozen=True)
class Reading:
    """One reading of the paper's avoidance and joining, as a named variant.

    Attributes
    ----------
    name : str
    join : str
        ``""`` (none), ``"abduction"`` (eq 16 added on the abduction, 0 < d < d_t), ``"each_dof"``
        (eq 16 added on the joint the law corrects for the closest segment), ``"band"`` (eq 16
        replaces eqs 13/15 for |d| < d_t) or ``"smooth"`` (our smoothstep, not the paper).
    accumulate : bool
        Each frame starts from the previous corrected posture plus the IK's step (eq 17).
    repeat : bool
        Repeat the correction until clear, each step bounded (not the paper).
    rests_on : str
        The paper's sentence the reading rests on.
    """

    name: str
    join: str = ""
    accumulate: bool = False
    repeat: bool = False
    rests_on: str = ""


_EQ13 = ("\"Collision avoidance is activated at a collision distance of d <= 0\" (Sec. IV.D); \"The resultant "
         "joint angles are then used as input into the direct kinematics equations\" (Sec. III.A), per frame "
         "from the IK posture (steps 3-7 of Sec. IV.D)")
_EQ16 = "\"the joining function is activated at a threshold of d_t < 2\" (Sec. IV.D), on the abduction of eq (13)"
_EQ16_DOF = ("\"the following function is applied for the discontinuous joint angle theta\" (Sec. III.B): the joint "
             "that eq (13) or (15) corrects")
_EQ16_BAND = ("\"theta = theta +- theta_col x (f - |d|)\" (eq 16): the |d| reads as a band on both sides of contact, "
              "in which eq (16) stands in for eqs (13)/(15)")
_EQ17 = "\"q(t_k+1) = q(t_k) + qdot(t_k) dt\" (eq 17): the corrected posture is where the next frame starts"

READINGS = {r.name: r for r in (
    Reading("none", rests_on="the IK posture, no avoidance (Fig. 4a)"),
    Reading("avoid", rests_on=_EQ13),
    Reading("avoid+join", join="abduction", rests_on=_EQ13 + "; " + _EQ16),
    Reading("avoid+join_each_dof", join="each_dof", rests_on=_EQ13 + "; " + _EQ16_DOF),
    Reading("avoid+join_band", join="band", rests_on=_EQ16_BAND),
    Reading("accumulate", accumulate=True, rests_on=_EQ17),
    Reading("accumulate+join", join="abduction", accumulate=True, rests_on=_EQ17 + "; " + _EQ16),
    Reading("iterate+smooth_join", join="smooth", repeat=True,
            rests_on="not the paper: repeated until clear, joined by a smoothstep continuous at contact and at d_t"),
)}
VARIANTS = tuple(READINGS)
#: Each joined reading and the reading it adds the joining to.
JOINED_BASE = {"avoid+join": "avoid", "avoid+join_each_dof": "avoid", "avoid+join_band": "avoid",
               "accumulate+join": "accumulate"}
SCOPES = ("arms_torso", "whole_body")
