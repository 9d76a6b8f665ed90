"""Work units: the resumable, executor-independent pieces every long run is split into.

A unit is a top-level function and its keyword arguments; it returns a pandas DataFrame. Each
finished unit is written atomically to ``<out>/units/<kind>/<key>.csv`` together with a small
``.json`` record of its arguments' hash, so an interrupted run resumed with the same arguments
recomputes nothing finished and duplicates no row. Units run serially, on a local process pool
(the default) or on a Dask distributed cluster (``scheduler="tcp://..."``); the numbers are the
same whichever ran them, because each unit is deterministic apart from its timing columns.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from .atomic import atomic_write_csv, atomic_write_json

__all__ = ["Unit", "UnitFailure", "run_units", "unit_paths"]

#: A unit still running after this many seconds is abandoned (a peer library that never returns).
DEFAULT_UNIT_TIMEOUT_S = 900.0


@dataclass(frozen=True)
class UnitFailure:
    """A unit that raised or timed out; the run goes on and the report says what was skipped."""

    kind: str
    key: str
    error: str


@dataclass(frozen=True)
class Unit:
    """One resumable piece of work.

    Attributes
    ----------
    kind : str
        Group of the unit (``accuracy``, ``dance``, ...), a sub-folder of ``units/``.
    key : str
        Unique within its kind; used as the file name.
    func : callable
        Top-level (picklable) function returning a DataFrame.
    kwargs : dict
        JSON-serialisable keyword arguments.
    """

    kind: str
    key: str
    func: Callable
    kwargs: dict = field(default_factory=dict)

    @property
    def fingerprint(self) -> str:
        text = json.dumps({"func": f"{self.func.__module__}.{self.func.__qualname__}", "kwargs": self.kwargs},
                          sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()

    def run(self) -> pd.DataFrame:
        return self.func(**self.kwargs)


def unit_paths(out_dir: Path, unit: Unit) -> tuple[Path, Path]:
    """The CSV and the JSON record of a unit."""
    safe = "".join(ch if ch.isalnum() or ch in "-_.@" else "_" for ch in unit.key)
    base = Path(out_dir) / "units" / unit.kind
    return base / f"{safe}.csv", base / f"{safe}.json"


def _is_done(out_dir: Path, unit: Unit) -> bool:
    csv, record = unit_paths(out_dir, unit)
    if not (csv.exists() and record.exists()):
        return False
    try:
        return json.loads(record.read_text()).get("fingerprint") == unit.fingerprint
    except (OSError, json.JSONDecodeError):
        return False


def _store(out_dir: Path, unit: Unit, frame: pd.DataFrame) -> None:
    csv, record = unit_paths(out_dir, unit)
    atomic_write_csv(csv, frame)
    atomic_write_json(record, {"kind": unit.kind, "key": unit.key, "fingerprint": unit.fingerprint,
                               "rows": len(frame)})


def _run_unit(unit: Unit) -> pd.DataFrame:
    return unit.run()


def run_units(
    units: list[Unit],
    out_dir: str | os.PathLike,
    *,
    resume: bool = True,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    description: str = "units",
    timeout_s: float = DEFAULT_UNIT_TIMEOUT_S,
    failures: list | None = None,
) -> dict[str, pd.DataFrame]:
    """Run units (skipping finished ones when ``resume``) and return their frames by key.

    Parameters
    ----------
    units : list of Unit
    out_dir : path
        Root of the run's output; unit files go under ``units/``.
    resume : bool
        Reuse units already stored with the same fingerprint.
    workers : int, optional
        Local processes (default: the machine's core count; 1 runs in this process).
    scheduler : str, optional
        Address of a Dask distributed scheduler; overrides ``workers``.
    progress : bool
        Show a progress bar on stderr.
    description : str
        Label of the progress bar.
    timeout_s : float
        Units still running this long after the last one finished are abandoned (local pool only).
    failures : list, optional
        If given, units that raise or time out are appended here as :class:`UnitFailure` and the
        run continues; otherwise the first failure is raised.

    Returns
    -------
    frames : dict of key -> DataFrame
        Finished units only.
    """
    out_dir = Path(out_dir)
    keys = [(u.kind, u.key) for u in units]
    if len(set(keys)) != len(keys):
        raise ValueError("run_units: duplicate unit keys")
    todo = [u for u in units if not (resume and _is_done(out_dir, u))]
    bar = _progress(len(units), description, progress)
    bar.update(len(units) - len(todo))
    if todo:
        if scheduler:
            _run_dask(todo, out_dir, scheduler, bar)
        elif (workers or os.cpu_count() or 1) <= 1:
            for unit in todo:
                try:
                    _store(out_dir, unit, unit.run())
                except Exception as exc:
                    _fail(unit, exc, failures)
                bar.update(1)
        else:
            _run_pool(todo, out_dir, workers or os.cpu_count(), timeout_s, failures, bar)
    bar.close()
    return {u.key: pd.read_csv(unit_paths(out_dir, u)[0]) for u in units if _is_done(out_dir, u)}


def _fail(unit: Unit, exc: BaseException, failures) -> None:
    if failures is None:
        raise exc
    failures.append(UnitFailure(unit.kind, unit.key, f"{type(exc).__name__}: {exc}"))


def _run_pool(todo, out_dir, workers, timeout_s, failures, bar) -> None:
    pool = ProcessPoolExecutor(max_workers=workers)
    futures = {pool.submit(_run_unit, u): u for u in todo}
    pending = set(futures)
    try:
        while pending:
            done, pending = wait(pending, timeout=timeout_s, return_when=FIRST_COMPLETED)
            if not done:  # nothing finished for timeout_s: a library call that never returns
                for fut in pending:
                    _fail(futures[fut], TimeoutError(f"no unit finished for {timeout_s:g} s"), failures)
                for proc in list((getattr(pool, "_processes", None) or {}).values()):
                    proc.terminate()
                break
            for fut in done:
                try:
                    _store(out_dir, futures[fut], fut.result())
                except Exception as exc:
                    _fail(futures[fut], exc, failures)
                bar.update(1)
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def _run_dask(todo: list[Unit], out_dir: Path, scheduler: str, bar) -> None:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise RuntimeError("--scheduler needs Dask: pip install 'scabench[dask]'") from exc
    with Client(scheduler) as client:
        futures = client.map(_run_unit, todo, pure=False)
        index = {f.key: u for f, u in zip(futures, todo, strict=True)}
        for fut in dask_completed(futures):
            _store(out_dir, index[fut.key], fut.result())
            bar.update(1)


class _NullBar:
    def update(self, n=1):
        pass

    def close(self):
        pass


def _progress(total: int, description: str, enabled: bool):
    if not enabled:
        return _NullBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=description, unit="unit", file=sys.stderr, dynamic_ncols=True)
