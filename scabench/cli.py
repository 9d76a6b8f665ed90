"""The ``scabench`` command line.

Subcommands: ``accuracy`` (backends vs the exact reference), ``hunt`` (search for the worst
disagreement), ``properties`` (property conformance of a backend), ``dance`` (the case study),
``run`` (the whole default suite and its report) and ``backends`` (what is installed).
Bad input ends with a one-line message naming the file and field, exit status 2.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import signal
import sys
import threading
from pathlib import Path

from scabench.motion.data import ClipNotFoundError
from scabench.verify.defaults import ACCURACY_PEERS

__all__ = ["main", "build_parser"]



def _int_at_least(minimum: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {value}")
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


_POSITIVE_INT = _int_at_least(1)
_NON_NEGATIVE_INT = _int_at_least(0)


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _positive_float(text: str) -> float:
    value = _finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _angle_deg(text: str) -> float:
    value = _finite_float(text)
    if not 0 < value <= 90:
        raise argparse.ArgumentTypeError(f"expected an angle in degrees in (0, 90], got {text!r}")
    return value


def _add_accuracy(sub):
    p = sub.add_parser(
        "accuracy",
        help="compare backends with the exact reference on the case families",
        description="Evaluate every backend on every case of the chosen families and write a tidy table "
        "(accuracy.csv: one row per case x backend) and a summary per pair type x backend x distance "
        "category (accuracy_summary.csv / .json).",
    )
    p.add_argument("--cases", nargs="+", metavar="TOML", help="case family files (default: the shipped families, the "
                   "shipped regression cases and those saved by hunt / properties in the user data folder)")
    p.add_argument("--backends", nargs="+", metavar="NAME",
                   help="backend names, e.g. coal fcl-hull@fine package.module:factory (default: all built-in peers)")
    p.add_argument("--out", default="reports/accuracy", help="output folder (default: %(default)s)")
    p.add_argument("--seed", type=_NON_NEGATIVE_INT, default=None, help="override the families' generator seeds")
    p.add_argument("--per-category", type=_NON_NEGATIVE_INT, default=None, help="generated pairs per distance category")
    p.add_argument("--quick", action="store_true", help="3 pairs per category and, of the default backends, the "
                   "medium tessellation only (measured on 2 cores: 15-20 s once the kernels are compiled; a first "
                   "run compiles them first, shown as a progress step, about 1.5 min)")
    _add_call_limits(p)
    _add_execution(p)
    p.set_defaults(func=_cmd_accuracy)


def _add_execution(p):
    p.add_argument("--workers", type=_POSITIVE_INT, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run the work units on a Dask distributed scheduler")
    p.add_argument("--no-resume", action="store_true", help="recompute units already finished in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _cmd_accuracy(args) -> int:
    import pandas as pd

    from scabench.atomic import atomic_write_csv, atomic_write_json
    from scabench.runs.units import run_units
    from scabench.runs.warm_up import groups_for
    from scabench.verify.accuracy import accuracy_units, summarize
    from scabench.verify.cases import load_families
    from scabench.verify.watchdog import check_call_timeout

    check_call_timeout(args.call_timeout, "--call-timeout")
    check_call_timeout(args.warm_up_timeout, "--warm-up-timeout")
    _check_writable(Path(args.out))
    families = load_families([Path(p) for p in args.cases] if args.cases else None)
    if not families:
        raise ValueError("no case families to evaluate: the shipped cases/families folder is empty or missing "
                         "(reinstall scabench) and --cases names none")
    backends = list(args.backends or ACCURACY_PEERS)
    if args.quick and not args.backends:  # backends named on the command line are kept
        from scabench.backends import at_default_level

        backends = at_default_level(backends)
    per_category = args.per_category if args.per_category is not None else (3 if args.quick else None)
    backends = ["reference"] + [b for b in backends if b != "reference"]
    if not args.backends:  # a default peer whose library is not installed is skipped and listed
        backends = _installed(backends)
    _check_backends(backends)
    units = []
    for fam in families:
        units += accuracy_units([fam], backends, fam.per_category if per_category is None else per_category, args.seed,
                                args.call_timeout, args.warm_up_timeout)
    if not units:
        raise ValueError(f"the selection has no cases: {len(families)} famil{'y' if len(families) == 1 else 'ies'} "
                         "with no special cases and --per-category 0")
    out = Path(args.out)
    failures: list = []
    _compile(groups_for([f.pair for f in families], paper="paper" in backends), args)
    frames = run_units(units, out, resume=not args.no_resume, workers=args.workers, scheduler=args.scheduler,
                       progress=not args.no_progress, description="accuracy", failures=failures)
    for failure in failures:  # e.g. a built-in library that crashed its worker process
        print(f"scabench: unit {failure.key} failed and is left out: {failure.error}", file=sys.stderr)
    if not frames:
        print("scabench: error: no accuracy unit finished", file=sys.stderr)
        return 1
    rows = pd.concat(frames.values(), ignore_index=True)
    summary = summarize(rows)
    atomic_write_csv(out / "accuracy.csv", rows)
    atomic_write_csv(out / "accuracy_summary.csv", summary)
    atomic_write_json(out / "accuracy_summary.json", {
        "case_sets": {f.name: {"path": str(f.path), "content_hash": f.content_hash} for f in families},
        "summary": summary.to_dict(orient="records"),
    })
    print(_format_summary(summary))
    print(f"\nwrote {out / 'accuracy.csv'} ({len(rows)} rows) and {out / 'accuracy_summary.csv'}")
    return 1 if failures else 0


def _compile(groups, args) -> None:
    """Compile the kernels a command needs before its work starts (a progress step on a cold cache)."""
    from scabench.runs.warm_up import compile_kernels

    compile_kernels(groups, progress=not args.no_progress)


def _format_summary(summary) -> str:
    table = summary.groupby(["pair", "backend"]).agg(
        n=("n", "sum"), n_ok=("n_ok", "sum"), max_abs_error=("max_abs_error", "max"),
        sign_disagreements=("sign_disagreements", "sum"), median_time_us=("median_time_s", "median"))
    table["median_time_us"] *= 1e6
    return table.to_string(float_format=lambda v: f"{v:.3g}")


def _installed(names) -> list:
    """The names whose libraries are installed; the others are listed on stderr."""
    from scabench.backends import BackendUnavailable, get_backend

    kept = []
    for name in names:
        try:
            get_backend(name)
            kept.append(name)
        except BackendUnavailable as exc:
            print(f"scabench: skipped {name}: {exc.reason}", file=sys.stderr)
    return kept


def _check_backends(names, flag: str = "--backends") -> None:
    from scabench.backends import BackendUnavailable, get_backend

    for name in names:
        try:
            get_backend(name)
        except (BackendUnavailable, ValueError) as exc:
            raise ValueError(f"{flag} {name}: {exc}") from None


def _add_hunt(sub):
    p = sub.add_parser(
        "hunt",
        help="search for a backend's worst disagreement with the exact reference",
        description="Hypothesis search (targeting |error|, then shrinking) for the pair on which BACKEND "
        "disagrees most with the exact reference. The minimal counterexample is saved in the user data folder "
        "(found/, with the backend, the error and the library version) and replayed by `scabench accuracy`.",
    )
    p.add_argument("--backend", required=True, help="backend name or package.module:factory")
    p.add_argument("--pair", nargs="+", metavar="KIND-KIND",
                   help="pair types, e.g. capsule-elliptical_capsule (default: every pair the backend supports)")
    p.add_argument("--budget", type=_POSITIVE_INT, default=200, help="examples per pair type (default: %(default)s)")
    p.add_argument("--seed", type=_NON_NEGATIVE_INT, default=0, help="hypothesis seed (default: %(default)s)")
    p.add_argument("--found-dir", default=None, help=f"where counterexamples go (default: {_found_default()})")
    p.add_argument("--no-save", action="store_true", help="do not write counterexamples")
    _add_time_limits(p, per_run="--time-limit", per_run_help="wall-clock budget of each pair type's hunt, search "
                     "and shrink (default: %(default)s s); a hunt stopped by it says so (time_limited)")
    p.set_defaults(func=_cmd_hunt)


def _found_default() -> str:
    from scabench.resources import DATA_DIR_ENV_VAR, found_dir

    return f"{found_dir()}; ${DATA_DIR_ENV_VAR}/found if set"


def _add_call_limits(p, what="a backend query"):
    from scabench.verify.defaults import DEFAULT_CALL_TIMEOUT_S, WARM_UP_TIMEOUT_S

    p.add_argument("--call-timeout", type=_positive_float, default=DEFAULT_CALL_TIMEOUT_S, metavar="SECONDS",
                   help=f"{what} still running after this long is abandoned and recorded as a "
                   "'timeout' finding; queries run in a watched worker process (default: %(default)s)")
    p.add_argument("--warm-up-timeout", type=_positive_float, default=WARM_UP_TIMEOUT_S, metavar="SECONDS",
                   help="the same for the first (warm-up) queries of each pair type (default: %(default)s)")


def _add_time_limits(p, per_run=None, per_run_help=""):
    from scabench.verify.defaults import DEFAULT_TIME_LIMIT_S

    _add_call_limits(p)
    p.add_argument("--in-process", action="store_true",
                   help="query the backend in this process: faster, but a query that never returns hangs the run")
    if per_run:
        p.add_argument(per_run, type=_positive_float, default=DEFAULT_TIME_LIMIT_S, metavar="SECONDS", help=per_run_help)


def _parse_pairs(values):
    import reference_impl as ri

    if not values:
        return list(ri.PAIR_KINDS)
    known = {f"{a}-{b}": (a, b) for a, b in ri.PAIR_KINDS} | {f"{b}-{a}": (b, a) for a, b in ri.PAIR_KINDS}
    out = []
    for v in values:
        if v not in known:
            raise ValueError(f"--pair {v}: expected one of {', '.join(sorted(known))}")
        out.append(known[v])
    return out


def _cmd_hunt(args) -> int:
    import pandas as pd
    from tqdm import tqdm

    from scabench.backends import get_backend
    from scabench.verify.hunt import hunt_pair

    _check_backends([args.backend], "--backend")
    backend = get_backend(args.backend)
    pairs = [p for p in _parse_pairs(args.pair) if backend.supports(*p)]
    rows = []
    for pair in tqdm(pairs, desc=f"hunt {backend.name}", unit="pair", file=sys.stderr):
        result = hunt_pair(args.backend, pair, budget=args.budget, seed=args.seed, save=not args.no_save,
                           found_dir=args.found_dir, isolate=not args.in_process, call_timeout_s=args.call_timeout,
                           time_limit_s=args.time_limit, warm_up_timeout_s=args.warm_up_timeout)
        rows.append(result.row())
    table = pd.DataFrame(rows)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    return 0


def _wrap(text: str) -> str:
    import textwrap

    return textwrap.fill(text, width=100)


def _add_properties(sub):
    from scabench.verify.defaults import DEFAULT_BUDGET, PROPERTIES

    p = sub.add_parser(
        "properties",
        help="check the properties every signed distance satisfies (symmetry, sign, ...) on a backend",
        description=_wrap(
            "Property conformance of BACKEND through the backend protocol: for every pair type it supports, a "
            f"hypothesis search (targeting the violation, then shrinking) checks {', '.join(PROPERTIES)}. Prints a "
            "table property x pair type (status; how many checked examples violated the property; the largest "
            "violation and its tolerance; the minimal counterexample) and writes it to OUT/properties.csv and "
            "properties.json. Each failing property's minimal counterexample is saved in the user data folder, where "
            "`scabench accuracy` replays it. Exit status 1 if a property fails, errors or hangs."),
        epilog="examples:\n  scabench properties --backend coal --budget 50\n"
        "  scabench properties --backend examples.naive_backend:make_backend --pair capsule-ellipsoid\n\n"
        + _wrap("Tolerances are relative to max(1 m, shape size): 1e-9 (distances) and 1e-6 (directions) for the "
                "exact backends (reference, paper), 1e-5 and 1e-3 for every other one; --rtol / --witness-rtol "
                "override them."),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--backend", required=True, help="backend name (e.g. fcl, coal-hull@fine) or package.module:factory")
    p.add_argument("--pair", nargs="+", metavar="KIND-KIND",
                   help="pair types, e.g. capsule-ellipsoid (default: all ten; unsupported ones are listed as such)")
    p.add_argument("--property", nargs="+", dest="properties", metavar="NAME", choices=PROPERTIES,
                   help=f"some of {', '.join(PROPERTIES)} (default: all)")
    p.add_argument("--budget", type=_POSITIVE_INT, default=DEFAULT_BUDGET,
                   help="hypothesis examples per property and pair type (default: %(default)s)")
    p.add_argument("--seed", type=_NON_NEGATIVE_INT, default=0, help="hypothesis seed (default: %(default)s)")
    p.add_argument("--rtol", type=_positive_float, default=None, help="relative tolerance of distances")
    p.add_argument("--witness-rtol", type=_positive_float, default=None, help="relative tolerance of directions")
    p.add_argument("--out", default=None, help="output folder (default: reports/properties/BACKEND)")
    p.add_argument("--found-dir", default=None, help=f"where counterexamples go (default: {_found_default()})")
    p.add_argument("--no-save", action="store_true", help="do not write counterexamples")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_time_limits(p)
    p.set_defaults(func=_cmd_properties)


def _cmd_properties(args) -> int:
    from scabench.atomic import atomic_write_csv, atomic_write_json
    from scabench.verify.properties import conformance_summary, run_properties

    _check_backends([args.backend], "--backend")
    safe = "".join(ch if ch.isalnum() or ch in "-_@." else "_" for ch in args.backend)
    out = Path(args.out) if args.out else Path("reports") / "properties" / safe
    _check_writable(out)
    table = run_properties(args.backend, budget=args.budget, seed=args.seed,
                           pairs=[f"{a}-{b}" for a, b in _parse_pairs(args.pair)], found_dir=args.found_dir,
                           properties=args.properties, rtol=args.rtol, witness_rtol=args.witness_rtol,
                           save=not args.no_save, isolate=not args.in_process, call_timeout_s=args.call_timeout,
                           warm_up_timeout_s=args.warm_up_timeout, progress=not args.no_progress)
    atomic_write_csv(out / "properties.csv", table)
    summary = conformance_summary(table)
    atomic_write_json(out / "properties.json", {"backend": args.backend, "budget": args.budget, "seed": args.seed,
                                                "summary": summary, "rows": table.to_dict(orient="records")})
    shown = table[["property", "pair", "status", "violations", "checked", "max_violation", "tolerance", "component",
                   "counterexample"]].copy()
    shown["counterexample"] = shown["counterexample"].map(lambda p: Path(p).name if p else "")
    print(shown.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    print(f"\n{summary['passed']} passed, {summary['failed']} failed, {summary['not_judged']} not judged "
          f"(unsupported / no data); wrote {out / 'properties.csv'}")
    return 1 if summary["failed"] else 0


def _add_dance(sub):
    from scabench.motion.readings import READINGS, VARIANTS

    readings = "; ".join(f"{r.name}: {r.rests_on}" for r in READINGS.values())
    p = sub.add_parser(
        "dance",
        help="replay a mocap clip on the humanoid with and without the paper's avoidance",
        description="Retarget a clip onto the Table II humanoid, correct every frame with each variant "
        f"({', '.join(VARIANTS)}), and write per-frame time series (joint angles, exact pair distances) and "
        "metrics.json (penetration, jerk, discontinuities, tracking; per scope: arms_torso, the paper's, and "
        "whole_body) under OUT/<clip>/<model>/. The CMU credit is kept in every output. The variants are "
        f"readings of the paper: {readings}.",
    )
    p.add_argument("--clip", required=True, help="shipped clip name (e.g. cmu_94_01_indian_dance) or a BVH path")
    p.add_argument("--skeleton-map", metavar="MAP.toml",
                   help="skeleton map of the clip's joints (default: the clip's registered map, or the shipped map "
                        "whose joints the clip has). Only `unit_m`, `up` and [landmarks] are required: without "
                        "[frames], `forward` and `left`, the pelvis and chest frames and the facing come from the "
                        "hip, spine and shoulder lines; see cases/skeleton_maps/")
    p.add_argument("--model", choices=("exact", "paper"), default="exact",
                   help="collision model the avoidance reacts to (metrics always use the exact one)")
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), metavar="VARIANT",
                   help=f"some of {', '.join(VARIANTS)} (default: all)")
    p.add_argument("--theta-col-deg", type=_angle_deg, default=2.0, help="collision-avoidance angle (default: %(default)s)")
    p.add_argument("--out", default="reports/dance", help="output folder (default: %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (the first run's kernel compile)")
    _add_offline(p)
    p.set_defaults(func=_cmd_dance)


def _add_offline(p):
    p.add_argument("--offline", action="store_true",
                   help="never download a clip (same as SCABENCH_OFFLINE=1): one not found locally is an error")


def _cmd_dance(args) -> int:
    import numpy as np

    from scabench.motion.dance import DanceConfig
    from scabench.motion.dance_units import run_dance
    from scabench.motion.data import resolve_clip
    from scabench.runs.warm_up import groups_for

    _check_writable(Path(args.out))
    resolve_clip(args.clip)  # a shipped clip's checksum is verified even when its units are reused
    _compile(groups_for(dance=True, dance_paper=args.model == "paper"), args)
    metrics = run_dance(args.clip, args.model, args.variants, args.out,
                        DanceConfig(theta_col=float(np.deg2rad(args.theta_col_deg))), skeleton_map=args.skeleton_map)
    width = max(map(len, metrics["variants"]), default=0)
    for name, row in metrics["variants"].items():
        print(f"{name:{width}s}  max penetration {row['max_penetration_m'] * 100:6.2f} cm  frames in collision "
              f"{row['frames_in_collision']:5d}  jerk rms {row['jerk_rms_rad_s3']:10.4g} rad/s^3  "
              f"{row['runtime_s']:.1f} s")
    cont = metrics["continuity"]
    retarget_jumps = [j for j in cont["jumps"] if j["cause"] == "retargeting"]
    print(f"retargeting: {len(retarget_jumps)} joint steps faster than {cont['speed_bar_rad_s']:g} rad/s where the "
          f"capture is slower; {cont['mocap_fast_steps']} steps where the capture itself moves faster"
          + "".join(f"\n  frame {j['frame']}: {j['joint']} {j['step_deg']:+.1f} deg" for j in retarget_jumps[:10]))
    print(f"wrote {Path(args.out) / metrics['clip'] / args.model / 'metrics.json'}\n{metrics['credit']}")
    return 0


def _add_run(sub):
    p = sub.add_parser(
        "run",
        help="run the default suite and write a report (what `make report` runs)",
        description="Accuracy of every backend on the embedded case families, the hunter with a small budget "
        "per backend, the dance on every shipped clip x variant x collision model, and a performance summary; "
        "writes OUT/NAME/ with report.md, report.html (self-contained), figures/, the raw tables and "
        "manifest.json. Work is stored per unit: an interrupted run continues with --resume.",
    )
    p.add_argument("--out", default="reports", help="parent folder of the report (default: %(default)s)")
    p.add_argument("--name", default="latest", help="report name (default: %(default)s)")
    p.add_argument("--quick", action="store_true", help="a small smoke-test version of the suite (measured on 2 "
                   "cores: about 16 s once the kernels are compiled, about 95 s for a first run that compiles them)")
    p.add_argument("--seed", type=_NON_NEGATIVE_INT, default=0, help="seed of the hunter and the performance batches")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run of the same name")
    p.add_argument("--force", action="store_true", help="replace an existing report of the same name")
    p.add_argument("--workers", type=_POSITIVE_INT, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--benchmarks", metavar="JSON", default=None,
                   help="a pytest-benchmark JSON (`make bench-check` writes .benchmarks/check.json) whose kernel/coal "
                   "ratios the report's performance-targets section shows")
    p.add_argument("--history", metavar="JSONL", default=None,
                   help="a performance history (`make bench-record` appends to tests/benchmarks/history.jsonl) whose "
                   "kernel/coal ratios across commits the report plots")
    _add_offline(p)
    p.set_defaults(func=_cmd_run)


def _cmd_run(args) -> int:
    from scabench.report.run import REPORT_MARKERS, _check_name, _command, run_suite
    from scabench.runs.lock import LOCK_NAME, FolderLock

    _check_name(args.name)
    if not all(ch.isascii() and (ch.isalnum() or ch in "-_.") for ch in args.name):
        raise ValueError(f"--name {args.name!r}: expected letters, digits, '-', '_' and '.' only, e.g. latest")
    folder = Path(args.out) / args.name
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{folder}: exists and is not a folder")
    _check_writable(Path(args.out))
    with FolderLock(folder):
        content = [p for p in folder.iterdir() if p.name != LOCK_NAME]
        is_report = any((folder / marker).exists() for marker in REPORT_MARKERS)
        if content and not is_report and (args.force or args.resume):
            raise ValueError(f"{folder}: not a scabench report (none of {', '.join(REPORT_MARKERS)}); "
                             f"--{'force' if args.force else 'resume'} does not touch it")
        if content and not (args.force or args.resume):
            raise ValueError(f"{folder}: a report of this name exists; pass --resume to continue it or --force to "
                             "replace it")
        if args.force:
            for path in content:
                shutil.rmtree(path) if path.is_dir() and not path.is_symlink() else path.unlink()
        # the folder is vetted and holds only the lock: run_suite continues it (nothing to continue when fresh)
        out = run_suite(args.out, args.name, quick=args.quick, seed=args.seed, resume=True, force=False,
                        workers=args.workers, progress=not args.no_progress, benchmarks=args.benchmarks, history=args.history,
                        argv=_command(args.out, args.name, args.quick, args.seed, args.resume, args.force,
                                      args.workers))
    print(f"wrote {out / 'report.md'} and {out / 'report.html'}")
    return 0


def _check_writable(folder: Path) -> None:
    """A usage error, before any work, if ``folder`` (or its nearest existing parent) cannot be written."""
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise ValueError(f"--out {folder}: {probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ValueError(f"--out {folder}: {probe} is not writable")


def _cmd_backends(args) -> int:
    import json

    from scabench.backends import available_backends

    statuses = available_backends()
    if args.json:
        print(json.dumps({"scabench": _versions()["scabench"],
                          "backends": [{"name": name, "available": s.available, "version": s.version,
                                        "reason": s.reason} for name, s in statuses.items()]}, indent=2))
        return 0
    for name, status in statuses.items():
        state = status.version if status.available else f"unavailable: {status.reason}"
        print(f"{name:22s} {state}")
    return 0


#: Distributions whose versions ``--version`` prints (the kernels', then the harness' and the peers').
VERSION_DISTRIBUTIONS = ("numpy", "numba", "llvmlite", "pandas", "python-fcl", "coal", "trimesh", "mujoco",
                         "hypothesis")


def _versions() -> dict[str, str]:
    """Versions of scabench, reference_impl and the key libraries (``"not installed"`` if missing)."""
    from importlib.metadata import PackageNotFoundError, version

    from scabench import __version__

    out = {"scabench": __version__, "reference_impl": __version__,
           "python": ".".join(map(str, sys.version_info[:3]))}
    for dist in VERSION_DISTRIBUTIONS:
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = "not installed"
    return out


class _VersionAction(argparse.Action):
    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="print the versions of scabench, reference_impl and the key libraries, and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        print("\n".join(f"{name} {v}" for name, v in _versions().items()))
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="scabench",
        description="Benchmark and verification suite for humanoid self-collision models "
        "(circular and elliptical capsules, Dube & Tapson).",
    )
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    _add_accuracy(sub)
    _add_hunt(sub)
    _add_properties(sub)
    _add_dance(sub)
    _add_run(sub)
    p = sub.add_parser("backends", help="list the backends and whether their libraries are installed")
    p.add_argument("--json", action="store_true", help="as JSON: name, available, version, reason of each")
    p.set_defaults(func=_cmd_backends)
    return parser


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every ``finally`` runs (workers stopped, locks and
    temporary folders removed)."""


