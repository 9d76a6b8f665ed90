"""Discrepancy hunter: hypothesis search for a backend's worst disagreement with the exact reference.

Two phases per pair type. *Search*: hypothesis generates body-sized pairs and is steered by
``target()`` towards large ``|d_backend - d_exact|``. *Shrink*: ``hypothesis.find`` then looks for
the simplest pair whose error is still at least half the worst one found, and that minimal
counterexample is saved under ``cases/found/`` so the accuracy suite replays it.

A hunt always ends: by default every query runs in a watched worker
(:class:`scabench.verify.watchdog.RemoteBackend`); one that does not return within
``call_timeout_s`` is saved as a finding and not queried again, and after
:data:`MAX_QUERY_FAILURES` of them the hunt stops. The whole hunt has a wall-clock budget
``time_limit_s`` (the search stops at :data:`SEARCH_SHARE` of it); a hunt that hit it says so
(``time_limited``), since its result then depends on the machine's speed.

Details: docs/verification.md#discrepancy-hunter
"""

from __future__ import annotations

import random
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from hypothesis import HealthCheck, Phase, find, given, settings, target
from hypothesis import seed as hypothesis_seed
from hypothesis.errors import Flaky, NoSuchExample

import reference_impl as ri
from scabench.backends import get_backend
from scabench.backends.base import NoSignedDistance, Unsupported
from scabench.verify.defaults import DEFAULT_CALL_TIMEOUT_S, DEFAULT_TIME_LIMIT_S, WARM_UP_TIMEOUT_S
from scabench.verify.found import save_found_case
from scabench.verify.strategies import pairs, source_independent_draws
from scabench.verify.watchdog import (
    QueryError,
    QueryFailure,
    RemoteBackend,
    check_call_timeout,
    warm_up,
)

__all__ = ["HuntResult", "hunt_pair", "error_of", "DEFAULT_TIME_LIMIT_S", "MAX_QUERY_FAILURES", "SEARCH_SHARE"]

#: Errors below this are floating-point noise: nothing is saved.
NOISE_M = 1e-9
#: Share of the time limit the search may use; the shrink gets the rest.
SEARCH_SHARE = 0.75
#: A hunt stops after this many queries that timed out or crashed.
MAX_QUERY_FAILURES = 8


class _OutOfTime(BaseException):
    """Stops a hypothesis run from inside its test function.

    A ``BaseException`` that is not an ``Exception``: hypothesis lets it through instead of
    treating it as a failing example to shrink.
    """


@dataclass
class HuntResult:
    """Outcome of one hunt (one backend, one pair type).

    Attributes
    ----------
    status : str
        ``"ok"``, ``"unsupported"``, ``"timeout"`` (some queries timed out), ``"crash"`` (the worker
        died inside a query) or ``"error"`` (some queries raised or returned no result); each failed
        query is a finding, saved with ``finding = "timeout"`` / ``"crash"`` / ``"error"``.
    timeouts : int
        Queries that did not return within the call timeout (crashes included).
    time_limited : bool
        The hunt's wall-clock budget stopped the search or the shrink before its example budget.
    elapsed_s : float
        Wall-clock time of the hunt.
    """

    backend: str
    version: str
    pair: tuple[str, str]
    examples: int
    worst_error: float
    worst_reference: float
    worst_backend_distance: float
    minimal_error: float
    saved_to: str
    a: object = None
    b: object = None
    status: str = "ok"
    timeouts: int = 0
    time_limited: bool = False
    elapsed_s: float = 0.0
    note: str = ""

    def row(self) -> dict:
        return {
            "backend": self.backend, "version": self.version, "pair": f"{self.pair[0]}-{self.pair[1]}",
            "status": self.status, "examples": self.examples, "worst_abs_error": self.worst_error,
            "reference_distance": self.worst_reference, "backend_distance": self.worst_backend_distance,
            "minimal_abs_error": self.minimal_error, "timeouts": self.timeouts, "time_limited": self.time_limited,
            "elapsed_s": self.elapsed_s, "saved_to": self.saved_to, "note": self.note,
        }


def error_of(backend, a, b) -> tuple[float, float, float]:
    """(|error|, reference distance, backend distance); error 0 where the backend gives no number."""
    ref = ri.signed_distance(a, b).distance
    out = backend.distance(a, b)
    if isinstance(out, (Unsupported, NoSignedDistance)):
        return 0.0, ref, float("nan")
    return abs(float(out.distance) - ref), ref, float(out.distance)


