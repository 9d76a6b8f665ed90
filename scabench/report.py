"""``scabench run``: run the default suite and write ``reports/<name>/`` (report.md, report.html,
figures, raw tables, manifest.json).

Same seed and same versions give byte-identical tables apart from the timing columns
(``time_s``, ``runtime_s``, the performance table) and the manifest's timestamps.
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

__all__ = ["run_suite", "MANIFEST_KEYS"]

REPO_ROOT = Path(__file__).resolve().parent.parent
MANIFEST_KEYS = ("versions", "machine", "git", "seed", "options", "case_files", "clips", "command", "started",
                 "finished", "skipped", "unit_failures")


def _git() -> dict:
    def run(*args):
        try:
            return subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    commit = run("rev-parse", "HEAD")
    dirty = bool(run("status", "--porcelain", "--untracked-files=no"))
    return {"commit": commit or None, "dirty": dirty}


def _versions() -> dict:
    from importlib import metadata

    out = {"python": platform.python_version()}
    for dist in ("numpy", "numba", "python-fcl", "coal", "trimesh", "hypothesis", "pandas", "mujoco", "scabench"):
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


def run_suite(out_root: str | Path = "reports", name: str = "latest", *, quick: bool = False, seed: int = 0,
              resume: bool = False, force: bool = False, workers: int | None = None, progress: bool = True,
              argv: list | None = None) -> Path:
    """Run the suite and write the report folder; returns its path.

    Raises
    ------
    ValueError
        If the report folder exists and neither ``resume`` nor ``force`` is given.
    """
    from .accuracy import summarize
    from .cases import load_families
    from .data import clip_path
    from .suite import SuiteOptions, plan_units
    from .units import run_units

    out = Path(out_root) / name
    if out.exists() and any(out.iterdir()):
        if force:
            shutil.rmtree(out)
        elif not resume:
            raise ValueError(f"{out}: a report of this name exists; pass --resume to continue it or --force to "
                             "replace it")
    out.mkdir(parents=True, exist_ok=True)
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    options = SuiteOptions(quick=quick, seed=seed)
    skipped: list = []
    failures: list = []
    families = load_families()
    clips = _find_clips(quick, skipped)
    plan = plan_units(options, out, families, clips, skipped)
    results = {}
    for section in ("accuracy", "hunt", "dance", "perf"):
        results[section] = run_units(plan[section], out, resume=True, workers=1 if section == "perf" else workers,
                                     progress=progress, description=section, failures=failures)
    tables = {k: (pd.concat(v.values(), ignore_index=True) if v else pd.DataFrame()) for k, v in results.items()}
    accuracy = tables["accuracy"]
    summary = summarize(accuracy) if len(accuracy) else pd.DataFrame()
    atomic_write_csv(out / "accuracy.csv", accuracy)
    atomic_write_csv(out / "accuracy_summary.csv", summary)
    atomic_write_csv(out / "hunt.csv", tables["hunt"])
    dance = tables["dance"].sort_values(["clip", "collision_model", "variant"]).reset_index(drop=True) \
        if len(tables["dance"]) else tables["dance"]
    atomic_write_csv(out / "dance_metrics.csv", dance)
    atomic_write_csv(out / "performance.csv", tables["perf"])
    manifest = {
        "versions": _versions(),
        "machine": _machine(),
        "git": _git(),
        "seed": seed,
        "options": options.as_dict(),
        "case_files": {str(f.path.relative_to(REPO_ROOT)) if f.path.is_relative_to(REPO_ROOT) else str(f.path):
                       {"sha256": _sha256(f.path), "content_hash": f.content_hash} for f in families},
        "clips": {c: _sha256(clip_path(c)) for c in clips},
        "command": argv if argv is not None else sys.argv,
        "started": started,
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "skipped": skipped,
        "unit_failures": [vars(f) for f in failures],
    }
    from .report_render import render_report

    render_report(out, manifest, accuracy, summary, tables["hunt"], dance, tables["perf"], clips)
    atomic_write_json(out / "manifest.json", manifest)
    return out