def _on_sigterm(signum, frame):
    raise _Terminated


HYPOTHESIS_ENV_VAR = "HYPOTHESIS_STORAGE_DIRECTORY"


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from scabench.motion.data import OFFLINE_ENV_VAR

    offline_before = os.environ.get(OFFLINE_ENV_VAR)
    if getattr(args, "offline", False):
        os.environ[OFFLINE_ENV_VAR] = "1"
    # hypothesis keeps its files (e.g. .hypothesis/constants) in the working folder unless told otherwise
    hypothesis_before = os.environ.get(HYPOTHESIS_ENV_VAR)
    if not hypothesis_before:
        from scabench.resources import hypothesis_dir

        os.environ[HYPOTHESIS_ENV_VAR] = str(hypothesis_dir())
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if threading.current_thread() is threading.main_thread() \
        else None
    try:
        return int(args.func(args) or 0)
    except (ValueError, ClipNotFoundError) as exc:
        print(f"scabench: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file or folder that cannot be read or written
        print(f"scabench: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print("scabench: error: out of memory (an input file that declares more data than it can hold?)",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("scabench: interrupted; finished units are kept, rerun the same command to resume", file=sys.stderr)
        return 130
    except _Terminated:
        print("scabench: terminated; finished units are kept, rerun the same command to resume", file=sys.stderr)
        return 143
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        for var, before in ((OFFLINE_ENV_VAR, offline_before), (HYPOTHESIS_ENV_VAR, hypothesis_before)):
            if before is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = before


if __name__ == "__main__":
    sys.exit(main())
