"""The dance case study: the avoidance law on planted collisions, the joining functions, metrics.json."""

import json

import numpy as np
import pytest

from reference_impl.avoidance import avoidance_angle, blended_joining_angle, joining_angle
from scabench.motion.dance import VARIANTS, PairEvaluator, correct_trajectory
from scabench.motion.dance_units import METRIC_KEYS, run_dance
from scabench.motion.humanoid import load_humanoid
from scabench.motion.humanoid.volumes import volume_poses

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
    iterated = min_exact_distance(model, correct_trajectory(model, q, "iterate+smooth_join"))
    assert avoid.min() > before.min() + 0.02  # one correction per frame, as the paper does
    assert iterated.min() > -1e-3  # repeated until clear
    untouched = before > 0.02
    np.testing.assert_array_equal(correct_trajectory(model, q, "avoid")[untouched], q[untouched])


def test_joining_acts_only_inside_the_band_and_the_smooth_blend_is_continuous(model):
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


def test_the_iterated_variant_has_smaller_steps_than_repeated_unbounded_corrections(model):
    """Bounded steps keep the joint motion finite where the paper's 1/d_S can demand radians."""
    q = approach_and_retreat(model)
    iterated = correct_trajectory(model, q, "iterate+smooth_join")
    assert np.abs(np.diff(iterated, axis=0)).max() < np.deg2rad(20)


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
    none = on_disk["variants"]["none"]
    assert set(none) == set(METRIC_KEYS) | {"arms_torso", "whole_body"}
    assert set(none["arms_torso"]) == set(none["whole_body"]) == set(METRIC_KEYS)
    assert all(none[k] == none["whole_body"][k] for k in METRIC_KEYS)  # the top level is the whole body
    assert on_disk["variants"]["none"]["tracking_rms_rad"] == 0.0
    assert set(VARIANTS) >= set(on_disk["variants"])


def _jerk_rms(q):
    return float(np.sqrt(np.mean((np.diff(q, n=3, axis=0) * FPS**3) ** 2)))


def test_continuous_joining_lowers_jerk_and_the_papers_eq16_does_not(model):
    """On a synthetic approach and retreat (1.3 cm deep), a joining blend that is continuous at d_t
    ("iterate+smooth_join") lowers the jerk of the corrected motion by more than 3x; the paper's eq (16) as written
    raises it, because it jumps by theta_col (f - d_t) where the band begins (a measured result of the
    case study, kept visible here)."""
    q = approach_and_retreat(model, depth_gain=0.45)
    jerk = {v: _jerk_rms(correct_trajectory(model, q, v)) for v in ("avoid", "avoid+join", "iterate+smooth_join")}
    assert min_exact_distance(model, q).min() < -0.01
    assert jerk["iterate+smooth_join"] < 0.3 * jerk["avoid"], jerk
    assert jerk["avoid+join"] > jerk["avoid"], jerk


def _entry_and_exit(d, threshold):
    """Frames where the minimum distance first drops below ``threshold`` and first climbs back over it."""
    below = d < threshold
    entry = int(np.argmax(below))
    exit_ = entry + int(np.argmax(~below[entry:]))
    return entry, exit_


@pytest.mark.parametrize(
    "variant, jump_in_rad",
    [
        # Eq (16) added for 0 < d < d_t: it starts at theta_col (f - d_t[cm]) = 0.5 theta_col, not at 0.
        ("avoid+join", lambda d_cm, th: th * (2.5 - d_cm)),
        ("avoid+join_each_dof", lambda d_cm, th: th * (2.5 - d_cm)),
        # The band |d| < d_t: the same jump where the band begins.
        ("avoid+join_band", lambda d_cm, th: th * (2.5 - d_cm)),
        # Without the joining nothing happens at d_t.
        ("avoid", lambda d_cm, th: 0.0),
        # Our smoothstep is continuous at d_t.
        ("iterate+smooth_join", lambda d_cm, th: 0.0),
        # Accumulating: the same entry as per frame (nothing is carried before the first correction).
        ("accumulate", lambda d_cm, th: 0.0),
        ("accumulate+join", lambda d_cm, th: th * (2.5 - d_cm)),
    ],
)
def test_each_reading_at_the_band_edge_as_the_text_predicts(model, variant, jump_in_rad):
    """A forearm approaching the torso and retreating through d_t = 2 cm: the step of the correction where
    the distance crosses d_t. The paper says the joining function "removes the discontinuities"; eq (16)
    as written moves the discontinuity from contact to d_t, of size theta_col (f - d_t) = 0.5 theta_col."""
    from scabench.motion.dance import DanceConfig, scope_rows

    q = approach_and_retreat(model, depth_gain=0.45)
    theta = np.deg2rad(2.0)
    cfg = DanceConfig(theta_col=theta)
    ev = PairEvaluator(model)
    d = ev.evaluate(volume_poses(model, q), scope_rows(model, "arms_torso"), exact=True)[0].min(axis=1)
    entry, exit_ = _entry_and_exit(d, cfg.threshold_m - 1e-9)
    assert 0 < entry < exit_ < len(q) - 1
    corrected = correct_trajectory(model, q, variant, config=cfg, scope="arms_torso")
    correction = np.abs(corrected - q).max(axis=1)
    step_in = correction[entry] - correction[entry - 1]
    expected = jump_in_rad(100 * d[entry], theta)
    assert step_in == pytest.approx(expected, abs=0.02 * theta), (variant, np.degrees(step_in), np.degrees(expected))
    if variant.startswith("accumulate"):
        # A carried correction does not end where the band does: no step back to the IK posture at d_t.
        assert correction[exit_] > 0 or variant == "accumulate"
    elif variant != "iterate+smooth_join":
        step_out = correction[exit_ - 1] - correction[exit_]
        assert step_out == pytest.approx(jump_in_rad(100 * d[exit_ - 1], theta), abs=0.02 * theta)


