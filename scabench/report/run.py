"""``scabench run``: run the default suite and write ``reports/<name>/`` (report.md, report.html,
figures, raw tables, manifest.json).

Same seed and same versions give byte-identical tables apart from the timing columns
(:data:`TIMING_COLUMNS`) and the manifest's timestamps.
"""

from __future__ import annotations

import hashlib
import platform
import shutil
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import pandas as pd

from scabench.atomic import TEMP_SUFFIX, atomic_write_csv, atomic_write_json
from scabench.motion.data import clip_path, load_clip_registry
from scabench.perf.timing import perf_columns
from scabench.report.plan import SuiteOptions, plan_units
from scabench.report.render import render_report
from scabench.resources import checkout_root
from scabench.runs.machine import describe_machine
from scabench.runs.units import run_units
from scabench.runs.warm_up import warm_up_kernels
from scabench.verify.accuracy import summarize
from scabench.verify.cases import load_families

__all__ = ["run_suite", "MANIFEST_KEYS", "TABLES", "TIMING_COLUMNS", "REPORT_MARKERS"]

REPO_ROOT = Path(__file__).resolve().parents[2]
MANIFEST_KEYS = ("versions", "machine", "git", "sources", "seed", "seeds", "options", "case_files", "clips",
                 "command", "started", "finished", "skipped", "unit_failures")
#: The code whose hash the manifest records (the git commit alone does not say what a dirty tree ran).
SOURCE_PACKAGES = ("reference_impl", "scabench")
#: The raw tables of a report folder.
TABLES = ("accuracy.csv", "accuracy_summary.csv", "hunt.csv", "dance_metrics.csv", "retarget_continuity.csv",
          "performance.csv")
#: Per table, the columns that are measured times (or ratios of times); everything else is
#: reproducible byte for byte from the seed and the versions.
TIMING_COLUMNS = {
    "accuracy.csv": ("time_s",),
    "accuracy_summary.csv": ("median_time_s", "iqr_time_s"),
    "hunt.csv": ("elapsed_s",),
    "dance_metrics.csv": ("runtime_s",),
    "retarget_continuity.csv": (),
    "performance.csv": perf_columns(),
}
#: A folder holding any of these is a report (possibly an unfinished one) that ``force`` may replace.
REPORT_MARKERS = ("manifest.json", "report.md", "units")


def _git() -> dict:
    def run(*args):
        try:
            return subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    if checkout_root() is None:  # an installed package: a git repository around it would be someone else's
        return {"commit": None, "dirty": False}
    commit = run("rev-parse", "HEAD")
    dirty = bool(run("status", "--porcelain", "--untracked-files=no"))
    return {"commit": commit or None, "dirty": dirty}


