"""Forward kinematics and analytic Jacobians of the humanoid.

The kernels (``_fk``, ``_point_jacobian``, ...) are numba-compiled, take plain arrays and do no
validation; the public functions check their input and accept one posture, shape (n_dof,), or a
trajectory, shape (T, n_dof).

Conventions: body frames are parallel to their parent's at q = 0; revolute joint j rotates its
child by ``q[dof_j]`` about ``axis_j`` (parent frame) at ``origin_j``. With ``a_j`` the world axis and
``p_j`` the world position of joint j, a point ``x`` fixed to body b has

    dx/dq_j = a_j x (x - p_j)        (j moving b, zero otherwise)

and the angular velocity Jacobian of body b has columns ``a_j``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from scabench.motion.humanoid.model import Humanoid

__all__ = [
    "Frames",
    "forward_kinematics",
    "landmark_positions",
    "landmark_jacobian",
    "orientation_jacobian",
    "body_rotations",
]


@nb.njit(cache=True)
def _axis_angle_matrix(axis, angle, out):
    c, s = np.cos(angle), np.sin(angle)
    t = 1.0 - c
    x, y, z = axis[0], axis[1], axis[2]
    out[0, 0] = t * x * x + c
    out[0, 1] = t * x * y - s * z
    out[0, 2] = t * x * z + s * y
    out[1, 0] = t * x * y + s * z
    out[1, 1] = t * y * y + c
    out[1, 2] = t * y * z - s * x
    out[2, 0] = t * x * z - s * y
    out[2, 1] = t * y * z + s * x
    out[2, 2] = t * z * z + c


@nb.njit(cache=True)
def _fk(q, parent_body, origin, axis, dof, R, p, axis_w):
    """One posture. Fills R (n_bodies, 3, 3), p (n_bodies, 3), axis_w (n_joints, 3) in place."""
    n_joints = parent_body.shape[0]
    local = np.empty((3, 3))
    for i in range(3):
        p[0, i] = 0.0
        for k in range(3):
            R[0, i, k] = 1.0 if i == k else 0.0
    for j in range(n_joints):
        b = parent_body[j]
        c = j + 1
        for i in range(3):
            p[c, i] = p[b, i] + R[b, i, 0] * origin[j, 0] + R[b, i, 1] * origin[j, 1] + R[b, i, 2] * origin[j, 2]
            axis_w[j, i] = R[b, i, 0] * axis[j, 0] + R[b, i, 1] * axis[j, 1] + R[b, i, 2] * axis[j, 2]
        d = dof[j]
        if d < 0:
            for i in range(3):
                for k in range(3):
                    R[c, i, k] = R[b, i, k]
        else:
            _axis_angle_matrix(axis[j], q[d], local)
            for i in range(3):
                for k in range(3):
                    R[c, i, k] = R[b, i, 0] * local[0, k] + R[b, i, 1] * local[1, k] + R[b, i, 2] * local[2, k]


@nb.njit(cache=True)
def _fk_buffers(parent_body, mask):
    """Uninitialised R (n_bodies, 3, 3), p (n_bodies, 3) and axis_w (n_joints, 3) for :func:`_fk`, sized by
    the body-joint mask (n_bodies, n_joints) and the joints' parent bodies (n_joints,)."""
    n_bodies = mask.shape[0]
    n_joints = parent_body.shape[0]
    return np.empty((n_bodies, 3, 3)), np.empty((n_bodies, 3)), np.empty((n_joints, 3))


@nb.njit(cache=True)
def _fk_batch(qs, parent_body, origin, axis, dof, n_bodies):
    T = qs.shape[0]
    n_joints = parent_body.shape[0]
    R = np.empty((T, n_bodies, 3, 3))
    p = np.empty((T, n_bodies, 3))
    axis_w = np.empty((T, n_joints, 3))
    for t in range(T):
        _fk(qs[t], parent_body, origin, axis, dof, R[t], p[t], axis_w[t])
    return R, p, axis_w


@nb.njit(cache=True)
def _point(R, p, body, local, out):
    for i in range(3):
        out[i] = p[body, i] + R[body, i, 0] * local[0] + R[body, i, 1] * local[1] + R[body, i, 2] * local[2]


@nb.njit(cache=True)
def _point_jacobian(x, body, p, axis_w, dof, mask, J, row):
    """Write d x / d q (3 rows from ``row``) for a point x fixed to ``body``; J must be zeroed."""
    for j in range(dof.shape[0]):
        d = dof[j]
        if d < 0 or not mask[body, j]:
            continue
        rx = x[0] - p[j + 1, 0]
        ry = x[1] - p[j + 1, 1]
        rz = x[2] - p[j + 1, 2]
        a = axis_w[j]
        J[row, d] = a[1] * rz - a[2] * ry
        J[row + 1, d] = a[2] * rx - a[0] * rz
        J[row + 2, d] = a[0] * ry - a[1] * rx


@nb.njit(cache=True)
def _angular_jacobian(body, axis_w, dof, mask, J, row, scale):
    for j in range(dof.shape[0]):
        d = dof[j]
        if d < 0 or not mask[body, j]:
            continue
        for i in range(3):
            J[row + i, d] = scale * axis_w[j, i]


