"""Weighted DLS IK: eq (18), the joint-limit weighting, tracking reachable targets, limits, the fit."""

import numpy as np
import pytest

from scabench.motion.humanoid import IKOptions, IKTargets, fit_posture, forward_kinematics, load_humanoid, track
from scabench.motion.humanoid.ik import dls_solve, joint_limit_gradient, joint_limit_weights

ARM_TARGETS = ("left_elbow", "left_wrist", "right_elbow", "right_wrist")


@pytest.fixture(scope="module")
def model():
    return load_humanoid()


def smooth_trajectory(model, n_frames, seed, margin=0.15, names=None):
    """A smooth joint trajectory well inside the limits (sum of slow sines)."""
    rng = np.random.default_rng(seed)
    lo, hi = model.lower + margin * (model.upper - model.lower), model.upper - margin * (model.upper - model.lower)
    t = np.linspace(0, 1, n_frames)[:, None]
    phase = rng.uniform(0, 2 * np.pi, model.n_dof)
    freq = rng.uniform(0.3, 1.0, model.n_dof)
    q = lo + (hi - lo) * (0.5 + 0.5 * np.sin(2 * np.pi * freq * t + phase))
    if names is not None:
        keep = model.dof_indices(names)
        mask = np.zeros(model.n_dof, dtype=bool)
        mask[keep] = True
        q[:, ~mask] = model.zero_posture()[~mask]
    return q


def targets_from(model, q, landmarks=ARM_TARGETS, chest=True):
    fk = forward_kinematics(model, q)
    pos = fk.landmarks[:, model.landmark_indices(landmarks)]
    if not chest:
        return IKTargets(tuple(landmarks), pos)
    chest_body = model.body_index("upper_body")
    return IKTargets(tuple(landmarks), pos, ("upper_body",), fk.rotations[:, chest_body][:, None])


def test_eq18_equals_the_solved_form():
    rng = np.random.default_rng(0)
    J = rng.normal(size=(6, 9))
    v = rng.normal(size=6)
    w = rng.uniform(1, 50, size=9)
    lam = 0.07
    literal = dls_solve(J, v, w, lam)
    solved = np.linalg.solve(J.T @ J + lam**2 * np.diag(w), J.T @ v)
    np.testing.assert_allclose(literal, solved, rtol=1e-10, atol=1e-12)
    # Square, well-conditioned J and no damping: the inverse, whatever W.
    Js = rng.normal(size=(5, 5)) + 3 * np.eye(5)
    np.testing.assert_allclose(dls_solve(Js, v[:5], w[:5], 0.0), np.linalg.solve(Js, v[:5]), rtol=1e-9)


def test_joint_limit_gradient_matches_finite_differences():
    lower, upper = np.array([-1.0, 0.0, -2.0]), np.array([2.0, 2.6, 0.5])
    q = np.array([0.3, 2.2, -1.9])
    H = lambda x: np.sum((upper - lower) ** 2 / (4 * (upper - x) * (x - lower)))  # noqa: E731
    h = 1e-7
    fd = [(H(q + h * e) - H(q - h * e)) / (2 * h) for e in np.eye(3)]
    np.testing.assert_allclose(joint_limit_gradient(q, lower, upper), fd, rtol=1e-6)
    assert joint_limit_gradient(np.array([0.5]), np.array([-1.0]), np.array([2.0]))[0] == 0.0  # mid-range


def test_weights_grow_only_towards_a_limit():
    lower, upper = np.array([-1.0, -1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0, 1.0])
    q = np.array([0.8, 0.8, -0.8, -0.8])
    dq = np.array([0.01, -0.01, -0.01, 0.01])  # towards, away, towards, away
    w = joint_limit_weights(q, dq, lower, upper)
    grad = np.abs(joint_limit_gradient(q, lower, upper))
    np.testing.assert_allclose(w, [1 + grad[0], 1.0, 1 + grad[2], 1.0])
    assert joint_limit_weights(np.array([1.0]), np.array([0.1]), lower[:1], upper[:1], max_weight=1e4)[0] == 1e4


@pytest.mark.parametrize("seed", [0, 1])
def test_tracking_reaches_reachable_targets(model, seed):
    q_true = smooth_trajectory(model, 240, seed)
    targets = targets_from(model, q_true, ARM_TARGETS + ("left_knee", "left_ankle", "right_knee", "right_ankle"))
    result = track(model, targets, q_true[0], dt=1 / 120)
    fk = forward_kinematics(model, result.q)
    err = np.linalg.norm(fk.landmarks[:, model.landmark_indices(targets.landmarks)] - targets.positions, axis=-1)
    # The random sweep crosses the shoulder chart's singular line (flexion 90 deg), where the damping
    # trades a few mm of tracking for bounded joint steps.
    assert err.max() < 3e-3, err.max()
    assert result.q.shape == q_true.shape
    np.testing.assert_array_equal(result.q[0], q_true[0])