def _sources() -> dict:
    """sha256 over the Python sources of :data:`SOURCE_PACKAGES` (relative paths and contents)."""
    digest = hashlib.sha256()
    files = sorted(p for pkg in SOURCE_PACKAGES for p in (REPO_ROOT / pkg).rglob("*.py")
                   if "__pycache__" not in p.parts)
    for path in files:
        digest.update(path.relative_to(REPO_ROOT).as_posix().encode() + b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return {"sha256": digest.hexdigest(), "files": len(files), "packages": list(SOURCE_PACKAGES)}


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for dist in ("numpy", "numba", "python-fcl", "coal", "trimesh", "hypothesis", "pandas", "mujoco", "pybullet", "drake",
                 "distance3d", "scabench"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _find_clips(quick: bool, skipped: list) -> list[str]:
    names = list(load_clip_registry())
    if quick:
        names = [n for n in names if "131_01" in n] or names[:1]
    found = []
    for name in names:
        try:
            clip_path(name)
            found.append(name)
        except Exception as exc:  # missing data must not crash the report
            skipped.append({"section": "dance", "what": name, "why": str(exc)})
    return found


def _command(out_root, name, quick, seed, resume, force, workers) -> list[str]:
    """The ``scabench run`` command line equivalent to these arguments (defaults spelled out)."""
    cmd = ["scabench", "run", "--out", str(out_root), "--name", name, "--seed", str(seed)]
    cmd += [flag for flag, on in (("--quick", quick), ("--resume", resume), ("--force", force)) if on]
    if workers is not None:
        cmd += ["--workers", str(workers)]
    return cmd


def _check_name(name: str) -> None:
    if not isinstance(name, str) or not name or name in (".", "..") or "/" in name or "\\" in name \
            or name != name.strip():
        raise ValueError(f"--name {name!r}: expected a plain folder name (no path separators), e.g. latest")


def _remove_stale_temp_files(out: Path) -> int:
    """Delete temporary files a killed run left behind (an atomic write cut short by SIGKILL)."""

    stale = [p for p in out.rglob(f".*{TEMP_SUFFIX}") if p.is_file()]
    for path in stale:
        path.unlink(missing_ok=True)
    return len(stale)


def _warn(message: str) -> None:
    print(f"scabench: {message}", file=sys.stderr, flush=True)


def _prepare_folder(out: Path, *, resume: bool, force: bool) -> Path:
    """Create the report folder, or check that it may be resumed or replaced; returns it."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: exists and is not a folder")
    if out.exists() and any(out.iterdir()):
        if force:
            if not any((out / marker).exists() for marker in REPORT_MARKERS):
                raise ValueError(f"{out}: not a scabench report (none of {', '.join(REPORT_MARKERS)}); "
                                 "--force does not delete it")
            shutil.rmtree(out)
        elif not resume:
            raise ValueError(f"{out}: a report of this name exists; pass --resume to continue it or --force to "
                             "replace it")
    out.mkdir(parents=True, exist_ok=True)
    if _remove_stale_temp_files(out):
        _warn(f"{out}: removed temporary files left by an interrupted run")
    return out


def _execute(plan: dict, out: Path, *, workers, progress: bool, failures: list) -> dict[str, pd.DataFrame]:
    """Run (or reuse) every unit of the plan, section by section; one table per section."""
    results = {}
    for section in ("accuracy", "hunt", "dance", "continuity", "perf"):
        results[section] = run_units(plan[section], out, resume=True, workers=1 if section == "perf" else workers,
                                     progress=progress, description=section, failures=failures)
    for failure in failures:
        _warn(f"unit {failure.kind}/{failure.key} failed and is left out of the report: {failure.error}")
    return {k: (pd.concat(v.values(), ignore_index=True) if v else pd.DataFrame()) for k, v in results.items()}


def _write_tables(out: Path, tables: dict) -> tuple:
    """Write the raw CSV tables of a report; returns accuracy, its summary, dance and continuity."""

    accuracy = tables["accuracy"]
    summary = summarize(accuracy) if len(accuracy) else pd.DataFrame()
    atomic_write_csv(out / "accuracy.csv", accuracy)
    atomic_write_csv(out / "accuracy_summary.csv", summary)
    atomic_write_csv(out / "hunt.csv", tables["hunt"])
    dance = tables["dance"].sort_values(["clip", "collision_model", "variant", "scope", "theta_col_deg"]) \
        .reset_index(drop=True) \
        if len(tables["dance"]) else tables["dance"]
    atomic_write_csv(out / "dance_metrics.csv", dance)
    continuity = tables["continuity"].sort_values("clip").reset_index(drop=True) if len(tables["continuity"]) \
        else tables["continuity"]
    atomic_write_csv(out / "retarget_continuity.csv", continuity)
    atomic_write_csv(out / "performance.csv", tables["perf"])
    return accuracy, summary, dance, continuity


def run_suite(out_root: str | Path = "reports", name: str = "latest", *, quick: bool = False, seed: int = 0,
              resume: bool = False, force: bool = False, workers: int | None = None, progress: bool = True,
              argv: list | None = None, benchmarks: str | Path | None = None,
              history: str | Path | None = None) -> Path:
    """Run the suite and write the report folder ``out_root/name``; returns its path.

    Parameters
    ----------
    out_root : path
        Parent folder of the report.
    name : str
        Report name, a plain folder name.
    quick : bool
        The small smoke-test suite (:class:`scabench.report.plan.SuiteOptions`).
    seed : int
        Seed of the hunter and the performance batches (the case families keep their own seeds).
    resume : bool
        Continue an existing report of this name, reusing its finished units.
    force : bool
        Delete an existing report of this name first.
    workers : int, optional
        Local worker processes (default: all cores).
    progress : bool
        Progress bars on stderr.
    argv : list of str, optional
        The command line to record in the manifest (default: the equivalent ``scabench run`` command).
    benchmarks : path, optional
        A pytest-benchmark JSON (``make bench-check`` writes ``.benchmarks/check.json``) whose kernel/coal
        ratios the report's performance-targets section shows; without it the section says how to measure.
    history : path, optional
        A performance history (:mod:`scabench.perf.history`; ``make report`` passes
        ``tests/benchmarks/history.jsonl``) whose ratios to coal across commits the report plots; without it
        the section says how to record one.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        If ``benchmarks`` or ``history`` is not a file or the history has a malformed line; if ``name`` is not
        a plain folder name; if the report folder exists and neither ``resume`` nor
        ``force`` is given; if ``force`` would delete a non-empty folder that is not a report.
    """
    _check_name(name)
    if workers is not None and workers < 1:
        raise ValueError(f"--workers {workers}: expected a positive number of processes")
    if benchmarks is not None and not Path(benchmarks).is_file():
        raise ValueError(f"--benchmarks {benchmarks}: no such file")
    if history is not None:
        from scabench.perf.history import read_history

        if not Path(history).is_file():
            raise ValueError(f"--history {history}: no such file")
        read_history(history)  # a corrupt line is a usage error before the run, not after it
    out = _prepare_folder(Path(out_root) / name, resume=resume, force=force)
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    sources = _sources()
    options = SuiteOptions(quick=quick, seed=seed)
    skipped: list = []
    failures: list = []
    families = load_families()
    clips = _find_clips(quick, skipped)
    plan = plan_units(options, out, families, clips, skipped)
    for item in skipped:
        _warn(f"skipped {item['section']} {item['what']}: {item['why']}")
    if not clips:
        _warn("no clip found: the report has no dance section (see its Skipped table)")
    warm_up_kernels(progress=progress)
    tables = _execute(plan, out, workers=workers, progress=progress, failures=failures)
    accuracy, summary, dance, continuity = _write_tables(out, tables)
    manifest = {
        "versions": _versions(),
        "machine": describe_machine(),
        "git": _git(),
        "sources": sources,
        "seed": seed,
        "seeds": {"suite": seed, "case_families": {f.name: f.seed for f in families}},
        "options": options.as_dict(),
        "case_files": {str(f.path.relative_to(REPO_ROOT)) if f.path.is_relative_to(REPO_ROOT) else str(f.path):
                       {"sha256": _sha256(f.path), "content_hash": f.content_hash} for f in families},
        "clips": {c: _sha256(clip_path(c)) for c in clips},
        "command": list(argv) if argv is not None else _command(out_root, name, quick, seed, resume, force, workers),
        "started": started,
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "skipped": skipped,
        "unit_failures": [vars(f) for f in failures],
    }
    sources["changed_during_run"] = _sources()["sha256"] != sources["sha256"]
    if sources["changed_during_run"]:
        _warn("the Python sources changed during the run; its units may mix two versions of the code")
    render_report(out, manifest, accuracy, summary, tables["hunt"], dance, tables["perf"], clips, continuity,
                  benchmarks=None if benchmarks is None else Path(benchmarks),
                  history=None if history is None else Path(history))
    atomic_write_json(out / "manifest.json", manifest)
    return out
