"""Accuracy runner: every backend against the exact reference, per case, with sign and timing.

One unit per (family, backend). A unit regenerates its family's seeded cases, evaluates the exact
reference and the backend on each, and returns one tidy row per case:

``case_id, family, pair, category, reference_category, backend, version, status, reason, distance,
reference_distance, error, abs_error, sign_agrees, witness_error, tessellation, hausdorff_a,
hausdorff_b, time_s``

``status`` is ``ok``, ``unsupported``, ``no_signed_distance`` (never a silent number), ``error``,
``timeout``, ``crash`` or ``not_replayed``. A user backend (``package.module:factory``) and any case
saved because a query on it never returned are queried in a watched worker
(:class:`scabench.verify.watchdog.RemoteBackend`), so a query that raises, hangs or crashes gives a
row with that status and the unit goes on; such rows carry no time.
Details (each column and status, daemonic processes): docs/verification.md#accuracy-runner
"""

from __future__ import annotations

import multiprocessing
import time
from pathlib import Path

import numpy as np
import pandas as pd

import reference_impl as ri
from scabench.backends import get_backend
from scabench.backends.base import NoSignedDistance, Unsupported
from scabench.verify.cases import CaseFamily, load_family
from scabench.verify.defaults import DEFAULT_CALL_TIMEOUT_S, WARM_UP_TIMEOUT_S
from scabench.verify.watchdog import QueryError, QueryFailure, RemoteBackend

__all__ = ["accuracy_unit", "accuracy_units", "is_user_backend", "summarize", "SIGN_TOLERANCE", "TIMING_COLUMNS", "REPLAY_CALL_TIMEOUT_S",
           "is_hang_case"]

#: The sign of a reference distance within this of zero is not judged.
SIGN_TOLERANCE = 1e-9
#: Columns that change between runs of the same inputs.
TIMING_COLUMNS = ("time_s",)
_REPEATS = 3
#: Per-call time limit (seconds) when replaying a case on which a query once never returned.
REPLAY_CALL_TIMEOUT_S = 5.0
_NOT_REPLAYED = object()


def is_hang_case(case) -> bool:
    """Whether a case was saved because a backend query on it did not return (or crashed)."""
    extra = case.extra or {}
    return extra.get("finding") in ("timeout", "crash") or "hung_after_s" in extra


def _time_call(func, *args, repeats=_REPEATS):
    """(outcome, median seconds); an exception is a :class:`QueryError` outcome with no time."""
    times = []
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        try:
            out = func(*args)
        except Exception as exc:
            return QueryError(f"{type(exc).__name__}: {exc}", "", *args), np.nan
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times))


def is_user_backend(name: str) -> bool:
    """Whether a backend name is a user backend (``package.module:factory``)."""
    return ":" in name


def accuracy_unit(family_path: str, backend: str, per_category: int, seed: int | None = None,
                  case_hash: str | None = None, call_timeout_s: float = DEFAULT_CALL_TIMEOUT_S,
                  warm_up_timeout_s: float = WARM_UP_TIMEOUT_S) -> pd.DataFrame:
    """Rows of one (family, backend) unit; see the module docstring for the columns.

    ``case_hash`` (the family's content hash when the unit was planned) makes the unit's
    fingerprint follow the file's content; a file edited since then is an error.
    ``call_timeout_s`` and ``warm_up_timeout_s`` are the time limits of a user backend's queries.
    """
    family = load_family(family_path)
    if case_hash is not None and family.content_hash != case_hash:
        raise ValueError(f"{family_path}: changed while the run was in progress (content hash differs)")
    cases = family.cases(per_category=per_category, seed=seed)
    impl = get_backend(backend)
    daemonic = multiprocessing.current_process().daemon
    isolated = is_user_backend(backend) and not daemonic
    rows = []
    safe = [c for c in cases if not is_hang_case(c)]
    if safe and not isolated:  # warm-up: JIT compilation and library initialisation stay out of the timings
        _time_call(impl.distance, safe[0].a, safe[0].b, repeats=1)
    remote = None
    try:
        for case in cases:
            if is_hang_case(case) and daemonic:
                rows.append(_row(family, case, impl, _NOT_REPLAYED, np.nan))
            elif is_hang_case(case) or isolated:
                if remote is None:
                    timeout = call_timeout_s if isolated else REPLAY_CALL_TIMEOUT_S
                    remote = RemoteBackend(backend, timeout, warm_up_timeout_s)
                rows.append(_row(family, case, impl, *_replay(remote, case)))
            else:
                rows.append(_row(family, case, impl, *_time_call(impl.distance, case.a, case.b)))
    finally:
        if remote is not None:
            remote.close()
    return pd.DataFrame(rows, columns=_COLUMNS)


def _replay(remote, case):
    """(outcome, nan) from the worker, or (QueryFailure, nan) if the query fails or does not return."""
    try:
        return remote.distance(case.a, case.b), np.nan
    except QueryFailure as exc:
        return exc, np.nan
    except Exception as exc:  # the backend raised in the worker
        return QueryError(f"{type(exc).__name__}: {exc}", remote.name, case.a, case.b), np.nan


