"""The dance case study: the avoidance law on planted collisions, the joining functions, metrics.json."""

import json

import numpy as np
import pytest

from reference_impl.avoidance import avoidance_angle, blended_joining_angle, joining_angle
from scabench.dance import VARIANTS, PairEvaluator, correct_trajectory
from scabench.dance_run import METRIC_KEYS, run_dance
from scabench.humanoid import load_humanoid
from scabench.humanoid.volumes import volume_poses

FPS = 120.0


@pytest.fixture(scope="module")
def model():
    return load_humanoid()


def approach_and_retreat(model, depth_gain=0.6, frames=240):
    """The left forearm swings in across the chest, into the upper torso, and back out."""
    t = np.arange(frames) / FPS
    q = np.zeros((frames, model.n_dof))
    q[:, model.dof_index("left_shoulder_flexion")] = 0.3
    q[:, model.dof_index("left_elbow")] = 1.4
    q[:, model.dof_index("left_shoulder_abduction")] = 0.2 - depth_gain * np.sin(np.pi * t / t[-1])
    return q


def min_exact_distance(model, q):
    return PairEvaluator(model).evaluate(volume_poses(model, q), exact=True)[0].min(axis=1)


def test_planted_arm_torso_penetration_exists_and_is_reduced(model):
    q = approach_and_retreat(model)
    before = min_exact_distance(model, q)
    assert before.min() < -0.03  # the plant: ~3.8 cm deep
    avoid = min_exact_distance(model, correct_trajectory(model, q, "avoid"))
    ours = min_exact_distance(model, correct_trajectory(model, q, "ours"))
    assert avoid.min() > before.min() + 0.02  # one correction per frame, as the paper does
    assert ours.min() > -1e-3  # repeated until clear
    untouched = before > 0.02
    np.testing.assert_array_equal(correct_trajectory(model, q, "avoid")[untouched], q[untouched])


def test_joining_acts_only_inside_the_band_and_ours_is_continuous(model):
    d = np.linspace(-0.01, 0.03, 401)
    paper = joining_angle(d, 0.1)
    assert np.all(paper[(d <= 0) | (d >= 0.02)] == 0)
    # The paper's eq (16) jumps at d_t by theta_col * (f - d_t[cm]) = 0.05 rad here.
    assert joining_angle(0.0199999, 0.1) == pytest.approx(0.1 * (2.5 - 1.99999), rel=1e-6)
    at_contact = avoidance_angle(0.0, 0.8, 0.1)
    blend = blended_joining_angle(d[d > 0], at_contact)
    assert blend[0] == pytest.approx(at_contact, rel=1e-3) and blended_joining_angle(0.02, at_contact) == 0
    assert np.max(np.abs(np.diff(blend))) < 0.01 * at_contact


def test_joining_changes_the_approach_frames_before_contact(model):
    q = approach_and_retreat(model)
    d = PairEvaluator(model).evaluate(volume_poses(model, q))[0].min(axis=1)
    band = (d > 0) & (d < 0.02)
    joined = correct_trajectory(model, q, "avoid+join")
    plain = correct_trajectory(model, q, "avoid")
    assert band.any()
    assert np.any(np.abs(joined[band] - plain[band]) > 1e-6)


def test_our_variant_has_smaller_steps_than_repeated_unbounded_corrections(model):
    """Our bounded steps keep the joint motion finite where the paper's 1/d_S can demand radians."""
    q = approach_and_retreat(model)
    ours = correct_trajectory(model, q, "ours")
    assert np.abs(np.diff(ours, axis=0)).max() < np.deg2rad(20)


def test_unknown_variant_is_rejected(model):
    with pytest.raises(ValueError, match="variant"):
        correct_trajectory(model, np.zeros((3, model.n_dof)), "magic")


def test_metrics_json_schema(tmp_path):
    metrics = run_dance("cmu_131_01_start_walk_stop", "exact", ["none"], tmp_path, progress=False)
    on_disk = json.loads((tmp_path / "cmu_131_01_start_walk_stop" / "exact" / "metrics.json").read_text())
    assert on_disk == json.loads(json.dumps(metrics))
    assert on_disk["frames"] == 994 and on_disk["fps"] == pytest.approx(120.0)
    assert on_disk["resampled"] is False and len(on_disk["model_hash"]) == 64
    assert "mocap.cs.cmu.edu" in on_disk["credit"]
    assert set(on_disk["variants"]) == {"none"}
    assert set(on_disk["variants"]["none"]) == set(METRIC_KEYS)
    assert on_disk["variants"]["none"]["tracking_rms_rad"] == 0.0
    assert set(VARIANTS) >= set(on_disk["variants"])


def _jerk_rms(q):
    return float(np.sqrt(np.mean((np.diff(q, n=3, axis=0) * FPS**3) ** 2)))


def test_continuous_joining_lowers_jerk_and_the_papers_eq16_does_not(model):
    """On a synthetic approach and retreat (1.3 cm deep), a joining blend that is continuous at d_t
    ("ours") lowers the jerk of the corrected motion by more than 10x; the paper's eq (16) as written
    raises it, because it jumps by theta_col (f - d_t) where the band begins (a measured result of the
    case study, kept visible here)."""
    q = approach_and_retreat(model, depth_gain=0.45)
    jerk = {v: _jerk_rms(correct_trajectory(model, q, v)) for v in ("avoid", "avoid+join", "ours")}
    assert min_exact_distance(model, q).min() < -0.01
    assert jerk["ours"] < 0.1 * jerk["avoid"], jerk
    assert jerk["avoid+join"] > jerk["avoid"], jerk