@nb.njit(cache=True)
def _landmarks_batch(R, p, lm_body, lm_local):
    T = R.shape[0]
    L = lm_body.shape[0]
    out = np.empty((T, L, 3))
    for t in range(T):
        for k in range(L):
            _point(R[t], p[t], lm_body[k], lm_local[k], out[t, k])
    return out


@nb.njit(cache=True)
def _landmark_jacobian_batch(qs, parent_body, origin, axis, dof, mask, n_dof, lm_body, lm_local):
    T = qs.shape[0]
    R, p, axis_w = _fk_buffers(parent_body, mask)
    x = np.empty(3)
    J = np.zeros((T, 3, n_dof))
    for t in range(T):
        _fk(qs[t], parent_body, origin, axis, dof, R, p, axis_w)
        _point(R, p, lm_body, lm_local, x)
        _point_jacobian(x, lm_body, p, axis_w, dof, mask, J[t], 0)
    return J


@nb.njit(cache=True)
def _angular_jacobian_batch(qs, parent_body, origin, axis, dof, mask, n_dof, body):
    T = qs.shape[0]
    R, p, axis_w = _fk_buffers(parent_body, mask)
    J = np.zeros((T, 3, n_dof))
    for t in range(T):
        _fk(qs[t], parent_body, origin, axis, dof, R, p, axis_w)
        _angular_jacobian(body, axis_w, dof, mask, J[t], 0, 1.0)
    return J


@dataclass(frozen=True)
class Frames:
    """Result of :func:`forward_kinematics`.

    Attributes
    ----------
    rotations : ndarray, shape (..., n_bodies, 3, 3)
        Body orientations in the base frame (columns: body axes).
    positions : ndarray, shape (..., n_bodies, 3)
        Body origins (= the position of the joint creating the body) in metres.
    joint_axes : ndarray, shape (..., n_joints, 3)
        World rotation axis of each joint (zeros for fixed joints).
    landmarks : ndarray, shape (..., L, 3)
        Landmark positions, in ``model.landmark_names`` order.
    """

    rotations: np.ndarray
    positions: np.ndarray
    joint_axes: np.ndarray
    landmarks: np.ndarray


def _batch(model: Humanoid, q) -> tuple[np.ndarray, bool]:
    q = model.check_q(q)
    return np.ascontiguousarray(q.reshape(-1, model.n_dof)), q.ndim == 1


def forward_kinematics(model: Humanoid, q) -> Frames:
    """Body frames, joint axes and landmark positions for one posture or a trajectory.

    Parameters
    ----------
    model : Humanoid
    q : array-like, shape (n_dof,) or (T, n_dof)
        Joint angles in radians (not clamped here).

    Returns
    -------
    Frames
        Arrays without the leading T for a single posture.
    """
    qs, single = _batch(model, q)
    R, p, a = _fk_batch(qs, model.joint_parent_body, model.joint_origin, model.joint_axis, model.joint_dof, model.n_bodies)
    lm = _landmarks_batch(R, p, model.landmark_body, model.landmark_local)
    if single:
        return Frames(R[0], p[0], a[0], lm[0])
    return Frames(R, p, a, lm)


def landmark_positions(model: Humanoid, q, names=None) -> np.ndarray:
    """Positions of landmarks, shape (..., L, 3) (all landmarks, or ``names`` in that order)."""
    lm = forward_kinematics(model, q).landmarks
    if names is None:
        return lm
    return lm[..., model.landmark_indices(names), :]


def body_rotations(model: Humanoid, q, body: str) -> np.ndarray:
    """Orientation of one body, shape (..., 3, 3)."""
    return forward_kinematics(model, q).rotations[..., model.body_index(body), :, :]


def landmark_jacobian(model: Humanoid, q, name: str) -> np.ndarray:
    """Analytic Jacobian of a landmark's position with respect to q.

    Parameters
    ----------
    model : Humanoid
    q : array-like, shape (n_dof,) or (T, n_dof)
    name : str
        Landmark name.

    Returns
    -------
    ndarray, shape (3, n_dof) or (T, 3, n_dof)
    """
    k = model.landmark_index(name)
    qs, single = _batch(model, q)
    J = _landmark_jacobian_batch(
        qs, model.joint_parent_body, model.joint_origin, model.joint_axis, model.joint_dof, model.body_joint_mask,
        model.n_dof, model.landmark_body[k], model.landmark_local[k],
    )
    return J[0] if single else J


def orientation_jacobian(model: Humanoid, q, body: str) -> np.ndarray:
    """Angular-velocity Jacobian of a body (omega = J dq/dt), shape (3, n_dof) or (T, 3, n_dof)."""
    b = model.body_index(body)
    qs, single = _batch(model, q)
    J = _angular_jacobian_batch(
        qs, model.joint_parent_body, model.joint_origin, model.joint_axis, model.joint_dof, model.body_joint_mask,
        model.n_dof, b,
    )
    return J[0] if single else J
