"""Weighted damped least-squares inverse kinematics, the paper's eqs (17)-(18).

Per frame (eq 17)::

    q[k+1] = clip(q[k] + J* v dt),      J* = W^-1 J^T (J W^-1 J^T + lambda^2 I)^-1     (eq 18)

computed as the equivalent ``(J^T J + lambda^2 W)^-1 J^T``. The task velocity adds a feedback term
on the tracking error (closed-loop IK), orientation rows are rotation vectors scaled to metres, and
further DLS steps per frame (``IKOptions.iterations``) correct what is left. ``W`` is the joint-limit
weighting of Chan & Dubey, with the direction of motion judged from a ``W = I`` predictor step in
the same frame. Joint angles are finally clamped to the limits and to the actuator speed bound
(``IKOptions.max_joint_speed``).

Details (the feedback term, orientation tasks, the weighting): docs/motion.md#inverse-kinematics
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from scabench.motion.humanoid.kinematics import _angular_jacobian, _fk, _fk_buffers, _point, _point_jacobian
from scabench.motion.humanoid.model import Humanoid

__all__ = [
    "IKOptions",
    "IKTargets",
    "IKResult",
    "track",
    "fit_posture",
    "dls_solve",
    "joint_limit_gradient",
    "joint_limit_weights",
    "rotation_vector",
]


@dataclass(frozen=True)
class IKOptions:
    """Parameters of the DLS inverse kinematics.

    Attributes
    ----------
    damping : float
        lambda of eq (18), in metres (task rows are metres). Larger is smoother and slower near
        singularities (an arm straight out sideways, a straight elbow), smaller tracks tighter.
    feedback : float
        ``K dt``, the fraction of the current tracking error corrected per frame (0 < feedback <= 1).
    orientation_scale : float
        Metres per radian of orientation error: weight of orientation rows against position rows.
    max_weight : float
        Cap on ``W_ii`` (it is infinite at a limit).
    iterations : int
        DLS steps per frame; the first follows eq (17), the others correct the remaining error to
        the frame's target, so that a frame's lag does not carry into the next one.
    joint_limit_weighting : bool
        Use the W of Chan & Dubey (True) or W = I (False). Limits are clamped either way.
    max_joint_speed : float
        Actuator speed bound, rad/s: no joint moves more than ``max_joint_speed * dt`` per frame
        (``inf`` for none). It is a property of the robot, not a filter: where the mocap demands
        more (a pass beside the shoulder chart's singular line, a glitch in the capture) the IK
        falls behind its targets instead of flipping, and :func:`track` reports the frames at the
        bound. The default, 25 rad/s, is above the fastest limb-segment rotation of real dance
        capture (about 18 rad/s in the shipped clips) and below human peak joint speeds in throwing.
    """

    damping: float = 0.04
    feedback: float = 1.0
    orientation_scale: float = 0.3
    max_weight: float = 1e6
    iterations: int = 3
    joint_limit_weighting: bool = True
    max_joint_speed: float = 25.0

    def __post_init__(self):
        if not (np.isfinite(self.damping) and self.damping >= 0):
            raise ValueError(f"damping: must be >= 0, got {self.damping!r}")
        if not (0 < self.feedback <= 1):
            raise ValueError(f"feedback: must be in (0, 1], got {self.feedback!r}")
        if not (np.isfinite(self.orientation_scale) and self.orientation_scale > 0):
            raise ValueError(f"orientation_scale: must be > 0, got {self.orientation_scale!r}")
        if not self.max_weight >= 1:
            raise ValueError(f"max_weight: must be >= 1, got {self.max_weight!r}")
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise ValueError(f"iterations: must be an integer >= 1, got {self.iterations!r}")
        if not self.max_joint_speed > 0:
            raise ValueError(f"max_joint_speed: must be > 0 rad/s (inf for no bound), got {self.max_joint_speed!r}")


@dataclass(frozen=True)
class IKTargets:
    """Target trajectories of the IK tasks.

    Attributes
    ----------
    landmarks : tuple of str, length K
        Landmarks with a position task.
    positions : ndarray, shape (T, K, 3)
        Their target positions in the base frame (metres).
    bodies : tuple of str, length M
        Bodies with an orientation task.
    rotations : ndarray, shape (T, M, 3, 3)
        Their target orientations in the base frame.
    position_weights : ndarray, shape (K,)
    rotation_weights : ndarray, shape (M,)
    """

    landmarks: tuple
    positions: np.ndarray
    bodies: tuple = ()
    rotations: np.ndarray | None = None
    position_weights: np.ndarray | None = None
    rotation_weights: np.ndarray | None = None

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0] if len(self.landmarks) else self.rotations.shape[0]

    def frame(self, k: int) -> IKTargets:
        """The targets of one frame, as a one-frame IKTargets."""
        return IKTargets(
            self.landmarks,
            self.positions[k : k + 1],
            self.bodies,
            None if self.rotations is None else self.rotations[k : k + 1],
            self.position_weights,
            self.rotation_weights,
        )


@dataclass(frozen=True)
class IKResult:
    """Result of :func:`track`.

    Attributes
    ----------
    q : ndarray, shape (T, n_dof)
        Joint trajectory; ``q[0]`` is the initial posture.
    weights : ndarray, shape (T, n_dof)
        Diagonal of W used for the step into each frame (row 0: ones).
    dt : float
    options : IKOptions
    at_speed_bound : ndarray of bool, shape (T, n_dof)
        Joints whose step into each frame was stopped by ``options.max_joint_speed`` (row 0: False).
    """

    q: np.ndarray
    weights: np.ndarray
    dt: float
    options: IKOptions
    at_speed_bound: np.ndarray


# --- plain-numpy reference formulas (used by tests and for single steps) -------------------------


def dls_solve(J, v, weights, damping) -> np.ndarray:
    """Eq (18) literally: ``W^-1 J^T (J W^-1 J^T + lambda^2 I)^-1 v``.

    Parameters
    ----------
    J : array-like, shape (m, n)
    v : array-like, shape (m,)
    weights : array-like, shape (n,)
        Diagonal of W (> 0).
    damping : float

    Returns
    -------
    ndarray, shape (n,)
    """
    J = np.asarray(J, dtype=np.float64)
    w_inv = 1.0 / np.asarray(weights, dtype=np.float64)
    JW = J * w_inv
    A = JW @ J.T + damping**2 * np.eye(J.shape[0])
    return w_inv * (J.T @ np.linalg.solve(A, np.asarray(v, dtype=np.float64)))


def joint_limit_gradient(q, lower, upper) -> np.ndarray:
    """dH/dq of the joint-limit criterion ``H = sum (u - l)^2 / (4 (u - q)(q - l))``.

    Parameters
    ----------
    q, lower, upper : array-like, shape (n,)
        ``lower < q < upper`` (q at a limit gives inf).

    Returns
    -------
    ndarray, shape (n,)
    """
    q, lower, upper = (np.asarray(x, dtype=np.float64) for x in (q, lower, upper))
    span = upper - lower
    with np.errstate(divide="ignore"):
        return span**2 * (2 * q - upper - lower) / (4 * (upper - q) ** 2 * (q - lower) ** 2)


def joint_limit_weights(q, dq, lower, upper, max_weight=1e6) -> np.ndarray:
    """Diagonal of W: ``1 + |dH/dq_i|`` for joints moving (by ``dq``) towards their nearer limit, else 1.

    Parameters
    ----------
    q, dq, lower, upper : array-like, shape (n,)
    max_weight : float

    Returns
    -------
    ndarray, shape (n,)
    """
    grad = joint_limit_gradient(q, lower, upper)
    towards = np.asarray(dq) * grad > 0
    w = np.where(towards, 1.0 + np.abs(grad), 1.0)
    return np.minimum(np.nan_to_num(w, nan=max_weight, posinf=max_weight), max_weight)


def rotation_vector(R) -> np.ndarray:
    """Rotation vector (axis * angle) of rotation matrices, shape (..., 3) for R of shape (..., 3, 3)."""
    R = np.asarray(R, dtype=np.float64)
    flat = R.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 3))
    for i in range(flat.shape[0]):
        _rotvec(flat[i], out[i])
    return out.reshape(R.shape[:-2] + (3,))


# --- kernels ------------------------------------------------------------------------------------


@nb.njit(cache=True)
def _rotvec(R, out):
    """log of a rotation matrix as a rotation vector."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    angle = np.arccos(c)
    vx = R[2, 1] - R[1, 2]
    vy = R[0, 2] - R[2, 0]
    vz = R[1, 0] - R[0, 1]
    if angle < 1e-6:
        out[0], out[1], out[2] = 0.5 * vx, 0.5 * vy, 0.5 * vz
    elif angle < np.pi - 1e-4:
        f = angle / (2.0 * np.sin(angle))
        out[0], out[1], out[2] = f * vx, f * vy, f * vz
    else:
        # Near pi: the axis is the dominant column of R + I.
        k = 0
        if R[1, 1] > R[k, k]:
            k = 1
        if R[2, 2] > R[k, k]:
            k = 2
        ax = np.empty(3)
        for i in range(3):
            ax[i] = R[i, k] + (1.0 if i == k else 0.0)
        n = np.sqrt(ax[0] ** 2 + ax[1] ** 2 + ax[2] ** 2)
        sign = 1.0
        if ax[0] * vx + ax[1] * vy + ax[2] * vz < 0:
            sign = -1.0
        for i in range(3):
            out[i] = sign * angle * ax[i] / n


@nb.njit(cache=True)
def _relative_rotvec(Ra, Rb, out):
    """log(Ra Rb^T): the world-frame rotation taking orientation Rb to Ra."""
    M = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            M[i, j] = Ra[i, 0] * Rb[j, 0] + Ra[i, 1] * Rb[j, 1] + Ra[i, 2] * Rb[j, 2]
    _rotvec(M, out)


@nb.njit(cache=True)
def _limit_weights(q, dq, lower, upper, max_weight, out):
    for i in range(q.shape[0]):
        span = upper[i] - lower[i]
        eps = 1e-9 * span
        qi = min(upper[i] - eps, max(lower[i] + eps, q[i]))
        grad = span * span * (2.0 * qi - upper[i] - lower[i]) / (4.0 * (upper[i] - qi) ** 2 * (qi - lower[i]) ** 2)
        w = 1.0
        if dq[i] * grad > 0.0:
            w = min(1.0 + abs(grad), max_weight)
        out[i] = w


@nb.njit(cache=True)
def _build_tasks(q, k_now, k_next, first, feedback, pos_body, pos_local, pos_targets, pos_w,
                 ori_body, ori_targets, ori_w, ori_scale, parent_body, origin, axis, dof, mask,
                 R, p, axis_w, J, rhs):
    """Fill J (m, n) and rhs (m,) for the step from frame k_now towards k_next at posture q."""
    _fk(q, parent_body, origin, axis, dof, R, p, axis_w)
    J[:, :] = 0.0
    x = np.empty(3)
    w3 = np.empty(3)
    row = 0
    for t in range(pos_body.shape[0]):
        _point(R, p, pos_body[t], pos_local[t], x)
        _point_jacobian(x, pos_body[t], p, axis_w, dof, mask, J, row)
        s = np.sqrt(pos_w[t])
        for i in range(3):
            for c in range(J.shape[1]):
                J[row + i, c] *= s
            if first:
                v = (pos_targets[k_next, t, i] - pos_targets[k_now, t, i]) + feedback * (pos_targets[k_now, t, i] - x[i])
            else:
                v = pos_targets[k_next, t, i] - x[i]
            rhs[row + i] = s * v
        row += 3
    for t in range(ori_body.shape[0]):
        s = np.sqrt(ori_w[t]) * ori_scale
        _angular_jacobian(ori_body[t], axis_w, dof, mask, J, row, s)
        if first:
            _relative_rotvec(ori_targets[k_next, t], ori_targets[k_now, t], w3)
            _relative_rotvec(ori_targets[k_now, t], R[ori_body[t]], x)
            for i in range(3):
                rhs[row + i] = s * (w3[i] + feedback * x[i])
        else:
            _relative_rotvec(ori_targets[k_next, t], R[ori_body[t]], x)
            for i in range(3):
                rhs[row + i] = s * x[i]
        row += 3


@nb.njit(cache=True)
def _solve_spd(A, b, L, out):
    """Solve A x = b for symmetric positive definite A (n small) by Cholesky; L is scratch (n, n)."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        d = np.sqrt(s) if s > 0.0 else 1e-300
        L[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


@nb.njit(cache=True)
def _weighted_step(J, rhs, active, lower, upper, q, damping, max_weight, use_weights, w_out, dq):
    """dq = (J^T J + lambda^2 W)^-1 J^T rhs, W from a W = I predictor step; inactive joints fixed."""
    m, n = J.shape
    A = np.empty((n, n))
    g = np.empty(n)
    L = np.empty((n, n))
    for i in range(n):
        s = 0.0
        for r in range(m):
            s += J[r, i] * rhs[r]
        g[i] = s if active[i] else 0.0
        for c in range(i + 1):
            s = 0.0
            if active[i] and active[c]:
                for r in range(m):
                    s += J[r, i] * J[r, c]
            A[i, c] = s
            A[c, i] = s
        if not active[i]:
            A[i, i] = 1.0
    lam2 = damping * damping
    if use_weights:
        for i in range(n):
            if active[i]:
                A[i, i] += lam2
        _solve_spd(A, g, L, dq)
        for i in range(n):
            if active[i]:
                A[i, i] -= lam2
        _limit_weights(q, dq, lower, upper, max_weight, w_out)
    else:
        w_out[:] = 1.0
    for i in range(n):
        if active[i]:
            A[i, i] += lam2 * w_out[i]
    _solve_spd(A, g, L, dq)


@nb.njit(cache=True)
def _track(q0, pos_body, pos_local, pos_targets, pos_w, ori_body, ori_targets, ori_w, ori_scale,
           parent_body, origin, axis, dof, mask, lower, upper, active, damping, feedback, max_weight,
           iterations, use_weights, n_frames, max_step):
    n = q0.shape[0]
    m = 3 * (pos_body.shape[0] + ori_body.shape[0])
    qs = np.empty((n_frames, n))
    ws = np.ones((n_frames, n))
    bound = np.zeros((n_frames, n), dtype=np.bool_)
    R, p, axis_w = _fk_buffers(parent_body, mask)
    J = np.zeros((m, n))
    rhs = np.zeros(m)
    w = np.ones(n)
    dq = np.zeros(n)
    q = q0.copy()
    qs[0] = q
    for k in range(n_frames - 1):
        for it in range(iterations):
            _build_tasks(q, k, k + 1, it == 0, feedback, pos_body, pos_local, pos_targets, pos_w, ori_body,
                         ori_targets, ori_w, ori_scale, parent_body, origin, axis, dof, mask, R, p, axis_w, J, rhs)
            _weighted_step(J, rhs, active, lower, upper, q, damping, max_weight, use_weights, w, dq)
            # Joint limits and the joint-speed bound together: a box around the frame's start posture.
            for i in range(n):
                lo = max(lower[i], qs[k, i] - max_step)
                hi = min(upper[i], qs[k, i] + max_step)
                q[i] = min(hi, max(lo, q[i] + dq[i]))
        qs[k + 1] = q
        ws[k + 1] = w
        for i in range(n):
            bound[k + 1, i] = abs(q[i] - qs[k, i]) >= max_step * (1.0 - 1e-12)
    return qs, ws, bound


# --- public API ---------------------------------------------------------------------------------


def _task_arrays(model: Humanoid, targets: IKTargets):
    K, M = len(targets.landmarks), len(targets.bodies)
    if K == 0 and M == 0:
        raise ValueError("targets: no position or orientation task")
    T = targets.n_frames
    lm = model.landmark_indices(targets.landmarks) if K else np.zeros(0, dtype=np.int64)
    pos = np.asarray(targets.positions, dtype=np.float64) if K else np.zeros((T, 0, 3))
    if pos.shape != (T, K, 3) or not np.all(np.isfinite(pos)):
        raise ValueError(f"targets.positions: expected finite values of shape ({T}, {K}, 3), got {pos.shape}")
    bodies = np.array([model.body_index(b) for b in targets.bodies], dtype=np.int64) if M else np.zeros(0, dtype=np.int64)
    rot = np.asarray(targets.rotations, dtype=np.float64) if M else np.zeros((T, 0, 3, 3))
    if rot.shape != (T, M, 3, 3) or not np.all(np.isfinite(rot)):
        raise ValueError(f"targets.rotations: expected finite values of shape ({T}, {M}, 3, 3), got {rot.shape}")
    pw = np.ones(K) if targets.position_weights is None else np.asarray(targets.position_weights, dtype=np.float64)
    rw = np.ones(M) if targets.rotation_weights is None else np.asarray(targets.rotation_weights, dtype=np.float64)
    if pw.shape != (K,) or np.any(pw < 0) or rw.shape != (M,) or np.any(rw < 0):
        raise ValueError("targets: weights must be non-negative, one per task")
    return (
        np.ascontiguousarray(model.landmark_body[lm]),
        np.ascontiguousarray(model.landmark_local[lm]),
        np.ascontiguousarray(pos),
        pw,
        bodies,
        np.ascontiguousarray(rot),
        rw,
    )


def _active_mask(model: Humanoid, active) -> np.ndarray:
    """Boolean mask, shape (n_dof,), from None (all), joint names, indices or a boolean mask."""
    if active is None:
        return np.ones(model.n_dof, dtype=bool)
    items = list(active)
    if len(items) == model.n_dof and all(isinstance(a, (bool, np.bool_)) for a in items):
        return np.array(items, dtype=bool)
    mask = np.zeros(model.n_dof, dtype=bool)
    for a in items:
        mask[model.dof_index(a) if isinstance(a, str) else int(a)] = True
    return mask


def track(model: Humanoid, targets: IKTargets, q0, dt: float, options: IKOptions | None = None, active=None) -> IKResult:
    """Integrate the weighted DLS IK (eqs 17-18) through a target trajectory.

    Parameters
    ----------
    model : Humanoid
    targets : IKTargets
        T frames of targets; the step from frame k to k + 1 uses the targets of both.
    q0 : array-like, shape (n_dof,)
        Posture at frame 0 (clamped to the limits), e.g. from :func:`fit_posture`.
    dt : float
        Frame interval in seconds. Eq 17's ``v dt`` is formed from target differences; ``dt`` sets
        the per-frame step that ``options.max_joint_speed`` allows.
    options : IKOptions, optional
    active : sequence of str or int, optional
        Joints the IK may move (default all); the others stay at ``q0``.

    Returns
    -------
    IKResult
    """
    options = options or IKOptions()
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: must be > 0, got {dt!r}")
    q0 = model.clip_to_limits(model.check_q(q0, "q0"))
    if q0.ndim != 1:
        raise ValueError(f"q0: expected shape ({model.n_dof},), got {q0.shape}")
    arrays = _task_arrays(model, targets)
    qs, ws, bound = _track(
        q0, *arrays, options.orientation_scale, model.joint_parent_body, model.joint_origin,
        model.joint_axis, model.joint_dof, model.body_joint_mask, model.lower, model.upper,
        _active_mask(model, active), options.damping, options.feedback, options.max_weight, options.iterations,
        options.joint_limit_weighting, targets.n_frames, options.max_joint_speed * dt,
    )
    return IKResult(qs, ws, float(dt), options, bound)


def _residual_fn(model: Humanoid, targets: IKTargets, options: IKOptions, active_idx: np.ndarray, q_fixed: np.ndarray):
    """Residuals and Jacobian of a one-frame fit, in metres (orientation via the Frobenius norm of
    ``R - R_target``, which is ``sqrt(2) * theta`` for small angles, hence the 1/sqrt(2))."""
    pos_body, pos_local, pos, pw, bodies, rot, rw = _task_arrays(model, targets)
    sp = np.sqrt(pw)
    sr = np.sqrt(rw) * options.orientation_scale / np.sqrt(2.0)
    n_b, n_j = model.n_bodies, len(model.joints)
    R = np.empty((n_b, 3, 3))
    p = np.empty((n_b, 3))
    axis_w = np.empty((n_j, 3))
    K, M = len(pos_body), len(bodies)

    def full(x):
        q = q_fixed.copy()
        q[active_idx] = x
        return q

    def fk(x):
        _fk(full(x), model.joint_parent_body, model.joint_origin, model.joint_axis, model.joint_dof, R, p, axis_w)

    def residual(x):
        fk(x)
        out = np.empty(3 * K + 9 * M)
        pt = np.empty(3)
        for t in range(K):
            _point(R, p, pos_body[t], pos_local[t], pt)
            out[3 * t : 3 * t + 3] = sp[t] * (pt - pos[0, t])
        for t in range(M):
            out[3 * K + 9 * t : 3 * K + 9 * t + 9] = sr[t] * (R[bodies[t]] - rot[0, t]).ravel()
        return out

    def jacobian(x):
        fk(x)
        Jp = np.zeros((3 * K, model.n_dof))
        pt = np.empty(3)
        for t in range(K):
            _point(R, p, pos_body[t], pos_local[t], pt)
            _point_jacobian(pt, pos_body[t], p, axis_w, model.joint_dof, model.body_joint_mask, Jp, 3 * t)
            Jp[3 * t : 3 * t + 3] *= sp[t]
        Jo = np.zeros((9 * M, model.n_dof))
        for t in range(M):
            b = bodies[t]
            for j, d in enumerate(model.joint_dof):
                if d >= 0 and model.body_joint_mask[b, j]:
                    a = axis_w[j]
                    skew = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
                    Jo[9 * t : 9 * t + 9, d] = sr[t] * (skew @ R[b]).ravel()
        return np.vstack([Jp, Jo])[:, active_idx]

    return residual, jacobian


#: Two fits whose residual norms differ by less than this (metres) reach the targets equally well.
_EQUAL_FIT_M = 1e-6


def _preferred_solution(solutions, lower, upper):
    """The best fit; among fits that reach the targets equally well, the one farthest from the limits.

    A 3-angle chart reaches most postures on two branches (for the shoulder: abduction + 180 deg,
    180 deg - flexion, rotation + 180 deg); the branch near the middle of the ranges is the one a
    tracked motion can continue on without running into a limit.
    """
    norms = np.array([np.sqrt(2.0 * s.cost) for s in solutions])
    tied = [s for s, n in zip(solutions, norms, strict=True) if n <= norms.min() + _EQUAL_FIT_M]
    span = upper - lower
    with np.errstate(divide="ignore"):
        crowding = [float(np.sum(span**2 / (4.0 * (upper - s.x) * (s.x - lower)))) for s in tied]
    return tied[int(np.argmin(crowding))]


def fit_posture(
    model: Humanoid,
    targets: IKTargets,
    q_init=None,
    active=None,
    n_starts: int = 8,
    seed: int = 0,
    options: IKOptions | None = None,
) -> tuple[np.ndarray, float]:
    """Least-squares posture for one frame of targets, within the joint limits (step 2 of IV.D).

    Minimises the task errors (metres; orientation as ``orientation_scale * theta`` for small
    angles) with ``scipy.optimize.least_squares`` (trust-region reflective, analytic Jacobian) from
    ``q_init`` and ``n_starts - 1`` random postures, keeping the best; of fits that reach the targets
    equally well (to 1e-6 m), the one farthest from the joint limits (the criterion H of the
    weighting), so that the tracked motion starts on the branch of the chart it can continue on.

    Parameters
    ----------
    model : Humanoid
    targets : IKTargets
        Only frame 0 is used.
    q_init : array-like, shape (n_dof,), optional
        First start (default: zero posture); also the value of inactive joints.
    active : sequence of str or int, optional
        Joints to fit (default all).
    n_starts : int
    seed : int
        Seed of ``np.random.default_rng`` for the random starts.
    options : IKOptions, optional
        For ``orientation_scale``.

    Returns
    -------
    q : ndarray, shape (n_dof,)
    rms : float
        Root-mean-square residual per task coordinate, metres.
    """
    from scipy.optimize import least_squares

    options = options or IKOptions()
    q_init = model.zero_posture() if q_init is None else model.clip_to_limits(model.check_q(q_init, "q_init"))
    active_idx = np.flatnonzero(_active_mask(model, active))
    residual, jacobian = _residual_fn(model, targets.frame(0), options, active_idx, q_init)
    lo, hi = model.lower[active_idx], model.upper[active_idx]
    rng = np.random.default_rng(seed)
    starts = [q_init[active_idx]] + [rng.uniform(lo, hi) for _ in range(max(0, n_starts - 1))]
    solutions = []
    for x0 in starts:
        # Strictly inside the bounds, as least_squares' trf requires.
        x0 = np.clip(x0, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
        solutions.append(least_squares(residual, x0, jac=jacobian, bounds=(lo, hi), method="trf", x_scale=1.0,
                                       xtol=1e-10, ftol=1e-10))
    best = _preferred_solution(solutions, lo, hi)
    q = q_init.copy()
    q[active_idx] = best.x
    rms = float(np.sqrt(np.mean(best.fun**2))) if best.fun.size else 0.0
    return q, rms