def test_the_band_reading_replaces_eq13_inside_the_band(model):
    """Inside |d| < d_t the band reading applies eq (16) alone: at contact it adds f theta_col = 2.5 theta_col
    where eq (13) would add theta_col (|d| + 1) / d_S."""
    from scabench.motion.dance import DanceConfig, scope_rows

    q = approach_and_retreat(model, depth_gain=0.45)
    cfg = DanceConfig()
    d = PairEvaluator(model).evaluate(volume_poses(model, q), scope_rows(model, "arms_torso"), exact=True)[0].min(axis=1)
    band = correct_trajectory(model, q, "avoid+join_band", config=cfg, scope="arms_torso")
    shallow = (d <= 0) & (d > -cfg.threshold_m)
    assert shallow.any()
    k = int(np.flatnonzero(shallow)[0])
    expected = cfg.theta_col * (cfg.factor - abs(d[k]) * 100)
    assert np.abs(band[k] - q[k]).max() == pytest.approx(expected, rel=1e-9)


def test_accumulating_reading_carries_a_correction_into_the_next_frames(model):
    q = approach_and_retreat(model, depth_gain=0.45)
    per_frame = correct_trajectory(model, q, "avoid", scope="arms_torso")
    carried = correct_trajectory(model, q, "accumulate", scope="arms_torso")
    first = int(np.flatnonzero(np.abs(per_frame - q).max(axis=1) > 0)[0])
    np.testing.assert_array_equal(carried[:first + 1], per_frame[:first + 1])
    # After the event, the per-frame reading is back on the IK posture; the accumulating one is not.
    assert np.abs(per_frame[-1] - q[-1]).max() == 0.0
    assert np.abs(carried[-1] - q[-1]).max() > 1e-3


def test_the_hanging_arm_distance_is_the_geometric_distance(model):
    """No allowance: the upper arm hangs glenohumeral_gap = 2 cm clear of the upper torso, as the geometry says."""
    import reference_impl as ri
    from scabench.motion.humanoid.volumes import shape_batch

    zero = volume_poses(model, model.zero_posture())
    row = next(r for r, (a, b) in enumerate(model.pair_names) if {a, b} == {"left_upper_arm", "upper_torso"})
    d = PairEvaluator(model).evaluate(zero, [row])[0][0]
    a, b = model.pair_names[row]
    va, vb = np.array([model.volume_index(a)]), np.array([model.volume_index(b)])
    geometric = ri.signed_distance(shape_batch(zero, va), shape_batch(zero, vb)).distance
    assert d == pytest.approx(float(np.ravel(geometric)[0]), abs=1e-12)
    assert d == pytest.approx(model.param("glenohumeral_gap"), abs=1e-9)


def test_filtered_jerk_of_a_cubic_is_its_constant_jerk():
    from scabench.motion.metrics import jerk, lowpass

    t = np.arange(0, 4.0, 1 / FPS)
    q = (0.3 * t**3 - 0.5 * t**2 + 0.2 * t + 0.1)[:, None]
    # filtfilt's odd extension flips the curvature at the ends; its transient is gone after ~1 s.
    interior = slice(int(1.0 * FPS), -int(1.0 * FPS))
    np.testing.assert_allclose(jerk(q, FPS), 1.8, rtol=1e-6)
    np.testing.assert_allclose(jerk(lowpass(q, FPS, 6.0), FPS)[interior], 1.8, rtol=1e-3)
    # A step is what the filter exists for: its raw jerk is huge, the filtered one bounded.
    step = np.where(t > 2, 0.01, 0.0)[:, None]
    assert np.abs(jerk(step, FPS)).max() > 100 * np.abs(jerk(lowpass(step, FPS), FPS)).max()


def test_correction_events_give_entry_and_exit_jumps():
    from scabench.motion.metrics import correction_events, smoothness_metrics

    c = np.zeros((20, 2))
    c[5:9, 1] = [0.1, 0.11, 0.105, 0.05]
    (event,) = correction_events(c)
    assert (event.start, event.end, event.joint) == (5, 8, 1)
    assert event.entry_jump == pytest.approx(0.1) and event.exit_jump == pytest.approx(0.05)
    m = smoothness_metrics(c, np.zeros_like(c), 120.0)
    assert m["correction_events"] == 1
    assert m["correction_steps_over_1deg"] == 3  # into frame 5, from 7 to 8, out of 8
    assert m["entry_jump_max_deg"] == pytest.approx(np.degrees(0.1))
