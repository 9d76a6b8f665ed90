"""The watched worker processes: a query that never returns is abandoned after the call timeout with its
input kept, a worker that dies is reported as such, and neither a worker nor its folder is left behind.

The command-line runs through these (rows of ``accuracy``, ``hunt`` and ``properties``) are tested in
``test_isolation.py``; here the two classes are driven directly, with a small user backend that
misbehaves only on marked inputs (so its warm-up queries are answered).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import types

import numpy as np
import pytest

import reference_impl as ri
from scabench.backends import get_backend
from scabench.runs.lifecycle import pid_alive
from scabench.verify.watchdog import (
    Heartbeat,
    KnownHang,
    QueryCrashed,
    QueryFailure,
    QueryTimeout,
    RemoteBackend,
    Watchdog,
    WatchedBackend,
    check_call_timeout,
)

#: Short limits: a hanging query costs about one second (the worker is then killed).
CALL_S = 1.0
WARM_UP_S = 30.0  # only a limit: the warm-up queries of the test backend return at once

PLUGIN = '''\
import os
import time

import reference_impl as ri
from scabench.verify.watchdog import WARM_UP_SIZE_M, KnownHang

#: Sphere radii (m) on which the backend misbehaves.
HANG, CRASH, RAISE = 0.123, 0.321, 0.111


class Marked:
    """The exact reference, except on spheres of a marked radius."""

    version = "1"

    def __init__(self, name="marked", hang_on=()):
        self.name = name
        self.hang_on = tuple(hang_on)

    def supports(self, kind_a, kind_b):
        return True

    def distance(self, A, B):
        radii = {float(s.radius) for s in (A, B) if s.kind == "sphere"}
        if HANG in radii or radii & set(self.hang_on):
            time.sleep(3600)
        if CRASH in radii:
            os._exit(7)
        if RAISE in radii:
            raise RuntimeError("marked input refused")
        return ri.signed_distance(A, B)


def make():
    return Marked()


def hangs_on_warm_up():
    return Marked("warm-hang", hang_on=(WARM_UP_SIZE_M,))  # the warm-up spheres' radius


def distances(pairs, backend):
    out = []
    for a, b in pairs:
        try:
            out.append(backend.distance(a, b))
        except KnownHang as exc:
            out.append(f"known hang: {exc}")
    return out


def pid(backend):
    return os.getpid()


def exits(code, backend):
    os._exit(code)


def raises(backend):
    raise ValueError("the task gave up")
'''


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """The test backend's module on ``sys.path`` (the forked workers inherit it)."""
    folder = tmp_path / "plugins"
    folder.mkdir()
    (folder / "watchdog_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.delitem(sys.modules, "watchdog_plugin", raising=False)
    import watchdog_plugin

    return watchdog_plugin


def _pairs(seed: int = 0, n: int = 4) -> list:
    rng = np.random.default_rng(seed)
    return [(ri.Capsule(rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.1, rng.uniform(0.02, 0.1)),
             ri.Sphere(rng.normal(size=3) * 0.2, rng.uniform(0.02, 0.1))) for _ in range(n)]


def _marked(radius: float):
    return ri.Capsule([0.0, 0.0, 0.0], [0.0, 0.0, 0.2], 0.05), ri.Sphere([0.3, 0.0, 0.0], radius)


@contextlib.contextmanager
def _started_remote(seed: int):
    """A RemoteBackend of the test backend whose worker has answered one query; yields it and the worker's pid."""
    with RemoteBackend("watchdog_plugin:make", CALL_S, WARM_UP_S) as remote:
        remote.distance(*_pairs(seed, 1)[0])
        yield remote, remote.process.pid


def _assert_same(got, expected) -> None:
    assert isinstance(got, ri.DistanceResult)
    for field in ri.DistanceResult._fields:
        np.testing.assert_array_equal(getattr(got, field), getattr(expected, field), err_msg=field)


# ---------------------------------------------------------------------------------------------
# check_call_timeout
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [1, 0.25, 1e-3, 600.0, np.float64(2.5)])
def test_call_timeout_accepts_positive_seconds(value):
    got = check_call_timeout(value)
    assert got == float(value) and type(got) is float


@pytest.mark.parametrize("value", [0, -1, 0.0, -0.5, math.nan, math.inf, True, False, "1", None, [1.0]])
def test_call_timeout_refuses_anything_else(value):
    with pytest.raises(ValueError, match=r"^call_timeout_s: expected a positive number of seconds, got "):
        check_call_timeout(value)
    with pytest.raises(ValueError, match=r"^--call-timeout: "):
        check_call_timeout(value, "--call-timeout")


