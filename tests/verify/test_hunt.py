"""The discrepancy hunter finds known peer errors, saves replayable minimal counterexamples, and always
ends: a query that never returns is a "timeout" finding, and a hunt has a wall-clock budget."""

import time

import numpy as np
import pytest

import reference_impl as ri
from scabench.verify.accuracy import accuracy_unit
from scabench.verify.cases import load_family
from scabench.verify.found import save_found_case
from scabench.verify.hunt import hunt_pair

MINIMAL = "hunt: minimal pair"
#: A watched query not answered after this long is a timeout (seconds; short for the tests).
TEST_CALL_TIMEOUT_S = 1.0
#: How long the sleeping backend "hangs" (seconds): far beyond the timeout, so a hunt that waited
#: for it would be obvious.
HANG_S = 60.0
#: The slow backend's time per query (seconds) and the hunt's time limit: the budget of examples
#: would take SLOW_BUDGET * SLOW_QUERY_S = 20 s, twenty times the limit.
SLOW_QUERY_S = 0.2
SLOW_BUDGET = 100
SLOW_TIME_LIMIT_S = 1.0


def _case(path, prefix):
    cases = [c for c in load_family(path).special if c.case_id.rsplit("/", 1)[-1].startswith(prefix)]
    assert cases, f"{path} has no case labelled {prefix!r}"
    return cases


def test_finds_fcl_signed_capsule_error_and_saves_a_replayable_case(tmp_path):
    result = hunt_pair("fcl", ("capsule", "capsule"), budget=80, seed=1, found_dir=tmp_path,
                       call_timeout_s=TEST_CALL_TIMEOUT_S)
    # FCL's signed path runs capsule-capsule through GJK/EPA: errors of order 1e-5 m.
    assert 1e-6 < result.worst_error < 1e-3
    (case,) = _case(result.saved_to, MINIMAL)
    assert case.extra["backend"] == "fcl" and case.extra["version"].startswith("python-fcl")
    assert case.extra["abs_error"] == pytest.approx(result.minimal_error)
    assert result.minimal_error >= 0.5 * result.worst_error - 1e-15
    # FCL's GJK/EPA may also never return on nested capsules: such queries are findings, not hangs
    assert result.status == ("timeout" if result.timeouts else "ok")


def test_finds_the_paper_methods_error_on_arm_torso_pairs(tmp_path):
    result = hunt_pair("paper", ("capsule", "elliptical_capsule"), budget=80, seed=2, found_dir=tmp_path)
    assert result.worst_error > 1e-3 and result.status == "ok" and not result.time_limited


def test_exact_reference_has_nothing_to_find(tmp_path):
    result = hunt_pair("reference", ("sphere", "elliptical_capsule"), budget=30, seed=0, found_dir=tmp_path,
                       isolate=False)
    assert result.worst_error < 1e-9 and result.saved_to == ""


def test_unsupported_pair_is_reported_not_hunted(tmp_path):
    result = hunt_pair("coal", ("capsule", "elliptical_capsule"), budget=10, found_dir=tmp_path)
    assert result.saved_to == "unsupported" and result.examples == 0 and result.status == "unsupported"


# -- backends that sleep ---------------------------------------------------------------------------


class Sleepy:
    """The reference, off by 1 mm, except that it sleeps ``seconds`` on concentric pairs of equal
    shapes (the first example hypothesis draws) or on every query (``always``)."""

    version = "test"

    def __init__(self, seconds: float, always: bool = False):
        self.seconds = seconds
        self.always = always
        self.name = "sleepy"

    def supports(self, kind_a, kind_b):
        return True

    def distance(self, A, B):
        res = ri.signed_distance(A, B)
        if self.always or (np.array_equal(A.center, B.center) and A == B.translated(A.center - B.center)):
            time.sleep(self.seconds)
        return ri.DistanceResult(res.distance + 1e-3, res.point_a, res.point_b, res.normal)


def make_hanging():
    return Sleepy(HANG_S)


def make_slow():
    return Sleepy(SLOW_QUERY_S, always=True)


HERE = __name__  # importable by this name in the watched worker: pytest put its root on sys.path


def test_a_query_that_never_returns_is_a_timeout_finding_and_the_hunt_goes_on(tmp_path):
    started = time.monotonic()
    result = hunt_pair(f"{HERE}:make_hanging", ("sphere", "sphere"), budget=10, seed=0, found_dir=tmp_path,
                       call_timeout_s=TEST_CALL_TIMEOUT_S)
    assert time.monotonic() - started < HANG_S, "the hunt waited for the hung query"
    assert result.status == "timeout" and result.timeouts >= 1, result.row()
    assert "did not return" in result.note
    # the search went on after the timeout: the 1 mm error was still measured and shrunk
    assert result.worst_error == pytest.approx(1e-3, rel=1e-6, abs=0)
    assert result.examples == 10
    (hung, *_) = _case(result.saved_to, "hunt: query did not return")
    assert hung.extra["finding"] == "timeout" and hung.extra["call_timeout_s"] == TEST_CALL_TIMEOUT_S
    assert np.array_equal(hung.a.center, hung.b.center)


