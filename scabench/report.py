"""``scabench run``: run the default suite and write ``reports/<name>/`` (report.md, report.html,
figures, raw tables, manifest.json).

Same seed and same versions give byte-identical tables apart from the timing columns
(:data:`TIMING_COLUMNS`) and the manifest's timestamps.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from .atomic import atomic_write_csv, atomic_write_json

__all__ = ["run_suite", "MANIFEST_KEYS", "TABLES", "TIMING_COLUMNS", "REPORT_MARKERS"]

REPO_ROOT = Path(__file__).resolve().parent.parent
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
    "performance.csv": ("kernel_ns_per_pair", "paper_ns_per_pair", "coal_ns_per_pair", "coal_over_kernel",
                        "pybullet_ns_per_pair", "drake_ns_per_pair", "distance3d_ns_per_pair"),
}
#: A folder holding any of these is a report (possibly an unfinished one) that ``force`` may replace.
REPORT_MARKERS = ("manifest.json", "report.md", "units")


def _git() -> dict:
    def run(*args):
        try:
            return subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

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
    from importlib import metadata

    out = {"python": platform.python_version()}
    for dist in ("numpy", "numba", "python-fcl", "coal", "trimesh", "hypothesis", "pandas", "mujoco", "pybullet", "drake",
                 "distance3d", "scabench"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def _machine() -> dict:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform()}


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _find_clips(quick: bool, skipped: list) -> list[str]:
    from .data import clip_path, load_clip_registry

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
    from .atomic import TEMP_SUFFIX

    stale = [p for p in out.rglob(f".*{TEMP_SUFFIX}") if p.is_file()]
    for path in stale:
        path.unlink(missing_ok=True)
    return len(stale)


def _warn(message: str) -> None:
    print(f"scabench: {message}", file=sys.stderr, flush=True)


def run_suite(out_root: str | Path = "reports", name: str = "latest", *, quick: bool = False, seed: int = 0,
              resume: bool = False, force: bool = False, workers: int | None = None, progress: bool = True,
              argv: list | None = None) -> Path:
    """Run the suite and write the report folder ``out_root/name``; returns its path.

    Parameters
    ----------
    out_root : path
        Parent folder of the report.
    name : str
        Report name, a plain folder name.
    quick : bool
        The small smoke-test suite (:class:`scabench.suite.SuiteOptions`).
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

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        If ``name`` is not a plain folder name; if the report folder exists and neither ``resume`` nor
        ``force`` is given; if ``force`` would delete a non-empty folder that is not a report.
    """
    from .accuracy import summarize
    from .cases import load_families
    from .data import clip_path
    from .suite import SuiteOptions, plan_units, warm_up_kernels
    from .units import run_units

    _check_name(name)
    if workers is not None and workers < 1:
        raise ValueError(f"--workers {workers}: expected a positive number of processes")
    out = Path(out_root) / name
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
    warm_up_kernels()
    results = {}
    for section in ("accuracy", "hunt", "dance", "continuity", "perf"):
        results[section] = run_units(plan[section], out, resume=True, workers=1 if section == "perf" else workers,
                                     progress=progress, description=section, failures=failures)
    for failure in failures:
        _warn(f"unit {failure.kind}/{failure.key} failed and is left out of the report: {failure.error}")
    tables = {k: (pd.concat(v.values(), ignore_index=True) if v else pd.DataFrame()) for k, v in results.items()}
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
    manifest = {
        "versions": _versions(),
        "machine": _machine(),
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
    from .report_render import render_report

    render_report(out, manifest, accuracy, summary, tables["hunt"], dance, tables["perf"], clips, continuity)
    atomic_write_json(out / "manifest.json", manifest)
    return out