def test_bad_timeouts_are_refused_before_a_worker_or_folder_exists(plugin, monkeypatch):
    import scabench.runs.lifecycle as lifecycle

    made = []
    monkeypatch.setattr(lifecycle, "make_temp_folder", lambda prefix: made.append(prefix) or "unused")
    with pytest.raises(ValueError, match="^call_timeout_s: "):
        Watchdog(call_timeout_s=0)
    with pytest.raises(ValueError, match="^warm_up_timeout_s: "):
        Watchdog(warm_up_timeout_s=math.inf)
    with pytest.raises(ValueError, match="^call_timeout_s: "):
        RemoteBackend("watchdog_plugin:make", call_timeout_s=-1)
    with pytest.raises(ValueError, match="^warm_up_timeout_s: "):
        RemoteBackend("watchdog_plugin:make", warm_up_timeout_s=math.nan)
    assert made == []


# ---------------------------------------------------------------------------------------------
# The worker side, in this process: Heartbeat and WatchedBackend
# ---------------------------------------------------------------------------------------------


def test_watched_backend_announces_each_call_and_skips_known_hangs(plugin, tmp_path):
    stamp = types.SimpleNamespace(value=0.0)
    seen = []

    class Inner:
        name, version = "inner", "0"

        def supports(self, kind_a, kind_b):
            return True

        def distance(self, A, B):
            import pickle

            with open(tmp_path / "call.pkl", "rb") as fh:
                seen.append((stamp.value, pickle.load(fh)))
            return ri.signed_distance(A, B)

    watched = WatchedBackend(Inner(), Heartbeat(stamp, str(tmp_path / "call.pkl"), 7.0))
    (A, B), (C, D) = _pairs(1, 2)
    _assert_same(watched.distance(A, B), ri.signed_distance(A, B))
    deadline, shapes = seen[0]
    assert deadline > 0.0 and shapes == (A, B)  # the deadline and the input were set before the call
    assert stamp.value == 0.0  # and cleared after it
    watched.avoid = [(C, D)]
    with pytest.raises(KnownHang, match="inner did not return on this input before"):
        watched.distance(C.translated([0.0, 0.0, 0.0]), D)  # an equal input, not the same object
    assert len(seen) == 1  # the known hang was not called
    _assert_same(watched.distance(D, C), ri.signed_distance(D, C))  # the other order is another input
    assert (watched.name, watched.version, watched.supports("sphere", "capsule")) == ("inner", "0", True)


# ---------------------------------------------------------------------------------------------
# Watchdog: whole tasks in a watched worker
# ---------------------------------------------------------------------------------------------


def test_watchdog_runs_a_task_like_the_in_process_backend(plugin):
    pairs = _pairs(2)
    local = get_backend("reference")
    with Watchdog(CALL_S, WARM_UP_S) as watchdog:
        assert os.path.isdir(watchdog.folder)
        status, results = watchdog.run("reference", ("capsule", "sphere"), plugin.distances, {"pairs": pairs})
        assert status == "ok"
        for got, (a, b) in zip(results, pairs, strict=True):
            _assert_same(got, local.distance(a, b))
        status, worker = watchdog.run("reference", ("capsule", "sphere"), plugin.pid, {})
        assert status == "ok" and worker != os.getpid() and pid_alive(worker)
        assert watchdog.run("reference", ("capsule", "sphere"), plugin.raises, {}) == \
            ("error", "ValueError: the task gave up")
        assert watchdog.run("reference", ("capsule", "sphere"), plugin.pid, {}) == ("ok", worker)  # kept
        folder = watchdog.folder
    assert not os.path.exists(folder)
    assert not pid_alive(worker)


def test_watchdog_reports_a_hung_query_with_its_input(plugin):
    A, B = _marked(plugin.HANG)
    pairs = [_pairs(3, 1)[0], (A, B)]
    with Watchdog(CALL_S, WARM_UP_S) as watchdog:
        _, worker = watchdog.run("watchdog_plugin:make", ("capsule", "sphere"), plugin.pid, {})
        status, shapes = watchdog.run("watchdog_plugin:make", ("capsule", "sphere"), plugin.distances,
                                      {"pairs": pairs})
        assert status == "hung" and shapes == (A, B)
        assert watchdog.process is None and not pid_alive(worker)
        # the rerun with the input avoided: KnownHang in the worker instead of a second hang
        status, results = watchdog.run("watchdog_plugin:make", ("capsule", "sphere"), plugin.distances,
                                       {"pairs": pairs}, avoid=[shapes])
        assert status == "ok"
        _assert_same(results[0], ri.signed_distance(*pairs[0]))
        assert results[1] == "known hang: marked did not return on this input before; not called again"
        folder = watchdog.folder
        assert os.path.isdir(folder)
    assert not os.path.exists(folder)