def test_the_accuracy_suite_replays_a_timeout_case_under_a_time_limit(tmp_path, monkeypatch):
    sphere = ri.Sphere([0.0, 0.0, 0.0], 0.1)
    record = {"kind": "hunt", "finding": "timeout", "call_timeout_s": TEST_CALL_TIMEOUT_S}
    save_found_case("sleepy", "test", ("sphere", "sphere"), "hunt: query did not return #1", sphere, sphere, record,
                    tmp_path)
    path = save_found_case("sleepy", "test", ("sphere", "sphere"), "separated", sphere,
                           sphere.translated([0.5, 0.0, 0.0]), {"kind": "hunt"}, tmp_path)
    monkeypatch.setattr("scabench.verify.accuracy.REPLAY_CALL_TIMEOUT_S", TEST_CALL_TIMEOUT_S)
    started = time.monotonic()
    rows = accuracy_unit(str(path), f"{HERE}:make_hanging", 0).set_index("case_id")
    assert time.monotonic() - started < HANG_S
    hung = rows[rows.index.str.contains("did not return")]
    assert len(hung) == 1 and (hung.status == "timeout").all() and hung.distance.isna().all()
    assert hung.time_s.isna().all()
    assert (rows[~rows.index.str.contains("did not return")].status == "ok").all()


def test_a_hunt_stops_at_its_time_limit(tmp_path):
    result = hunt_pair(f"{HERE}:make_slow", ("sphere", "capsule"), budget=SLOW_BUDGET, seed=0, save=False,
                       isolate=False, time_limit_s=SLOW_TIME_LIMIT_S)
    assert result.time_limited and result.status == "ok"
    assert 0 < result.examples < SLOW_BUDGET
    assert "time limit" in result.note
    assert result.worst_error == pytest.approx(1e-3, rel=1e-6, abs=0)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"budget": 0}, "budget"), ({"time_limit_s": 0}, "time_limit_s"), ({"call_timeout_s": -1.0}, "call_timeout_s")])
def test_bad_arguments_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        hunt_pair("reference", ("sphere", "sphere"), **{"budget": 5, **kwargs})


# -- a backend whose answers are not repeatable -------------------------------------------------------


class Unrepeatable:
    """The reference, off by 1 cm the first time it is asked a pair, exact when asked it again."""

    version = "test"
    name = "unrepeatable"

    def __init__(self):
        self.seen = set()

    def supports(self, kind_a, kind_b):
        return True

    def distance(self, A, B):
        key = (repr(A), repr(B))
        res = ri.signed_distance(A, B)
        offset = 0.0 if key in self.seen else 1e-2
        self.seen.add(key)
        return ri.DistanceResult(res.distance + offset, res.point_a, res.point_b, res.normal)


def make_unrepeatable():
    return Unrepeatable()


class NanOnRepeat(Unrepeatable):
    """Off by 1 cm the first time it is asked a pair, NaN when asked it again."""

    name = "nan-on-repeat"

    def distance(self, A, B):
        first = (repr(A), repr(B)) not in self.seen
        res = super().distance(A, B)
        return res if first else ri.DistanceResult(np.full_like(res.distance, np.nan), res.point_a, res.point_b,
                                                   res.normal)


def test_a_backend_that_answers_a_pair_with_nan_when_asked_again_saves_a_readable_case(tmp_path, monkeypatch):
    # as a built-in adapter: its answers reach the hunt unchecked (a user backend's NaN is a query error)
    monkeypatch.setattr("scabench.verify.hunt.get_backend", lambda name: NanOnRepeat())
    result = hunt_pair("nan-on-repeat", ("sphere", "sphere"), budget=20, seed=0, save=True, found_dir=str(tmp_path),
                       isolate=False)
    assert result.status == "ok" and "not repeatable" in result.note
    assert result.worst_error == pytest.approx(1e-2, rel=1e-6)
    saved = sorted(tmp_path.glob("*.toml"))
    assert saved
    for path in saved:
        load_family(path)  # finite numbers only: the accuracy suite reads these back


def test_a_backend_that_answers_a_pair_differently_is_reported_not_a_crash():
    result = hunt_pair(f"{HERE}:make_unrepeatable", ("sphere", "sphere"), budget=20, seed=0, save=False,
                       isolate=False)
    assert result.status == "ok" and "not repeatable" in result.note
    assert result.worst_error == pytest.approx(1e-2, rel=1e-6)
