"""The humanoid model file: Table II values, assumptions, collision pairs, validation, content hash."""

import numpy as np
import pytest
from edited_files import edited_file_error

from scabench.motion.humanoid import DEFAULT_MODEL, load_humanoid
from scabench.motion.humanoid.kinematics import landmark_positions


@pytest.fixture(scope="module")
def model():
    return load_humanoid()


TABLE_II_CM = {
    "upper_arm_length": 25,
    "forearm_length": 25,
    "shoulder_girdle_width": 46,
    "arm_radius": 4,
    "thigh_length": 43,
    "lower_leg_length": 38,
    "leg_radius": 8,
    "upper_torso_length": 51,
    "lower_torso_length": 5,
    "torso_depth": 24,
    "torso_width": 34,
}


def test_table_ii_values_are_given_in_metres(model):
    for name, cm in TABLE_II_CM.items():
        p = model.parameters[name]
        assert p.value == pytest.approx(cm / 100)
        assert p.given and "Table II" in p.given and p.assumption is None
    assert model.parameters["glenohumeral_gap"].value == pytest.approx(0.02)
    assert model.parameters["glenohumeral_gap"].given


def test_every_other_value_is_an_assumption_with_a_rationale(model):
    for p in model.parameters.values():
        assert (p.given is None) != (p.assumption is None)
    assumptions = dict(model.assumptions())
    assert all(len(text) > 20 for text in assumptions.values())
    assert any(k.startswith("parameters.head_radius") for k in assumptions)
    assert sum(k.startswith("joints.") for k in assumptions) == model.n_dof  # every limit explained


def test_kinematic_structure(model):
    assert model.n_dof == 19
    assert model.dof_names[:3] == ("waist_flexion", "waist_lateral", "waist_rotation")
    for side in ("left", "right"):
        assert f"{side}_shoulder_abduction" in model.dof_names and f"{side}_elbow" in model.dof_names
        assert f"{side}_hip_flexion" in model.dof_names and f"{side}_knee" in model.dof_names
    assert {"neck", "head"} <= set(model.bodies)
    assert np.all(model.lower < model.upper)


def test_segment_lengths_at_zero_posture(model):
    lm = landmark_positions(model, np.zeros(model.n_dof))
    d = lambda a, b: np.linalg.norm(lm[model.landmark_index(a)] - lm[model.landmark_index(b)])  # noqa: E731
    for side in ("left", "right"):
        assert d(f"{side}_shoulder", f"{side}_elbow") == pytest.approx(0.25)
        assert d(f"{side}_elbow", f"{side}_wrist") == pytest.approx(0.25)
        assert d(f"{side}_hip", f"{side}_knee") == pytest.approx(0.43)
        assert d(f"{side}_knee", f"{side}_ankle") == pytest.approx(0.38)
    assert d("waist", "chest") == pytest.approx(0.51)


def test_volumes_follow_table_ii(model):
    v = {vol.name: vol for vol in model.volumes}
    ut, lt, girdle = v["upper_torso"], v["lower_torso"], v["shoulder_girdle"]
    assert ut.kind == lt.kind == "elliptical_capsule" and girdle.kind == "ellipsoid"
    np.testing.assert_allclose(ut.semi_axes[:2], [0.12, 0.17])  # depth 24, width 34
    assert 2 * ut.half_length == pytest.approx(0.51) and 2 * lt.half_length == pytest.approx(0.05)
    assert 2 * girdle.semi_axes[1] == pytest.approx(0.46)
    for name, r, length in [("left_upper_arm", 0.04, 0.25), ("right_forearm", 0.04, 0.25), ("left_thigh", 0.08, 0.43),
                            ("right_shank", 0.08, 0.38)]:
        assert v[name].kind == "capsule" and v[name].radius == pytest.approx(r)
        assert 2 * v[name].half_length == pytest.approx(length)
    assert v["neck"].kind == "capsule" and v["head"].kind == "sphere"
    assert sum(vol.role == "joint" and vol.kind == "sphere" for vol in model.volumes) == 12


def test_hanging_upper_arm_is_2cm_from_the_torso_surface(model):
    """Independent check by dense sampling of the upper-torso elliptical capsule: the joint is one arm
    radius plus the 2 cm gap from the torso (the reading of Sec. V.A in cases/humanoid.toml)."""
    ut = next(v for v in model.volumes if v.name == "upper_torso")
    shoulder_local = model.joints[[j.name for j in model.joints].index("left_shoulder_abduction")].origin
    # Points of the body: centre + (ellipsoid surface point) + t * axis, t in [-h, h].
    u, w = np.meshgrid(np.linspace(0, 2 * np.pi, 361), np.linspace(-np.pi / 2, np.pi / 2, 181))
    ell = np.stack([np.cos(w) * np.cos(u), np.cos(w) * np.sin(u), np.sin(w)], -1).reshape(-1, 3) * ut.semi_axes
    best = np.inf
    for t in np.linspace(-ut.half_length, ut.half_length, 11):
        pts = ut.center + ell + [0, 0, t]
        best = min(best, np.linalg.norm(pts - shoulder_local, axis=1).min())
    assert best - model.param("arm_radius") == pytest.approx(0.02, abs=2e-4)