def test_watchdog_reports_a_dead_worker_and_starts_another(plugin):
    with Watchdog(CALL_S, WARM_UP_S) as watchdog:
        _, first = watchdog.run("reference", ("sphere", "sphere"), plugin.pid, {})
        assert watchdog.run("reference", ("sphere", "sphere"), plugin.exits, {"code": 3}) == ("crashed", 3)
        assert watchdog.process is None and not pid_alive(first)
        status, second = watchdog.run("reference", ("sphere", "sphere"), plugin.pid, {})
        assert status == "ok" and second != first
        status, results = watchdog.run("watchdog_plugin:make", ("capsule", "sphere"), plugin.distances,
                                       {"pairs": [_marked(plugin.CRASH)]})
        assert status == "crashed" and results == 7


# ---------------------------------------------------------------------------------------------
# RemoteBackend: one query at a time in a worker
# ---------------------------------------------------------------------------------------------


def test_remote_backend_answers_like_the_in_process_backend(plugin):
    local = get_backend("watchdog_plugin:make")
    with RemoteBackend("watchdog_plugin:make", CALL_S, WARM_UP_S) as remote:
        assert (remote.name, remote.version) == (local.name, local.version) == ("marked", "1")
        assert remote.supports("capsule", "sphere")
        for a, b in _pairs(4, 6):
            _assert_same(remote.distance(a, b), local.distance(a, b))
            _assert_same(remote.distance(b, a), local.distance(b, a))
        worker = remote.process.pid
        assert worker != os.getpid() and remote.restarts == 0
    assert remote.process is None and not pid_alive(worker)


def test_remote_backend_raises_query_timeout_and_replaces_the_worker(plugin):
    A, B = _marked(plugin.HANG)
    with _started_remote(5) as (remote, worker):
        with pytest.raises(QueryTimeout, match=r"^marked: the query did not return within 1 s$") as info:
            remote.distance(A, B)
        exc = info.value
        assert isinstance(exc, QueryFailure) and exc.finding == "timeout"
        assert (exc.backend, exc.a, exc.b) == ("marked", A, B)
        assert remote.process is None and remote.restarts == 1 and not pid_alive(worker)
        a, b = _pairs(6, 1)[0]
        _assert_same(remote.distance(a, b), ri.signed_distance(a, b))  # a fresh worker
        assert remote.process.pid != worker


def test_remote_backend_raises_query_crashed_when_the_worker_dies(plugin):
    A, B = _marked(plugin.CRASH)
    with _started_remote(7) as (remote, worker):
        with pytest.raises(QueryCrashed, match=r"the worker died inside the query") as info:
            remote.distance(A, B)
        assert info.value.finding == "crash" and (info.value.a, info.value.b) == (A, B)
        assert remote.process is None and not pid_alive(worker)
        a, b = _pairs(8, 1)[0]
        _assert_same(remote.distance(a, b), ri.signed_distance(a, b))


def test_remote_backend_passes_on_what_the_backend_raised(plugin):
    with _started_remote(9) as (remote, worker):
        with pytest.raises(RuntimeError, match="marked input refused"):
            remote.distance(*_marked(plugin.RAISE))
        assert remote.process.pid == worker and remote.restarts == 0  # the worker is fine: kept


def test_a_warm_up_that_never_returns_stops_that_pair_type(plugin):
    A, B = ri.Sphere([0.0, 0.0, 0.0], 0.05), ri.Sphere([0.3, 0.0, 0.0], 0.05)
    with RemoteBackend("watchdog_plugin:hangs_on_warm_up", CALL_S, warm_up_timeout_s=1.0) as remote:
        with pytest.raises(QueryTimeout, match=r"a warm-up query of sphere-sphere; its later queries are not made"):
            remote.distance(A, B)
        assert remote.restarts == 1
        with pytest.raises(QueryTimeout, match="warm-up") as info:
            remote.distance(B, A)  # at once: no worker is started for it
        assert (info.value.a, info.value.b) == (B, A)
        assert remote.process is None and remote.restarts == 1
        # another pair type is warmed up on its own shapes (no sphere here): answered
        C, D = ri.Capsule([0, 0, 0], [0, 0, 0.2], 0.05), ri.Capsule([0.3, 0, 0], [0.3, 0, 0.2], 0.05)
        _assert_same(remote.distance(C, D), ri.signed_distance(C, D))