def test_feedback_removes_an_initial_error(model):
    q_true = smooth_trajectory(model, 120, 3)
    targets = targets_from(model, q_true)
    q0 = model.clip_to_limits(q_true[0] + 0.15)  # start 0.15 rad off on every joint
    result = track(model, targets, q0, dt=1 / 120, options=IKOptions(feedback=0.5))
    fk = forward_kinematics(model, result.q)
    err = np.linalg.norm(fk.landmarks[:, model.landmark_indices(ARM_TARGETS)] - targets.positions, axis=-1).max(axis=1)
    assert err[0] > 0.03
    assert err[-20:].max() < 2e-3


def test_joint_limits_are_respected_and_weighted(model):
    # A wrist target that needs the elbow bent backwards, past its 0 deg limit.
    i_elbow = model.dof_index("left_elbow")
    q_true = np.tile(model.zero_posture(), (120, 1))
    q_true[:, i_elbow] = np.linspace(0.3, -0.8, 120)
    targets = targets_from(model, q_true, ("left_wrist",), chest=False)
    # The elbow alone: the whole arm could reach that wrist with a forward-bent elbow.
    result = track(model, targets, model.clip_to_limits(q_true[0]), dt=1 / 120, active=["left_elbow"])
    assert np.all(result.q >= model.lower - 1e-15) and np.all(result.q <= model.upper + 1e-15)
    # The elbow is held near (not through) its limit: W grows as it approaches and slows it down.
    assert result.q[:, i_elbow].min() < 0.15
    assert result.weights[:, i_elbow].max() > 10
    unweighted = track(model, targets, model.clip_to_limits(q_true[0]), 1 / 120, IKOptions(joint_limit_weighting=False),
                       active=["left_elbow"])
    assert np.all(unweighted.weights == 1.0)


def test_a_joint_at_its_limit_is_not_locked(model):
    i = model.dof_index("left_elbow")
    q_true = np.tile(model.zero_posture(), (100, 1))
    q_true[:, i] = np.linspace(0.0, 1.2, 100)  # from the limit outwards
    targets = targets_from(model, q_true, ("left_wrist",), chest=False)
    q0 = q_true[0].copy()
    q0[i] = model.lower[i]
    result = track(model, targets, q0, dt=1 / 120, active=["left_elbow"])
    assert result.q[-1, i] == pytest.approx(1.2, abs=1e-3)


def test_inactive_joints_stay_put(model):
    q_true = smooth_trajectory(model, 60, 5)
    targets = targets_from(model, q_true)
    active = [n for n in model.dof_names if n.startswith("left_")]
    result = track(model, targets, q_true[0], dt=1 / 120, active=active)
    still = [i for i, n in enumerate(model.dof_names) if n not in active]
    np.testing.assert_array_equal(result.q[:, still], np.tile(q_true[0, still], (60, 1)))


def test_fit_posture_recovers_a_reachable_posture(model):
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = rng.uniform(model.lower + 0.2, model.upper - 0.2)
        targets = targets_from(model, q[None], ARM_TARGETS + ("left_ankle", "right_ankle", "left_knee", "right_knee"))
        q_fit, rms = fit_posture(model, targets, n_starts=6, seed=1)
        assert rms < 1e-6
        assert np.all(q_fit >= model.lower) and np.all(q_fit <= model.upper)
        fk = forward_kinematics(model, q_fit)
        np.testing.assert_allclose(fk.landmarks[model.landmark_indices(targets.landmarks)], targets.positions[0], atol=1e-5)


def test_fit_posture_stays_within_limits_for_unreachable_targets(model):
    targets = IKTargets(("left_wrist",), np.array([[[0.0, 0.19, -1.0]]]))  # below the reach of the arm
    q, rms = fit_posture(model, targets, active=[n for n in model.dof_names if n.startswith("left_sh") or n == "left_elbow"])
    assert rms > 0.1
    assert np.all(q >= model.lower) and np.all(q <= model.upper)


def test_options_and_targets_are_validated(model):
    with pytest.raises(ValueError, match="feedback"):
        IKOptions(feedback=0.0)
    with pytest.raises(ValueError, match="iterations"):
        IKOptions(iterations=0)
    bad = IKTargets(("left_wrist",), np.zeros((10, 2, 3)))
    with pytest.raises(ValueError, match=r"targets.positions: expected finite values of shape \(10, 1, 3\)"):
        track(model, bad, model.zero_posture(), 0.01)
    with pytest.raises(ValueError, match="dt"):
        track(model, IKTargets(("left_wrist",), np.zeros((10, 1, 3))), model.zero_posture(), 0.0)