class _Queries:
    """The hunt's queries: errors, with failed queries (timeouts, crashes) recorded and not repeated."""

    def __init__(self, backend, search_deadline: float, end: float):
        self.backend = backend
        self.deadline = search_deadline
        self.end = end
        self.failures: list[QueryFailure] = []
        self.errors: list[QueryError] = []
        self.time_limited = False
        #: The shrink saw one pair's error above and then below the threshold (the answers vary).
        self.unrepeatable = False

    def error(self, a, b) -> tuple[float, float, float]:
        """``error_of`` the pair; raises :class:`_OutOfTime` once the deadline or the failure cap is reached."""
        if time.monotonic() > self.deadline:
            self.time_limited = True
            raise _OutOfTime
        if len(self.failures) >= MAX_QUERY_FAILURES:
            raise _OutOfTime
        if any(a == f.a and b == f.b for f in self.failures):
            return 0.0, np.nan, np.nan
        if any(a == e.a and b == e.b for e in self.errors):
            return 0.0, np.nan, np.nan
        try:
            return error_of(self.backend, a, b)
        except QueryFailure as exc:
            self.failures.append(exc)
            return 0.0, np.nan, np.nan
        except Exception as exc:  # the backend raised or returned something that is not a result
            self.errors.append(QueryError(f"{type(exc).__name__}: {exc}", self.backend.name, a, b))
            if len(self.errors) >= MAX_QUERY_FAILURES:
                raise _OutOfTime from None
            return 0.0, np.nan, np.nan


def _check_args(budget, time_limit_s) -> None:
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
        raise ValueError(f"budget: expected a positive integer, got {budget!r}")
    if isinstance(time_limit_s, bool) or not isinstance(time_limit_s, (int, float)) \
            or not (np.isfinite(time_limit_s) and time_limit_s > 0):
        raise ValueError(f"time_limit_s: expected a positive number of seconds, got {time_limit_s!r}")


#: Base settings of every hunt: hypothesis' defaults, whatever profile the caller loaded.
_HUNT_BASE = settings.get_profile("default")


def hunt_pair(backend_name: str, pair: tuple[str, str], budget: int = 200, seed: int = 0,
              save: bool = True, found_dir=None, *, isolate: bool = True,
              call_timeout_s: float = DEFAULT_CALL_TIMEOUT_S,
              time_limit_s: float = DEFAULT_TIME_LIMIT_S,
              warm_up_timeout_s: float = WARM_UP_TIMEOUT_S) -> HuntResult:
    """Search ``budget`` examples for the worst error of ``backend_name`` on ``pair``.

    Parameters
    ----------
    backend_name : str
    pair : (str, str)
        Shape kinds.
    budget : int
        Hypothesis examples in the search phase (the shrink phase gets the same again at most).
    seed : int
        Makes the search reproducible.
    save : bool
        Write the minimal counterexample (and any query that timed out) to ``cases/found``
        (or ``found_dir``).
    isolate : bool
        Run each backend query in a worker process under ``call_timeout_s`` (see the module
        docstring); False queries the backend in this process, with no protection against a
        query that never returns.
    call_timeout_s : float
        With ``isolate``, a query not answered within this long (seconds) is a ``timeout`` finding.
    time_limit_s : float
        Wall-clock budget of the whole hunt (seconds); the warm-up is not counted.
    warm_up_timeout_s : float
        With ``isolate``, the time limit of the warm-up queries (seconds).

    Returns
    -------
    HuntResult
    """
    _check_args(budget, time_limit_s)
    check_call_timeout(call_timeout_s)
    local = get_backend(backend_name)
    if not local.supports(*pair):
        return HuntResult(local.name, local.version, pair, 0, np.nan, np.nan, np.nan, np.nan, "unsupported",
                          status="unsupported")
    backend = RemoteBackend(backend_name, call_timeout_s, warm_up_timeout_s) if isolate else local
    try:
        with source_independent_draws():
            return _hunt(backend, pair, budget, seed, save, found_dir, time_limit_s,
                         call_timeout_s if isolate else None)
    finally:
        if isolate:
            backend.close()


