"""Work units: the resumable, executor-independent pieces every long run is split into.

A unit is a top-level function and its keyword arguments; it returns a pandas DataFrame. Each
finished unit is written atomically to ``<out>/units/<kind>/<key>.csv`` together with a small
``.json`` record of what it depends on (:func:`unit_dependencies`): the function and its arguments,
the sha256 of every input file it reads (those it declares in ``inputs`` and every argument naming
an existing file outside the output folder), the versions of the package and of the backend
libraries, a hash of the package's sources and model files, and a hash of the module of every user
backend (``package.module:factory``) among its arguments. A unit is reused only while all of these
are unchanged; an interrupted run resumed with the same inputs recomputes nothing finished and
duplicates no row. Reused units and their keys are listed in ``<out>/units/reused.jsonl``. Units run serially, on a local process pool
(the default) or on a Dask distributed cluster (``scheduler="tcp://..."``); the numbers are the
same whichever ran them, because each unit is deterministic apart from its timing columns.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import os
import platform
import re
import sys
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from scabench.atomic import atomic_write_csv, atomic_write_json, atomic_write_text
from scabench.runs.lifecycle import die_with_parent

__all__ = ["Unit", "UnitFailure", "run_units", "unit_paths", "unit_dependencies", "file_sha256", "user_backend_hash",
           "VERSIONED_DISTRIBUTIONS", "SOURCE_FILES"]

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
        Unique within its kind; names the unit's files.
    func : callable
        Top-level (picklable) function returning a DataFrame.
    kwargs : dict
        JSON-serialisable keyword arguments.
    inputs : tuple of str
        Files the unit reads besides those named by its arguments; their content is part of its
        fingerprint.
    """

    kind: str
    key: str
    func: Callable
    kwargs: dict = field(default_factory=dict)
    inputs: tuple = ()

    @property
    def fingerprint(self) -> str:
        """sha256 of :func:`unit_dependencies` (input files outside no particular output folder)."""
        return _digest(unit_dependencies(self))

    def run(self) -> pd.DataFrame:
        return self.func(**self.kwargs)


#: Distributions whose versions are part of every unit's fingerprint (the backend libraries among them).
VERSIONED_DISTRIBUTIONS = ("scabench", "numpy", "numba", "pandas", "hypothesis", "python-fcl", "coal", "trimesh",
                           "mujoco", "pybullet", "drake", "distance3d")