def _row(family, case, impl, outcome, elapsed) -> dict:
    ref = ri.signed_distance(case.a, case.b)
    info = impl.pair_info(case.a, case.b) if hasattr(impl, "pair_info") else None
    info = info or {}
    row = {
        "case_id": case.case_id,
        "family": family.name,
        "pair": f"{case.pair[0]}-{case.pair[1]}",
        "category": case.category,
        "reference_category": _category(ref.distance),
        "backend": impl.name,
        "version": impl.version,
        "reference_distance": ref.distance,
        "tessellation": info.get("tessellation", ""),
        "hausdorff_a": info.get("hausdorff_a", np.nan),
        "hausdorff_b": info.get("hausdorff_b", np.nan),
        "time_s": elapsed,
    }
    if outcome is _NOT_REPLAYED:
        row.update(status="not_replayed", reason="a query on this case once never returned; a daemonic process "
                   "(e.g. a Dask worker) cannot replay it in a watched worker", distance=np.nan, error=np.nan,
                   abs_error=np.nan, sign_agrees=np.nan, witness_error=np.nan)
    elif isinstance(outcome, QueryFailure):
        row.update(status=outcome.finding, reason=str(outcome), distance=np.nan, error=np.nan,
                   abs_error=np.nan, sign_agrees=np.nan, witness_error=np.nan)
    elif isinstance(outcome, (Unsupported, NoSignedDistance)):
        row.update(status="unsupported" if isinstance(outcome, Unsupported) else "no_signed_distance",
                   reason=outcome.reason, distance=np.nan, error=np.nan, abs_error=np.nan,
                   sign_agrees=np.nan, witness_error=np.nan)
    else:
        d = float(outcome.distance)
        judged = abs(ref.distance) >= SIGN_TOLERANCE
        row.update(
            status="ok",
            reason="",
            distance=d,
            error=d - ref.distance,
            abs_error=abs(d - ref.distance),
            sign_agrees=(np.sign(d) == np.sign(ref.distance)) if judged else np.nan,
            witness_error=float(max(np.linalg.norm(np.asarray(outcome.point_a) - ref.point_a),
                                    np.linalg.norm(np.asarray(outcome.point_b) - ref.point_b))),
        )
    return row


_COLUMNS = [
    "case_id", "family", "pair", "category", "reference_category", "backend", "version", "status", "reason",
    "distance", "reference_distance", "error", "abs_error", "sign_agrees", "witness_error", "tessellation",
    "hausdorff_a", "hausdorff_b", "time_s",
]


def _category(distance: float) -> str:
    from scabench.verify.cases import categorize

    return categorize(distance)


def accuracy_units(families: list[CaseFamily], backends: list[str], per_category: int, seed: int | None,
                   call_timeout_s: float = DEFAULT_CALL_TIMEOUT_S, warm_up_timeout_s: float = WARM_UP_TIMEOUT_S):
    """The units of an accuracy run, one per (family, backend)."""
    from scabench.runs.units import Unit

    units = []
    for fam in families:
        for name in backends:
            limits = {"call_timeout_s": call_timeout_s, "warm_up_timeout_s": warm_up_timeout_s} \
                if is_user_backend(name) else {}
            units.append(Unit("accuracy", f"{fam.name}__{name}", accuracy_unit,
                              {"family_path": str(Path(fam.path)), "backend": name, "per_category": per_category,
                               "seed": seed, "case_hash": fam.content_hash, **limits}))
    return units


def summarize(rows: pd.DataFrame) -> pd.DataFrame:
    """Per pair x backend x category: max / p99 / median |error|, sign disagreements, time.

    Parameters
    ----------
    rows : DataFrame
        Output of :func:`accuracy_unit` (concatenated).

    Returns
    -------
    DataFrame
        One row per (pair, backend, category) with ``n``, ``n_ok``, ``status`` counts
        (``n_unsupported``, ``n_no_signed_distance``, ``n_timeout`` (crashes included), ``n_error``),
        ``max_abs_error``, ``p99_abs_error``, ``median_abs_error``, ``sign_disagreements``,
        ``sign_disagreement_rate``, ``median_time_s``, ``iqr_time_s``.
    """
    out = []
    for (pair, backend, category), g in rows.groupby(["pair", "backend", "reference_category"], sort=True):
        ok = g[g.status == "ok"]
        judged = ok["sign_agrees"].dropna().astype(bool)
        errors = ok["abs_error"].to_numpy(float)
        times = g["time_s"].to_numpy(float)
        times = times[np.isfinite(times)]  # replayed hang cases carry no time
        out.append({
            "pair": pair,
            "backend": backend,
            "category": category,
            "n": len(g),
            "n_ok": len(ok),
            "n_unsupported": int((g.status == "unsupported").sum()),
            "n_no_signed_distance": int((g.status == "no_signed_distance").sum()),
            "n_timeout": int(g.status.isin(["timeout", "crash"]).sum()),
            "n_error": int((g.status == "error").sum()),
            "max_abs_error": float(errors.max()) if len(errors) else np.nan,
            "p99_abs_error": float(np.percentile(errors, 99)) if len(errors) else np.nan,
            "median_abs_error": float(np.median(errors)) if len(errors) else np.nan,
            "sign_disagreements": int((~judged).sum()),
            "sign_disagreement_rate": float((~judged).mean()) if len(judged) else np.nan,
            "median_time_s": float(np.median(times)) if len(times) else np.nan,
            "iqr_time_s": float(np.subtract(*np.percentile(times, [75, 25]))) if len(times) else np.nan,
        })
    return pd.DataFrame(out)