def test_collision_pairs_follow_table_i(model):
    names = set(model.pair_names)
    segment = {v.name: v.segment for v in model.volumes}
    likely = {
        frozenset(p)
        for p in [("arm_left", "arm_right"), ("arm_left", "torso"), ("arm_right", "torso"), ("arm_left", "head_neck"),
                  ("arm_right", "head_neck"), ("leg_left", "leg_right"), ("arm_left", "leg_left"),
                  ("arm_left", "leg_right"), ("arm_right", "leg_left"), ("arm_right", "leg_right")]
    }
    for a, b in names:
        assert frozenset([segment[a], segment[b]]) in likely
    assert ("upper_torso", "left_upper_arm") in names  # the paper's Fig. 3 pair
    assert ("lower_torso", "right_forearm") in names
    assert ("shoulder_girdle", "left_upper_arm") not in names  # connected
    assert ("left_upper_arm", "left_forearm") not in names  # connected
    assert not any("thigh" in a and "torso" in b or "torso" in a and "thigh" in b for a, b in names)  # unlikely
    assert not any(model.volumes[i].role == "joint" or model.volumes[j].role == "joint" for i, j in model.pairs)
    assert len(model.pairs) == 42
    assert np.all(model.pairs[:, 0] < model.pairs[:, 1])


def test_joint_spheres_can_be_included(tmp_path):
    text = DEFAULT_MODEL.read_text().replace("include_joint_spheres = false", "include_joint_spheres = true")
    path = tmp_path / "with_spheres.toml"
    path.write_text(text)
    m = load_humanoid(path)
    assert len(m.pairs) > 42
    assert ("upper_torso", "left_elbow_joint") in set(m.pair_names)


def test_content_hash_tracks_values_not_comments(tmp_path, model):
    assert load_humanoid().content_hash == model.content_hash
    assert len(model.content_hash) == 64
    text = DEFAULT_MODEL.read_text()
    commented = tmp_path / "commented.toml"
    commented.write_text("# an extra comment\n" + text)
    assert load_humanoid(commented).content_hash == model.content_hash
    changed = tmp_path / "changed.toml"
    changed.write_text(text.replace("head_radius = { value = 0.10", "head_radius = { value = 0.11"))
    assert load_humanoid(changed).content_hash != model.content_hash


INVALID = [
    # (old, new, field in the message, words)
    ('upper_arm_length = { value = 0.25, given = "Table II: upper arm length 25 cm" }',
     "upper_arm_length = { value = 0.25 }", "parameters.upper_arm_length.given", "exactly one of"),
    ('neck_radius = { value = 0.05, assumption', 'neck_radius = { value = "thick", assumption',
     "parameters.neck_radius.value", "finite number"),
    ('origin = [0, "hip_half_spacing", 0]', "origin = [0, 0.1, 0]", "joints[13].origin[1]", "put the number in [parameters]"),
    ('origin = [0, 0, "-thigh_length"]', 'origin = [0, 0, "-thigh_lenght"]', "joints[16].origin[2]", "unknown parameter"),
    ('origin = [0, 0, "-upper_arm_length"]', 'origin = [0, 0, "-upper_arm_length * 0.5"]', "joints[8].origin[2]",
     "give it a name"),
    ("limits_deg = [0, 150]", "limits_deg = [150, 0]", "joints[8].limits_deg", "lower must be < upper"),
    ("axis = [0, 0, 1]", "axis = [0, 0, 0]", "joints[2].axis", "non-zero"),
    ('parent = "waist_link2"', 'parent = "waist_link9"', "joints[2].parent", "waist_link9"),
    ('body = "left_upper_arm"\nshape = "capsule"', 'body = "left_arm"\nshape = "capsule"', "volumes[5].body", "unknown body"),
    ('radius = "neck_radius"', 'raduis = "neck_radius"', "volumes[3].raduis", "unknown field"),
    ('shape = "sphere"\ncenter = [0, 0, "head_center_height"]', 'shape = "cube"\ncenter = [0, 0, "head_center_height"]',
     "volumes[4].shape", "expected one of"),
    ('semi_axes = ["girdle_depth", "shoulder_girdle_width / 2", "girdle_height"]', 'semi_axes = ["girdle_depth", 0, "girdle_height"]',
     "volumes[2].semi_axes", "> 0"),
    ('attached_to = "neck"', 'attached_to = "necks"', "volumes[4].attached_to", "unknown volume"),
    ('["leg_left", "leg_right"],', '["leg_left", "tail"],', "collision.segment_pairs[5]", "expected two of"),
    ("schema_version = 1", "schema_version = 2", "schema_version", "unsupported"),
    ("\n[collision]\n", "\n[collisions]\n", "collisions", "unknown field"),
]


@pytest.mark.parametrize("old, new, field, words", INVALID, ids=[i[2] for i in INVALID])
def test_validation_errors_name_the_file_and_field(tmp_path, old, new, field, words):
    path = tmp_path / "bad_humanoid.toml"
    message = edited_file_error(load_humanoid, path, DEFAULT_MODEL.read_text(), old, new)
    assert message.startswith(f"{path}: {field}:"), message
    assert words in message, message


def test_toml_syntax_error_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("name = \n")
    with pytest.raises(ValueError, match=r"broken\.toml: invalid TOML"):
        load_humanoid(path)


def test_check_q(model):
    with pytest.raises(ValueError, match=r"q: expected shape \(19,\) or \(T, 19\)"):
        model.check_q(np.zeros(18))
    with pytest.raises(ValueError, match="finite"):
        model.check_q(np.full(19, np.nan))
    np.testing.assert_array_equal(model.clip_to_limits(np.full(19, 10.0)), model.upper)