_PACKAGE_ROOT = Path(__file__).resolve().parents[2]
#: The code and model files every unit depends on (relative to the repository root; folders recursively).
SOURCE_FILES = ("scabench", "reference_impl", "cases/humanoid.toml", "cases/clips.toml", "cases/skeleton_maps")
#: The log of reused units under ``units/`` (see :func:`run_units`).
REUSED_LOG = "reused.jsonl"
_USER_BACKEND = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def file_sha256(path: str | os.PathLike) -> str:
    """Hex sha256 of a file's content, or ``"missing"`` if it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
    except OSError:
        return "missing"
    return digest.hexdigest()


def _tree_sha256(paths) -> str:
    """sha256 over the relative paths and contents of files (folders: their files, recursively)."""
    digest = hashlib.sha256()
    for root in paths:
        root = Path(root)
        files = sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                       and p.suffix not in (".pyc", ".pyo")) if root.is_dir() else [root]
        for path in files:
            digest.update(os.fspath(path).encode() + b"\0" + file_sha256(path).encode())
    return digest.hexdigest()


@functools.cache
def _environment() -> dict:
    """Versions and source hash of this process (computed once: they do not change under a run)."""
    from importlib import metadata

    versions = {"python": platform.python_version()}
    for dist in VERSIONED_DISTRIBUTIONS:
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    return {"versions": versions, "sources": _tree_sha256(_PACKAGE_ROOT / p for p in SOURCE_FILES)}


def user_backend_hash(spec: str) -> str:
    """sha256 of the sources of a user backend's top-level package (or module), without importing it.

    ``"unknown"`` if no such module is found on ``sys.path`` or in the working directory.
    """
    top = spec.partition(":")[0].split(".")[0]
    try:
        found = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        found = None
    if found is not None and found.submodule_search_locations:
        return _tree_sha256(sorted(found.submodule_search_locations))
    if found is not None and found.origin and os.path.isfile(found.origin):
        return _tree_sha256([found.origin])
    for candidate in (Path.cwd() / top, Path.cwd() / f"{top}.py"):
        if candidate.exists():
            return _tree_sha256([candidate])
    return "unknown"


def _strings(value):
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict):
        for v in value.values():
            yield from _strings(v)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _strings(v)


def _is_within(path: Path, folder: Path | None) -> bool:
    return folder is not None and path.resolve().is_relative_to(folder.resolve())


def unit_dependencies(unit: Unit, out_dir: str | os.PathLike | None = None) -> dict:
    """Everything a unit's result depends on; its sha256 is the unit's fingerprint.

    Parameters
    ----------
    unit : Unit
    out_dir : path, optional
        The run's output folder: files under it are the unit's outputs, not its inputs.

    Returns
    -------
    dict
        ``func``, ``kwargs``, ``inputs`` (path -> sha256 of the declared inputs and of every string
        argument naming an existing file outside ``out_dir``), ``user_backends`` (spec -> sha256 of its
        sources) and ``environment`` (package and library versions, sha256 of the package's sources).
    """
    out = Path(out_dir) if out_dir is not None else None
    inputs = {}
    declared = set(map(os.fspath, unit.inputs))
    for text in (*map(os.fspath, unit.inputs), *_strings(unit.kwargs)):
        path = Path(text)
        if text in declared or (len(text) < 4096 and path.is_file() and not _is_within(path, out)):
            inputs[text] = file_sha256(path)
    users = {s: user_backend_hash(s) for s in _strings(unit.kwargs) if _USER_BACKEND.match(s)}
    return {"func": f"{unit.func.__module__}.{unit.func.__qualname__}", "kwargs": unit.kwargs, "inputs": inputs,
            "user_backends": users, "environment": _environment()}


def unit_paths(out_dir: Path, unit: Unit) -> tuple[Path, Path]:
    """The CSV and the JSON record of a unit.

    The file name is the key with characters other than letters, digits and ``-_.@`` replaced by
    ``_``; a key that needed replacing also gets a short hash of itself, so two keys never share files.
    """
    safe = "".join(ch if ch.isascii() and (ch.isalnum() or ch in "-_.@") else "_" for ch in unit.key)
    if safe != unit.key or safe.startswith("."):
        safe = f"{safe}-{hashlib.sha256(unit.key.encode()).hexdigest()[:10]}"
    base = Path(out_dir) / "units" / unit.kind
    return base / f"{safe}.csv", base / f"{safe}.json"


def _is_done(out_dir: Path, unit: Unit, fingerprint: str) -> bool:
    csv, record = unit_paths(out_dir, unit)
    if not (csv.exists() and record.exists()):
        return False
    try:
        return json.loads(record.read_text()).get("fingerprint") == fingerprint
    except (OSError, json.JSONDecodeError, AttributeError):
        return False


def _store(out_dir: Path, unit: Unit, frame: pd.DataFrame, deps: dict) -> None:
    csv, record = unit_paths(out_dir, unit)
    atomic_write_csv(csv, frame)
    atomic_write_json(record, {"kind": unit.kind, "key": unit.key, "fingerprint": _digest(deps),
                               "rows": len(frame), "dependencies": deps})


def _record_reused(out_dir: Path, kinds: set, reused: list) -> None:
    """``units/reused.jsonl``: one JSON line (kind, key, fingerprint) per unit this run reused; a run
    of some kinds replaces their lines. Not a ``.json`` file: those under ``units/`` are unit records."""
    path = out_dir / "units" / REUSED_LOG
    try:
        kept = [line for line in path.read_text().splitlines() if json.loads(line).get("kind") not in kinds]
    except (OSError, ValueError, AttributeError):
        kept = []
    lines = kept + [json.dumps(r, sort_keys=True) for r in reused]
    atomic_write_text(path, "".join(f"{line}\n" for line in lines))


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
        Reuse units already stored with the same fingerprint (see :func:`unit_dependencies`); the
        reused ones are listed in ``units/reused.jsonl``.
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
    files = [unit_paths(out_dir, u)[0] for u in units]
    if len(set(files)) != len(files):
        raise ValueError("run_units: two unit keys name the same file")
    deps = {id(u): unit_dependencies(u, out_dir) for u in units}
    prints = {k: _digest(d) for k, d in deps.items()}
    done = {id(u) for u in units if resume and _is_done(out_dir, u, prints[id(u)])}
    todo = [u for u in units if id(u) not in done]
    if units:
        _record_reused(out_dir, {u.kind for u in units},
                       [{"kind": u.kind, "key": u.key, "fingerprint": prints[id(u)]} for u in units if id(u) in done])
    bar = _progress(len(units), description, progress)
    bar.update(len(units) - len(todo))
    if todo:
        if scheduler:
            _run_dask(todo, out_dir, scheduler, bar, deps)
        elif (workers or os.cpu_count() or 1) <= 1:
            for unit in todo:
                try:
                    _store(out_dir, unit, unit.run(), deps[id(unit)])
                except Exception as exc:
                    _fail(unit, exc, failures)
                bar.update(1)
        else:
            _run_pool(todo, out_dir, workers or os.cpu_count(), timeout_s, failures, bar, deps)
    bar.close()
    return {u.key: pd.read_csv(unit_paths(out_dir, u)[0]) for u in units if _is_done(out_dir, u, prints[id(u)])}


def _fail(unit: Unit, exc: BaseException, failures) -> None:
    if failures is None:
        raise exc
    failures.append(UnitFailure(unit.kind, unit.key, f"{type(exc).__name__}: {exc}"))


def _run_pool(todo, out_dir, workers, timeout_s, failures, bar, deps) -> None:
    pool = ProcessPoolExecutor(max_workers=workers, initializer=die_with_parent, initargs=(os.getpid(),))
    futures = {pool.submit(_run_unit, u): u for u in todo}
    pending = set(futures)
    finished = False
    try:
        while pending:
            done, pending = wait(pending, timeout=timeout_s, return_when=FIRST_COMPLETED)
            if not done:  # nothing finished for timeout_s: a library call that never returns
                for fut in pending:
                    _fail(futures[fut], TimeoutError(f"no unit finished for {timeout_s:g} s"), failures)
                break
            for fut in done:
                try:
                    _store(out_dir, futures[fut], fut.result(), deps[id(futures[fut])])
                except Exception as exc:
                    _fail(futures[fut], exc, failures)
                bar.update(1)
        finished = not pending
    finally:
        if not finished:  # abandoned units, an exception, Ctrl-C or SIGTERM: no worker is left running
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)


def _run_dask(todo: list[Unit], out_dir: Path, scheduler: str, bar, deps) -> None:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise RuntimeError("--scheduler needs Dask: pip install 'scabench[dask]'") from exc
    with Client(scheduler) as client:
        futures = client.map(_run_unit, todo, pure=False)
        index = {f.key: u for f, u in zip(futures, todo, strict=True)}
        for fut in dask_completed(futures):
            unit = index[fut.key]
            _store(out_dir, unit, fut.result(), deps[id(unit)])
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
