"""scabench.runs.warm_up: which kernel groups a command needs, and the order a cold compile runs in."""

import pytest

from scabench.runs import warm_up


class _Bar:
    """Records the steps a compile reports, in order."""

    def __init__(self):
        self.steps = []

    def set_postfix_str(self, text):
        self.steps.append(text)

    def update(self):
        pass


def test_groups_for_the_pair_types_and_the_dance():
    assert warm_up.groups_for([("sphere", "sphere")]) == ["sphere-sphere"]
    assert warm_up.groups_for([("capsule", "ellipsoid"), ("elliptical_capsule", "ellipsoid")]) == \
        ["one-ellipsoid", "two-ellipsoid"]
    assert warm_up.groups_for([("capsule", "capsule")], paper=True) == ["capsule-capsule", "paper-round"]
    assert set(warm_up.groups_for(dance=True, dance_paper=True)) == {"two-ellipsoid", "paper-round",
                                                                       "paper-ellipsoid"}
    assert warm_up.groups_for() == []


def test_unknown_group_is_a_value_error():
    with pytest.raises(ValueError, match="unknown kernel group.*nope"):
        warm_up.compile_kernels(["nope"], progress=False)


def test_a_cold_group_brings_its_part_first_and_a_cached_one_compiles_nothing(monkeypatch):
    ran = []
    cached = {"sphere-sphere"}
    monkeypatch.setattr(warm_up, "is_cached", lambda g: g in cached)
    monkeypatch.setattr(warm_up, "_mark", cached.add)
    monkeypatch.setattr(warm_up, "_run_group", lambda g: ran.append(g) or g)
    cold = warm_up.compile_kernels(["sphere-sphere", "two-ellipsoid"], progress=False, workers=1)
    assert cold == ["two-ellipsoid"]
    # compiled: the part, then its group; then both groups loaded into this process
    assert ran == ["two-ellipsoid-solver", "two-ellipsoid", "sphere-sphere", "two-ellipsoid"]
    ran.clear()
    assert warm_up.compile_kernels(["sphere-sphere", "two-ellipsoid"], progress=False) == []
    assert ran == ["sphere-sphere", "two-ellipsoid"]  # loaded only


def test_in_parallel_a_group_starts_only_after_its_part():
    """Real processes (the kernels load from the cache here): the two-ellipsoid batch kernel is submitted
    only once its solver is done, while the other worker takes the other groups."""
    bar = _Bar()
    warm_up._compile_tasks(["two-ellipsoid-solver", "two-ellipsoid", "sphere-sphere"], 2, bar)
    assert sorted(bar.steps) == ["sphere-sphere", "two-ellipsoid", "two-ellipsoid-solver"]
    assert bar.steps.index("two-ellipsoid-solver") < bar.steps.index("two-ellipsoid")
