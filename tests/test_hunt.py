"""The discrepancy hunter finds known peer errors and saves replayable minimal counterexamples."""

import pytest

from scabench.cases import load_family
from scabench.hunt import hunt_pair


def test_finds_fcl_signed_capsule_error_and_saves_a_replayable_case(tmp_path):
    result = hunt_pair("fcl", ("capsule", "capsule"), budget=80, seed=1, found_dir=tmp_path)
    # FCL's signed path runs capsule-capsule through GJK/EPA: errors of order 1e-5 m.
    assert 1e-6 < result.worst_error < 1e-3
    family = load_family(result.saved_to)
    (case,) = family.special
    assert case.extra["backend"] == "fcl" and case.extra["version"].startswith("python-fcl")
    assert case.extra["abs_error"] == pytest.approx(result.minimal_error)
    assert result.minimal_error >= 0.5 * result.worst_error - 1e-15


def test_finds_the_paper_methods_error_on_arm_torso_pairs(tmp_path):
    result = hunt_pair("paper", ("capsule", "elliptical_capsule"), budget=80, seed=2, found_dir=tmp_path)
    assert result.worst_error > 1e-3


def test_exact_reference_has_nothing_to_find(tmp_path):
    result = hunt_pair("reference", ("sphere", "elliptical_capsule"), budget=30, seed=0, found_dir=tmp_path)
    assert result.worst_error < 1e-9 and result.saved_to == ""


def test_unsupported_pair_is_reported_not_hunted(tmp_path):
    result = hunt_pair("coal", ("capsule", "elliptical_capsule"), budget=10, found_dir=tmp_path)
    assert result.saved_to == "unsupported" and result.examples == 0
