"""The dance case study: mocap on the Table II humanoid, the paper's avoidance, and its metrics.

Per clip: retarget the motion (steps 1-4 of the paper's section IV.D, :mod:`scabench.motion.humanoid`),
then for each variant correct every frame's posture (steps 5-7) and measure the result with the
**exact** model, whatever model the variant detected collisions with.

The variants (:data:`VARIANTS`) are readings of the paper's eqs (13)-(17): ``none``, ``avoid``,
``avoid+join``, ``avoid+join_each_dof``, ``avoid+join_band``, ``accumulate``, ``accumulate+join``,
and ``iterate+smooth_join`` (not the paper); :data:`READINGS` quotes the sentence each rests on.
Scopes (:data:`SCOPES`): ``arms_torso``, the paper's case study (arm-torso pairs only), and
``whole_body``, every pair with Table I's rules, beyond the paper. Where the paper is silent the
choices are documented: a correction's sense increases the distance, ``theta_col`` = 2 degrees
unless swept, ``p_c`` is the witness point on the limb, ``l`` of eq (14) the length of the segment hit.

Details (each reading, the scopes, the choices, the metrics): docs/case-study.md
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from reference_impl import pack_posed, signed_distance_packed
from reference_impl.avoidance import (
    PAPER_FACTOR,
    PAPER_THRESHOLD_M,
    avoidance_angle,
    blended_joining_angle,
    joining_angle,
    lever_ratio,
)
from reference_impl.paper import signed_distance_packed as paper_signed_distance_packed
from scabench.motion.humanoid.volumes import volume_poses
from scabench.motion.readings import JOINED_BASE, READINGS, SCOPES, VARIANTS, Reading

__all__ = ["VARIANTS", "READINGS", "Reading", "JOINED_BASE", "SCOPES", "DanceConfig", "PairEvaluator",
           "correct_trajectory", "dance_metrics", "scope_rows", "scope_dofs", "LIMBS"]

#: Distances within this of d_t count as on the band's edge, outside it. The upper arm's shoulder end is
#: exactly glenohumeral_gap = d_t = 2 cm from the torso in every posture, and rounding (1e-17 m) must
#: not switch the joining on and off from frame to frame.
BAND_EDGE_TOL_M = 1e-9
#: Volumes of the torso (the paper's "T" of Table I).
TORSO_VOLUMES = ("lower_torso", "upper_torso", "shoulder_girdle")


@dataclass(frozen=True)
class Limb:
    """A moving chain the avoidance law acts on."""

    name: str
    upper: str  # upper segment volume
    lower: str  # lower segment volume
    joint: str  # landmark of the proximal joint (p_S of eq 14)
    upper_dof: str  # adjusted by eq (13)
    lower_dof: str  # adjusted by eq (15)
    upper_length: str  # model parameter names
    lower_length: str
    is_arm: bool


LIMBS = (
    Limb("left_arm", "left_upper_arm", "left_forearm", "left_shoulder", "left_shoulder_abduction",
         "left_shoulder_rotation", "upper_arm_length", "forearm_length", True),
    Limb("right_arm", "right_upper_arm", "right_forearm", "right_shoulder", "right_shoulder_abduction",
         "right_shoulder_rotation", "upper_arm_length", "forearm_length", True),
    Limb("left_leg", "left_thigh", "left_shank", "left_hip", "left_hip_abduction", "left_knee",
         "thigh_length", "lower_leg_length", False),
    Limb("right_leg", "right_thigh", "right_shank", "right_hip", "right_hip_abduction", "right_knee",
         "thigh_length", "lower_leg_length", False),
)


@dataclass(frozen=True)
class DanceConfig:
    """Parameters of the avoidance and joining laws.

    Attributes
    ----------
    theta_col : float
        Collision-avoidance angle of eqs (13)-(16), radians (not given by the paper).
    threshold_m : float
        d_t of eq (16) (paper: 2 cm).
    factor : float
        f of eq (16) (paper: 2.5).
    max_iterations : int
        Repetitions of the correction in the ``iterate+smooth_join`` variant.
    max_step : float
        Largest single correction (radians) in the ``iterate+smooth_join`` variant; the paper's law has none, and
        ``1 / d_S`` grows without bound for a contact near the joint.
    min_lever : float
        Floor of d_S in the ``iterate+smooth_join`` variant (the paper's law divides by it).
    """

    theta_col: float = float(np.deg2rad(2.0))
    threshold_m: float = PAPER_THRESHOLD_M
    factor: float = PAPER_FACTOR
    max_iterations: int = 8
    max_step: float = float(np.deg2rad(5.0))
    min_lever: float = 0.25

    def as_dict(self) -> dict:
        return asdict(self)


def _param(model, name: str) -> float:
    p = model.parameters[name]
    return float(p.value if hasattr(p, "value") else p)


@dataclass
class PairEvaluator:
    """Signed distances of selected collision pairs, with a chosen model.

    ``collision_model`` is ``"exact"`` or ``"paper"``; pairs the paper does not define (two elliptic
    volumes) fall back to the exact distance. Distances are the geometry's, with no allowance. Volumes are packed straight from the
    posed model into kernel arrays: the geometry is trusted, so per-call shape validation is skipped.
    """

    model: object
    collision_model: str = "exact"

    def __post_init__(self):
        if self.collision_model not in ("exact", "paper"):
            raise ValueError(f"collision_model: expected 'exact' or 'paper', got {self.collision_model!r}")
        kinds = [v.kind for v in self.model.volumes]
        self._elliptic = np.array([k in ("ellipsoid", "elliptical_capsule") for k in kinds])
        self._is_capsule = np.array([k == "capsule" for k in kinds])
        self._ones = np.ones((len(kinds), 3))
        pairs = self.model.pairs
        ea, eb = self._elliptic[pairs[:, 0]], self._elliptic[pairs[:, 1]]
        self._paper_round = ~ea & ~eb
        self._paper_mixed = ea ^ eb

    def _pack(self, poses):
        """Kernel arrays (..., V, ...) of every volume (:func:`reference_impl.pack_posed`)."""
        return pack_posed(poses.center, poses.rotation, poses.semi_axes, poses.half_length, poses.radius,
                          self._elliptic, self._elliptic | self._is_capsule)

    def evaluate(self, poses, rows=None, exact: bool = False):
        """Distances of ``rows`` of ``model.pairs`` (default all) for the posture(s) in ``poses``.

        Returns
        -------
        d : array, shape (..., R)
            Signed distance, metres.
        p_first, p_second : array, shape (..., R, 3)
            Witness points on the pair's first and second volume.
        n_first_to_second : array, shape (..., R, 3)
        """
        rows = np.arange(len(self.model.pairs)) if rows is None else np.asarray(rows, dtype=np.int64)
        packed = self._pack(poses)
        lead = poses.center.shape[:-2]
        first, second = self.model.pairs[rows, 0], self.model.pairs[rows, 1]
        axis = len(lead)
        flat = lambda arrays, idx: [np.take(a, idx, axis=axis).reshape((-1,) + a.shape[axis + 1:])  # noqa: E731
                                    for a in arrays]
        res = signed_distance_packed(flat(packed, first), flat(packed, second))
        d, p1, p2, n12 = res.distance, res.point_a, res.point_b, res.normal
        if self.collision_model == "paper" and not exact:
            d, p1, p2, n12 = self._paper(poses, rows, d, p1, p2, n12, lead)
        shape = lead + (len(rows),)
        return (d.reshape(shape), p1.reshape(shape + (3,)), p2.reshape(shape + (3,)),
                n12.reshape(shape + (3,)))

    def _paper(self, poses, rows, d, p1, p2, n12, lead):
        """Replace the exact numbers by the paper's where the paper defines the pair."""
        reps = int(np.prod(lead)) if lead else 1
        defined = self._paper_round[rows] | self._paper_mixed[rows]
        sel = np.tile(defined, reps)
        d, p1, p2, n12 = d.copy(), p1.copy(), p2.copy(), n12.copy()
        if sel.any():
            packed = self._pack(poses)
            first, second = self.model.pairs[rows[defined], 0], self.model.pairs[rows[defined], 1]
            axis = len(lead)
            flat = lambda arrays, idx: [np.take(a, idx, axis=axis).reshape((-1,) + a.shape[axis + 1:])  # noqa: E731
                                        for a in arrays]
            res = paper_signed_distance_packed(flat(packed, first), flat(packed, second))
            d[sel], p1[sel], p2[sel], n12[sel] = res.distance, res.point_a, res.point_b, res.normal
        return d, p1, p2, n12


def _limb_of(volume: str):
    for limb in LIMBS:
        if volume in (limb.upper, limb.lower):
            return limb
    return None


def scope_rows(model, scope: str) -> np.ndarray:
    """Rows of ``model.pairs`` in a scope: ``arms_torso`` (an arm segment against a torso volume) or
    ``whole_body`` (every pair)."""
    if scope == "whole_body":
        return np.arange(len(model.pair_names), dtype=np.int64)
    if scope != "arms_torso":
        raise ValueError(f"scope: expected one of {', '.join(SCOPES)}, got {scope!r}")
    arm = {v for limb in LIMBS if limb.is_arm for v in (limb.upper, limb.lower)}
    return np.array([r for r, (a, b) in enumerate(model.pair_names)
                     if (a in arm and b in TORSO_VOLUMES) or (b in arm and a in TORSO_VOLUMES)], dtype=np.int64)


def scope_dofs(model, scope: str) -> np.ndarray:
    """Joints a scope controls: the waist and the arms (``arms_torso``) or all (``whole_body``)."""
    if scope == "whole_body":
        return np.arange(model.n_dof)
    keep = ("waist_", "_shoulder_", "_elbow")
    return np.array([i for i, n in enumerate(model.dof_names) if any(k in n for k in keep)], dtype=np.int64)


def _moving_rows(model, scope: str = "whole_body") -> dict[str, np.ndarray]:
    """For each limb, the pair rows (of the scope) whose collisions move it (Table I rules)."""
    in_scope = set(scope_rows(model, scope).tolist())
    out = {limb.name: [] for limb in LIMBS}
    for row, (a, b) in enumerate(model.pair_names):
        if row not in in_scope:
            continue
        la, lb = _limb_of(a), _limb_of(b)
        for mine, other in ((la, lb), (lb, la)):
            if mine is None:
                continue
            if other is None or other.is_arm == mine.is_arm or mine.is_arm:
                # torso/head/neck: the limb moves; arm-arm and leg-leg: both; arm-leg: only the arm
                out[mine.name].append(row)
    return {k: np.array(sorted(set(v)), dtype=np.int64) for k, v in out.items()}


class _Posture:
    """One frame being corrected: q, and the distances of the pairs of interest."""

    def __init__(self, evaluator: PairEvaluator, q: np.ndarray):
        self.ev = evaluator
        self.model = evaluator.model
        self.q = q.copy()
        self._joint_of_dof = {j.dof: (k, j.child) for k, j in enumerate(self.model.joints) if j.dof >= 0}

    def distances(self, rows):
        return self.ev.evaluate(volume_poses(self.model, self.q), rows)

    def sense(self, row: int, dof: int, p_c: np.ndarray, away: np.ndarray) -> float:
        """+1 if increasing q[dof] moves the collision point ``p_c`` along ``away``, else -1.

        ``d(p_c)/d(q) = axis x (p_c - joint)``; ``away`` is the unit normal pointing from the other
        volume towards the limb, along which the distance grows.
        """
        from scabench.motion.humanoid.kinematics import forward_kinematics

        k, child = self._joint_of_dof[dof]
        frames = forward_kinematics(self.model, self.q)
        joint = frames.positions[self.model.body_index(child)]
        velocity = np.cross(frames.joint_axes[k], p_c - joint)
        return 1.0 if float(velocity @ away) >= 0.0 else -1.0


def _contact(model, row, limb, p1, p2, n12):
    """Collision point on the limb and the unit direction (from the other volume) that frees it."""
    a, _ = model.pair_names[row]
    if a in (limb.upper, limb.lower):
        return p1, -n12
    return p2, n12


def _segment_hit(model, row, limb) -> str:
    a, b = model.pair_names[row]
    return limb.lower if limb.lower in (a, b) else limb.upper


def _correct_limb(post: _Posture, limb: Limb, rows: np.ndarray, cfg: DanceConfig, repeat: bool) -> None:
    """Eqs (13)-(15) for one limb of one posture (repeated until clear when ``repeat``)."""
    model = post.model
    up = model.dof_index(limb.upper_dof)
    low = model.dof_index(limb.lower_dof)
    lower_bound, upper_bound = model.lower, model.upper
    for _ in range(cfg.max_iterations if repeat else 1):
        d, p1, p2, n12 = post.distances(rows)
        worst = int(np.argmin(d))
        if d[worst] > 0:
            return
        row = int(rows[worst])
        landmarks = _landmark(model, post.q, limb.joint)
        p_c, away = _contact(model, row, limb, p1[worst], p2[worst], n12[worst])
        length = _param(model, limb.upper_length if _segment_hit(model, row, limb) == limb.upper else limb.lower_length)
        delta = _step(avoidance_angle(d[worst], _lever(p_c, landmarks, length, cfg, repeat), cfg.theta_col), cfg, repeat)
        post.q[up] = np.clip(post.q[up] + post.sense(row, up, p_c, away) * delta, lower_bound[up], upper_bound[up])
        # Eq (15): the lower segment alone, if it still collides.
        lower_rows = np.array([r for r in rows if limb.lower in model.pair_names[r]], dtype=np.int64)
        if len(lower_rows):
            d2, q1, q2, m12 = post.distances(lower_rows)
            k = int(np.argmin(d2))
            if d2[k] <= 0:
                row2 = int(lower_rows[k])
                p_c, away = _contact(model, row2, limb, q1[k], q2[k], m12[k])
                lever = _lever(p_c, landmarks, _param(model, limb.lower_length), cfg, repeat)
                delta = _step(avoidance_angle(d2[k], lever, cfg.theta_col), cfg, repeat)
                post.q[low] = np.clip(post.q[low] + post.sense(row2, low, p_c, away) * delta, lower_bound[low],
                                      upper_bound[low])


def _landmark(model, q, name):
    from scabench.motion.humanoid.kinematics import landmark_positions

    return landmark_positions(model, q, [name])[0]


def _lever(p_c, joint, length, cfg: DanceConfig, bounded: bool) -> float:
    """Eq (14); the iterated variant floors it so a contact next to the joint cannot demand a huge angle."""
    d_s = float(lever_ratio(p_c, joint, length))
    return max(d_s, cfg.min_lever) if bounded else d_s


def _step(delta: float, cfg: DanceConfig, repeat: bool) -> float:
    """Our variant bounds each repeated step; the paper's law is applied as written."""
    return min(delta, cfg.max_step) if repeat else delta


def _join_limb(post: _Posture, limb: Limb, rows, d, p1, p2, n12, cfg: DanceConfig, mode: str) -> bool:
    """Eq (16) (or our blend) for one limb, from the distances ``d`` of its rows at the frame's start.

    ``mode`` is a :class:`Reading`'s ``join``. Returns True when the band held the limb (``"band"``:
    eq 16 stands in for eqs 13/15, which then are not applied).
    """
    model = post.model
    edge = cfg.threshold_m - BAND_EDGE_TOL_M
    if mode == "band":
        inside = np.abs(d) < edge
        if not inside.any() or d.min() <= -edge:
            return False
        k = int(np.argmin(d))
    else:
        inside = (d > 0) & (d < edge)
        if not inside.any():
            return False
        k = int(np.argmin(np.where(inside, d, np.inf)))
    row = int(rows[k])
    p_c, away = _contact(model, row, limb, p1[k], p2[k], n12[k])
    upper_hit = _segment_hit(model, row, limb) == limb.upper
    dof = model.dof_index(limb.upper_dof if (mode in ("abduction", "smooth") or upper_hit) else limb.lower_dof)
    if mode == "smooth":
        length = _param(model, limb.upper_length if upper_hit else limb.lower_length)
        at_contact = avoidance_angle(0.0, _lever(p_c, _landmark(model, post.q, limb.joint), length, cfg, True),
                                     cfg.theta_col)
        delta = float(blended_joining_angle(d[k], at_contact, cfg.threshold_m))
    else:
        delta = float(joining_angle(d[k], cfg.theta_col, cfg.threshold_m, cfg.factor, two_sided=mode == "band"))
    if delta > 0:
        post.q[dof] = np.clip(post.q[dof] + post.sense(row, dof, p_c, away) * delta, model.lower[dof], model.upper[dof])
    return mode == "band"


def _correct_frame(post: _Posture, reading: Reading, moving: dict, d, p1, p2, n12, cfg: DanceConfig) -> None:
    """Steps 5-6 of Sec. IV.D for one frame: joining (if the reading has it), then eqs (13)-(15)."""
    for limb in LIMBS:
        rows = moving[limb.name]
        if not len(rows):
            continue
        held = False
        if reading.join:
            held = _join_limb(post, limb, rows, d[rows], p1[rows], p2[rows], n12[rows], cfg, reading.join)
        if not held and ((d[rows] <= 0).any() or reading.repeat):
            _correct_limb(post, limb, rows, cfg, repeat=reading.repeat)


def correct_trajectory(model, q_ik: np.ndarray, variant: str, collision_model: str = "exact",
                       config: DanceConfig | None = None, progress=None, scope: str = "whole_body") -> np.ndarray:
    """Apply a variant's avoidance to every frame.

    Parameters
    ----------
    model : Humanoid
    q_ik : array, shape (T, n_dof)
        Joint angles from the IK (the desired motion).
    variant : str
        One of :data:`VARIANTS`.
    collision_model : str
        ``"exact"`` or ``"paper"``: which distance the law reacts to.
    config : DanceConfig, optional
    progress : callable, optional
        Called with the number of frames done since the last call.
    scope : str
        One of :data:`SCOPES`: the pairs the law reacts to.

    Returns
    -------
    q : array, shape (T, n_dof)
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant: expected one of {', '.join(VARIANTS)}, got {variant!r}")
    config = DanceConfig() if config is None else config
    reading = READINGS[variant]
    q_ik = np.asarray(q_ik, dtype=np.float64)
    if variant == "none":
        if progress is not None:
            progress(len(q_ik))
        return q_ik.copy()
    ev = PairEvaluator(model, collision_model)
    moving = _moving_rows(model, scope)
    rows = np.unique(np.concatenate([r for r in moving.values()] + [np.zeros(0, dtype=np.int64)]))
    # One batched pass over the whole clip finds the frames that need any work.
    d_all, p1_all, p2_all, n_all = ev.evaluate(volume_poses(model, q_ik))
    near = d_all[:, rows] < config.threshold_m - BAND_EDGE_TOL_M if reading.join else d_all[:, rows] <= 0
    active = near.any(axis=1)
    q_out = q_ik.copy()
    for t in range(len(q_ik)):
        start = q_ik[t]
        if reading.accumulate and t > 0:
            start = model.clip_to_limits(q_out[t - 1] + (q_ik[t] - q_ik[t - 1]))
        carried = reading.accumulate and t > 0 and np.any(start != q_ik[t])
        if carried:
            d, p1, p2, n12 = (np.full(x.shape, np.inf if x.ndim == 1 else 0.0) for x in
                              (d_all[t], p1_all[t], p2_all[t], n_all[t]))
            d[rows], p1[rows], p2[rows], n12[rows] = ev.evaluate(volume_poses(model, start), rows)
        elif active[t]:
            d, p1, p2, n12 = d_all[t], p1_all[t], p2_all[t], n_all[t]
        else:
            continue
        post = _Posture(ev, start)
        _correct_frame(post, reading, moving, d, p1, p2, n12, config)
        q_out[t] = post.q
    if progress is not None:
        progress(len(q_ik))
    return q_out


def dance_metrics(model, q: np.ndarray, q_ik: np.ndarray, fps: float, wrist_targets: np.ndarray,
                  evaluator: PairEvaluator | None = None, elbow_targets: np.ndarray | None = None,
                  scope: str = "whole_body") -> tuple[dict, np.ndarray]:
    """Metrics of one corrected trajectory in one scope, measured with the exact model.

    Parameters
    ----------
    model : Humanoid
    q, q_ik : array, shape (T, n_dof)
        Corrected and desired (uncorrected IK) joint angles.
    fps : float
    wrist_targets : array, shape (T, 2, 3)
        Mocap wrist targets (left, right) in the humanoid's frame.
    evaluator : PairEvaluator, optional
    elbow_targets : array, shape (T, 2, 3), optional
        Mocap elbow targets (left, right); without them ``elbow_error_rms_m`` is NaN.
    scope : str
        One of :data:`SCOPES`: the pairs penetration is counted on and the joints jerk and
        discontinuities are measured on.

    Returns
    -------
    metrics : dict
        ``max_penetration_m``, ``frames_in_collision``, ``penetration_integral_m_s``,
        ``jerk_rms_rad_s3``, ``jerk_max_rad_s3`` (raw third difference), ``max_joint_step_rad``,
        ``max_joint_speed_rad_s`` (``max_joint_step_rad * fps``), ``tracking_rms_rad``,
        ``wrist_error_rms_m``, ``elbow_error_rms_m``, and those of
        :func:`scabench.motion.metrics.smoothness_metrics`.
    distances : array, shape (T, R)
        Exact distances of the scope's pairs (rows :func:`scope_rows`), metres.
    """
    from scabench.motion.humanoid.kinematics import landmark_positions
    from scabench.motion.metrics import jerk as third_difference
    from scabench.motion.metrics import smoothness_metrics

    ev = evaluator or PairEvaluator(model, "exact")
    rows, dofs = scope_rows(model, scope), scope_dofs(model, scope)
    d = ev.evaluate(volume_poses(model, q), rows, exact=True)[0]
    dt = 1.0 / fps
    penetration = np.maximum(-d, 0.0)
    qs, q0 = q[:, dofs], q_ik[:, dofs]
    jerk = third_difference(qs, fps)
    arm = landmark_positions(model, q, ["left_wrist", "right_wrist", "left_elbow", "right_elbow"])

    def rms_error(points, targets):
        return float(np.sqrt(np.mean(np.sum((points - targets) ** 2, axis=-1))))

    max_step = float(np.abs(np.diff(qs, axis=0)).max()) if len(q) > 1 else 0.0
    metrics = {
        "max_penetration_m": float(penetration.max()) if penetration.size else 0.0,
        "frames_in_collision": int((d < 0).any(axis=1).sum()) if d.size else 0,
        "penetration_integral_m_s": float(penetration.sum() * dt),
        "jerk_rms_rad_s3": float(np.sqrt(np.mean(jerk**2))) if jerk.size else 0.0,
        "jerk_max_rad_s3": float(np.abs(jerk).max()) if jerk.size else 0.0,
        "max_joint_step_rad": max_step,
        "max_joint_speed_rad_s": max_step * fps,
        "tracking_rms_rad": float(np.sqrt(np.mean((qs - q0) ** 2))),
        "wrist_error_rms_m": rms_error(arm[:, :2], wrist_targets),
        "elbow_error_rms_m": float("nan") if elbow_targets is None else rms_error(arm[:, 2:], elbow_targets),
    }
    metrics.update(smoothness_metrics(qs, q0, fps))
    return metrics, d


def timed_correction(model, q_ik, variant, collision_model, config, progress=None, scope="whole_body"):
    """:func:`correct_trajectory` and its wall time in seconds."""
    t0 = time.perf_counter()
    q = correct_trajectory(model, q_ik, variant, collision_model, config, progress, scope)
    return q, time.perf_counter() - t0