def _hunt(backend, pair, budget, seed, save, found_dir, time_limit_s, call_timeout_s) -> HuntResult:
    try:  # the library's first call stays out of the time limit
        warm_up(backend, pair)
    except Exception:  # noqa: S110 - a failing or hanging backend fails the hunt's queries too, as findings
        pass
    started = time.monotonic()
    queries = _Queries(backend, started + SEARCH_SHARE * time_limit_s, started + time_limit_s)
    worst = {"err": 0.0, "ref": np.nan, "dist": np.nan, "a": None, "b": None}
    strategy = pairs(*pair)
    count = [0]

    # parent: the hunt must not inherit the caller's hypothesis profile (a test suite loads its own)
    @settings(_HUNT_BASE, max_examples=budget, database=None, deadline=None, derandomize=False, print_blob=False,
              phases=[Phase.generate, Phase.target], suppress_health_check=list(HealthCheck))
    @hypothesis_seed(seed)
    @given(strategy)
    def search(ab):
        err, ref, dist = queries.error(*ab)
        count[0] += 1
        target(float(np.log10(err + 1e-18)), label="log10 |error|")
        if err > worst["err"]:
            worst.update(err=err, ref=ref, dist=dist, a=ab[0], b=ab[1])

    try:
        search()
    except _OutOfTime:
        pass
    saved = ""
    a = b = None
    minimal = worst["err"]
    if worst["a"] is not None and worst["err"] >= NOISE_M:
        a, b, err, ref, dist = _shrink(queries, strategy, worst, budget, seed)
        minimal = err
        if save:
            saved = str(save_found_case(
                backend.name, backend.version, pair, "hunt: minimal pair with |error| >= half the worst", a, b,
                {"kind": "hunt", "abs_error": err, "reference_distance": ref, "backend_distance": dist,
                 "worst_abs_error_seen": worst["err"], "examples": count[0]},
                found_dir,
            ))
        if err > worst["err"]:  # shrinking can land on a worse pair than the search saw
            worst.update(err=err, ref=ref, dist=dist)
    failures = queries.failures
    notes = []
    if failures:
        notes.append(f"{len(failures)} quer{'y' if len(failures) == 1 else 'ies'} did not return "
                     f"({', '.join(sorted({f.finding for f in failures}))}) within {call_timeout_s:g} s")
        if len(failures) >= MAX_QUERY_FAILURES:
            notes.append(f"hunt stopped after {MAX_QUERY_FAILURES} failed queries")
        if save:
            for k, failure in enumerate(failures, 1):
                path = save_found_case(
                    backend.name, backend.version, pair, f"hunt: query did not return #{k}", failure.a, failure.b,
                    {"kind": "hunt", "finding": failure.finding, "call_timeout_s": float(call_timeout_s),
                     "message": str(failure)}, found_dir)
                saved = saved or str(path)
    if queries.errors:
        first = queries.errors[0]
        notes.append(f"{len(queries.errors)} quer{'y' if len(queries.errors) == 1 else 'ies'} raised or returned no "
                     f"result; first: {first}")
        if save:
            path = save_found_case(backend.name, backend.version, pair, "hunt: query raised", first.a, first.b,
                                   {"kind": "hunt", "finding": "error", "message": str(first)}, found_dir)
            saved = saved or str(path)
    if queries.time_limited:
        notes.append(f"stopped by the time limit of {time_limit_s:g} s")
    if queries.unrepeatable:
        notes.append("answers not repeatable: a pair asked again while shrinking gave another error, so the worst "
                     "pair seen is reported unshrunk")
    return HuntResult(backend.name, backend.version, pair, count[0], worst["err"], worst["ref"], worst["dist"],
                      minimal, saved, a, b, status=_status(failures, queries.errors), timeouts=len(failures),
                      time_limited=queries.time_limited, elapsed_s=time.monotonic() - started,
                      note="; ".join(notes))


def _status(failures: list, errors: list) -> str:
    """``crash`` or ``timeout`` if queries did not return (a crash first), ``error`` if some raised, else ``ok``."""
    findings = {f.finding for f in failures}
    if "crash" in findings:
        return "crash"
    if findings:
        return "timeout"
    return "error" if errors else "ok"


def _shrink(queries: _Queries, strategy, worst: dict, budget: int, seed: int):
    """The simplest pair whose error is at least half the worst; the worst itself if time is up."""
    threshold = 0.5 * worst["err"]
    queries.deadline = queries.end
    a, b = worst["a"], worst["b"]
    if time.monotonic() < queries.end:
        try:
            a, b = find(strategy, lambda ab: queries.error(*ab)[0] >= threshold,
                        settings=settings(_HUNT_BASE, max_examples=budget, database=None, deadline=None,
                                          suppress_health_check=list(HealthCheck)),
                        random=random.Random(seed))
        except (NoSuchExample, _OutOfTime):
            a, b = worst["a"], worst["b"]
        except Flaky:  # the backend answered the same pair differently when asked again
            queries.unrepeatable = True
            a, b = worst["a"], worst["b"]
    else:
        queries.time_limited = True
    queries.deadline = float("inf")  # the final measurement of the chosen pair is always made
    try:
        err, ref, dist = queries.error(a, b)
    except _OutOfTime:  # the failure cap was reached: no more queries
        ref = np.nan
    if np.isfinite(ref) and not np.isfinite(dist):
        # a pair answered with a number during the search is answered with none now
        queries.unrepeatable = True
    if not (np.isfinite(ref) and np.isfinite(dist)):  # the shrunk pair's query failed: keep the search's worst
        a, b = worst["a"], worst["b"]
        err, ref, dist = worst["err"], worst["ref"], worst["dist"]
    return a, b, err, ref, dist


def hunt_unit(backend: str, kind_a: str, kind_b: str, budget: int, seed: int, found_dir: str) -> pd.DataFrame:
    """One hunt as a one-row table (minimal counterexample saved under ``found_dir``)."""
    result = hunt_pair(backend, (kind_a, kind_b), budget=budget, seed=seed, save=True, found_dir=found_dir)
    row = result.row()
    row["saved_to"] = Path(row["saved_to"]).name if row["saved_to"] not in ("", "unsupported") else row["saved_to"]
    return pd.DataFrame([row])
