"""Performance regression check: kernel time over coal's per-call time, against a committed baseline.

Absolute times do not carry across machines; the ratio of a kernel's time to coal's per-call time
on the same pairs, measured in the same run, mostly does. ``tests/benchmarks/baseline.json`` holds
those ratios for the full and the quick runs; this module runs the benchmarks (pytest-benchmark),
compares, prints a table and fails when a ratio worsened by more than the tolerance (25%). Each
figure is a best round, and a failing benchmark is run again on its own before it counts.

Usage::

    python -m scabench.perf.benchcheck check [--quick]      # run, compare, exit 1 on a regression
    python -m scabench.perf.benchcheck baseline [--quick]   # (re)write the baseline on purpose: median of 3 runs
    python -m scabench.perf.benchcheck compare RESULTS.json # compare an existing pytest-benchmark JSON

Details (noise handling): docs/performance.md
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from scabench.atomic import atomic_write_bytes, atomic_write_json
from scabench.runs.machine import describe_machine

__all__ = ["Row", "load_results", "compare", "merge_best", "median_of_runs", "larger_ratios", "format_table", "failed", "main",
           "targets_table",
           "TARGETS",
           "DEFAULT_BASELINE", "TOLERANCE", "NOISE_FLOOR_NS", "QUICK_ENV"]

#: The committed baseline (relative to the repository root).
DEFAULT_BASELINE = Path("tests/benchmarks/baseline.json")
BENCH_DIR = "tests/benchmarks"
#: A ratio may grow by this fraction before the check fails.
TOLERANCE = 0.25
#: A regression must also cost this much more time per pair: the fastest kernels (sphere-sphere at
#: ~6 ns, memory-bound) move by 1-2 ns between runs on a shared machine, which is over 25% of them.
NOISE_FLOOR_NS = 2.0
#: Environment variable the benchmark modules read to use their quick sizes.
QUICK_ENV = "SCABENCH_BENCH_QUICK"
#: Benchmarks left out of the quick run: no coal ratio (parallel), too slow for a CI step (dance), or
#: too few pairs per round in the time a CI step has to be stable (the mixed two-ellipsoid batches,
#: whose few exhaustive searches take ~0.1-0.3 ms a pair; they are tracked by the full check; the
#: separated / penetrating splits run in the quick check too).
QUICK_DESELECT = ("not parallel and not dance and not (exact_batch and ellipsoid-ellipsoid) "
                  "and not (exact_batch and ellipsoid-elliptical_capsule) "
                  "and not (exact_batch and elliptical_capsule-elliptical_capsule)")

STATUS_FAILING = ("REGRESSED", "missing")


@dataclass(frozen=True)
class Row:
    """One line of the comparison table.

    ``status`` is one of ``ok``, ``improved`` (better than the baseline by more than the tolerance:
    consider refreshing it), ``REGRESSED``, ``missing`` (in the baseline, not in this run), ``new``
    (no baseline yet) or ``untracked`` (no coal peer, so no ratio).
    """

    name: str
    ns_per_pair: float | None
    coal_ns: float | None
    ratio: float | None
    baseline_ratio: float | None
    status: str

    @property
    def change(self) -> float | None:
        """Relative change of the ratio against the baseline (+0.30: 30% slower relative to coal)."""
        if self.ratio is None or self.baseline_ratio is None:
            return None
        return self.ratio / self.baseline_ratio - 1.0


def _finite(x) -> float | None:
    return float(x) if isinstance(x, (int, float)) and math.isfinite(x) else None


def load_results(path: str | os.PathLike) -> dict[str, dict]:
    """Per-benchmark figures of a pytest-benchmark JSON file.

    Returns
    -------
    dict
        ``name -> {"nodeid", "ns_per_pair", "coal_ns", "ratio"}``; ``ns_per_pair`` is the best
        round (``extra_info["ns_per_pair_min"]``), ``ratio`` is ``extra_info["ratio_to_coal"]``
        (``None`` where the benchmark has no coal peer).
    """
    data = json.loads(Path(path).read_text())
    if "benchmarks" not in data:
        raise ValueError(f"{path}: not a pytest-benchmark JSON file (no 'benchmarks' key)")
    out = {}
    for bench in data["benchmarks"]:
        info = bench.get("extra_info", {})
        out[bench["name"]] = {
            "nodeid": bench["fullname"],
            "ns_per_pair": _finite(info.get("ns_per_pair_min", info.get("ns_per_pair"))),
            "coal_ns": _finite(info.get("coal_ns_per_call")),
            "ratio": _finite(info.get("ratio_to_coal")),
        }
    return out


def merge_best(first: dict[str, dict], retry: dict[str, dict]) -> dict[str, dict]:
    """Per benchmark, the attempt with the smaller (better) ratio of two runs."""
    merged = dict(first)
    for name, entry in retry.items():
        old = merged.get(name)
        if old is None or old["ratio"] is None or (entry["ratio"] is not None and entry["ratio"] < old["ratio"]):
            merged[name] = entry
    return merged


def merged_json(first: Path, retries: list[Path], results: dict[str, dict]) -> dict:
    """The first run's pytest-benchmark JSON with each re-run benchmark's entry taken from the attempt
    whose figures ``results`` kept (:func:`merge_best`): the figures the check judged."""
    data = json.loads(first.read_text())
    for path in retries:
        figures = load_results(path)
        kept = {b["name"]: b for b in json.loads(path.read_text())["benchmarks"]
                if figures.get(b["name"]) == results.get(b["name"])}
        data["benchmarks"] = [kept.get(b["name"], b) for b in data["benchmarks"]]
    return data


def compare(results: dict[str, dict], baseline: dict[str, dict], tolerance: float = TOLERANCE) -> list[Row]:
    """Compare the ratios of a run with the baseline's.

    Parameters
    ----------
    results : dict
        ``name -> {"ns_per_pair", "coal_ns", "ratio"}`` (see :func:`load_results`).
    baseline : dict
        ``name -> {"ratio", ...}``: one section of the baseline file.
    tolerance : float
        A ratio above ``baseline * (1 + tolerance)`` is a regression, unless the extra time is under
        :data:`NOISE_FLOOR_NS` per pair (the limit is raised by ``NOISE_FLOOR_NS / coal_ns``).

    Returns
    -------
    list of Row
        The run's benchmarks in name order, then the baseline's benchmarks this run lacks.
    """
    if not tolerance >= 0.0:
        raise ValueError(f"compare: tolerance must be >= 0, got {tolerance}")
    rows = []
    for name in sorted(results):
        entry = results[name]
        base = _finite((baseline.get(name) or {}).get("ratio"))
        ratio = entry.get("ratio")
        if ratio is None:
            status = "untracked"
        elif base is None:
            status = "new"
        elif ratio > base * (1.0 + tolerance) + _floor(entry.get("coal_ns")):
            status = "REGRESSED"
        elif ratio < base / (1.0 + tolerance):
            status = "improved"
        else:
            status = "ok"
        rows.append(Row(name, entry.get("ns_per_pair"), entry.get("coal_ns"), ratio, base, status))
    for name in sorted(set(baseline) - set(results)):
        rows.append(Row(name, None, None, None, _finite(baseline[name].get("ratio")), "missing"))
    return rows


def _floor(coal_ns) -> float:
    coal = _finite(coal_ns)
    return NOISE_FLOOR_NS / coal if coal is not None and coal > 0.0 else 0.0


def failed(rows: list[Row]) -> list[Row]:
    """The rows that fail the check (regressed, or tracked in the baseline but not run)."""
    return [r for r in rows if r.status in STATUS_FAILING]


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def format_table(rows: list[Row], tolerance: float = TOLERANCE) -> str:
    """A plain-text table: kernel, ns/pair, coal ns, ratio, baseline ratio, change, status."""
    head = ("kernel", "ns/pair", "coal ns", "ratio", "baseline", "change", "status")
    body = [(r.name, _fmt(r.ns_per_pair, ".1f"), _fmt(r.coal_ns, ".0f"), _fmt(r.ratio, ".4f"),
             _fmt(r.baseline_ratio, ".4f"), "-" if r.change is None else f"{r.change:+.0%}", r.status)
            for r in rows]
    widths = [max(len(line[i]) for line in [head, *body]) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(line, widths, strict=True)))
             for line in [head, *body]]
    lines.insert(1, "-" * len(lines[0]))
    bad = failed(rows)
    lines.append("")
    lines.append(f"{len(rows)} benchmarks, {sum(r.ratio is not None for r in rows)} with a coal ratio; "
                 f"fails when a ratio (kernel / coal per call, best rounds) grows by more than {tolerance:.0%}: "
                 + (f"FAILED ({len(bad)}: {', '.join(r.name for r in bad)})" if bad else "passed"))
    return "\n".join(lines)


# -- the performance-target table (for the report) ----------------------------------------------------

#: The performance targets: (row, benchmark name, target, unit, extra_info key of the
#: best round in that unit). ``ns`` rows are per pair; the dance is seconds, the posture us.
TARGETS = (
    ("capsule-capsule, exact", "test_exact_batch[capsule-capsule]", 20.0, "ns/pair", "ns_per_pair_min"),
    ("sphere-capsule, exact", "test_exact_batch[sphere-capsule]", 15.0, "ns/pair", "ns_per_pair_min"),
    ("sphere-sphere, exact", "test_exact_batch[sphere-sphere]", 15.0, "ns/pair", "ns_per_pair_min"),
    ("ellipsoid-capsule, exact", "test_exact_batch[capsule-ellipsoid]", 300.0, "ns/pair", "ns_per_pair_min"),
    ("elliptical capsule-capsule, exact, separated", "test_exact_split[capsule-elliptical_capsule-separated]",
     300.0, "ns/pair", "ns_per_pair_min"),
    ("elliptical capsule-capsule, exact, penetrating", "test_exact_split[capsule-elliptical_capsule-penetrating]",
     1000.0, "ns/pair", "ns_per_pair_min"),
    ("ellipsoid-ellipsoid, exact, separated", "test_exact_two_split[ellipsoid-ellipsoid-separated]", 3000.0,
     "ns/pair", "ns_per_pair_min"),
    ("ellipsoid-ellipsoid, exact, penetrating", "test_exact_two_split[ellipsoid-ellipsoid-penetrating]", 3000.0,
     "ns/pair", "ns_per_pair_min"),
    ("ellipsoid-elliptical capsule, exact, separated", "test_exact_two_split[ellipsoid-elliptical_capsule-separated]",
     4000.0, "ns/pair", "ns_per_pair_min"),
    ("ellipsoid-elliptical capsule, exact, penetrating",
     "test_exact_two_split[ellipsoid-elliptical_capsule-penetrating]", 4000.0, "ns/pair", "ns_per_pair_min"),
    ("elliptical capsule pair, exact, separated",
     "test_exact_two_split[elliptical_capsule-elliptical_capsule-separated]", 5000.0, "ns/pair", "ns_per_pair_min"),
    ("elliptical capsule pair, exact, penetrating",
     "test_exact_two_split[elliptical_capsule-elliptical_capsule-penetrating]", 5000.0, "ns/pair", "ns_per_pair_min"),
    ("paper variant, elliptical capsule-capsule", "test_paper_batch[capsule-elliptical_capsule]", 150.0, "ns/pair",
     "ns_per_pair_min"),
    ("full dance, 3602 frames, exact model, variant avoid", "test_dance_full_clip[avoid]", 2.0, "s",
     "seconds_min"),
    ("full dance, 3602 frames, exact model, variant avoid+join", "test_dance_full_clip[avoid+join]", 2.0, "s",
     "seconds_min"),
    ("full dance, 3602 frames, exact model, variant iterate+smooth_join", "test_dance_full_clip[iterate+smooth_join]", 2.0, "s",
     "seconds_min"),
    ("all collision pairs of one posture, one call", "test_posture_one_call", 20.0, "us", "us_per_posture_min"),
    ("capsule-capsule, public call with out=, over its kernel", "test_public_capsule_call[out]", 1.3, "x kernel",
     "ratio_to_kernel"),
)


def targets_table(path: str | os.PathLike):
    """The performance-target table filled from a pytest-benchmark JSON file (best rounds).

    Returns
    -------
    pandas.DataFrame
        One row per target: ``kernel``, ``target``, ``measured``, ``unit``, ``met``,
        ``coal_ns_per_call`` (coal on the same pairs in the same run), ``ratio_to_coal``
        (kernel / coal per call; for the posture per posture, for the dance per pair-frame) and
        ``benchmark``. Targets the file lacks are left out.
    """
    import pandas as pd

    data = json.loads(Path(path).read_text())
    by_name = {b["name"]: b.get("extra_info", {}) for b in data.get("benchmarks", [])}
    rows = []
    for label, name, target, unit, key in TARGETS:
        info = by_name.get(name)
        if info is None or _finite(info.get(key)) is None:
            continue
        measured = info[key]
        rows.append({"kernel": label, "target": f"<= {target:g} {unit}", "measured": measured, "unit": unit,
                     "met": bool(measured <= target), "coal_ns_per_call": _finite(info.get("coal_ns_per_call")),
                     "ratio_to_coal": _finite(info.get("ratio_to_coal")), "benchmark": name})
    return pd.DataFrame(rows)


# -- running the benchmarks -------------------------------------------------------------------------


def run_benchmarks(json_path: Path, quick: bool, targets: list[str] | None = None, select: str | None = None) -> int:
    """Run pytest-benchmark on ``targets`` (default: the benchmark folder), writing ``json_path``."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--benchmark-enable",
           "--benchmark-disable-gc", f"--benchmark-json={json_path}", *(targets or [BENCH_DIR])]
    if quick:
        # a selection narrows the quick run, never widens it: a quick baseline must hold only what the
        # quick check runs (else its entries are reported missing)
        select = QUICK_DESELECT if select is None else f"({select}) and ({QUICK_DESELECT})"
    if select and not targets:
        cmd += ["-k", select]
    env = dict(os.environ)
    if quick:
        env[QUICK_ENV] = "1"
    else:
        env.pop(QUICK_ENV, None)
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.stderr.write(proc.stdout[-6000:] + proc.stderr[-3000:])
    return proc.returncode


def _read_baseline(path: Path, section: str) -> dict[str, dict]:
    if not path.exists():
        return {}
    data = json.loads(path.read_text())
    return data.get(section, {})


def _write_baseline(path: Path, section: str, results: dict[str, dict], cpu: str,
                    keep_larger: bool = False, partial: bool = False) -> None:
    """Write ``results`` as the baseline's ``section``; ``partial`` (a run of selected benchmarks) keeps
    the section's other entries, else the section is replaced."""
    data = json.loads(path.read_text()) if path.exists() else {}
    data["about"] = ("Ratios kernel time / coal per-call time (best rounds, same run) per benchmark, with the CPU "
                     "they were measured on; written by `make bench-baseline`, checked by `make bench-check` (see "
                     "scabench/perf/benchcheck.py).")
    new = {name: {**{k: e[k] for k in ("ratio", "ns_per_pair", "coal_ns")}, "cpu": cpu}
           for name, e in sorted(results.items()) if e["ratio"] is not None}
    if keep_larger:
        new = larger_ratios(data.get(section, {}), new)
    elif partial:
        new = dict(sorted({**data.get(section, {}), **new}.items()))
    data[section] = new
    atomic_write_json(path, data)


def larger_ratios(old: dict[str, dict], new: dict[str, dict]) -> dict[str, dict]:
    """Per benchmark, the baseline entry with the larger ratio of two (and every entry either has).

    The ratio of a kernel to coal moves between CPUs (their instruction mixes differ), so a baseline
    that the checks must pass on more than one kind of machine keeps, for each benchmark, the larger
    of the ratios measured on them; the entry names its CPU.
    """
    out = dict(old)
    for name, entry in new.items():
        before = _finite((old.get(name) or {}).get("ratio"))
        if before is None or entry["ratio"] > before:
            out[name] = entry
    return dict(sorted(out.items()))


def median_of_runs(runs: list[dict[str, dict]]) -> dict[str, dict]:
    """Per benchmark, the run with the median ratio (the baseline is one typical run, not a lucky one)."""
    out = {}
    for name in sorted(set().union(*runs)):
        entries = [r[name] for r in runs if name in r]
        tracked = sorted((e for e in entries if e["ratio"] is not None), key=lambda e: e["ratio"])
        out[name] = tracked[(len(tracked) - 1) // 2] if tracked else entries[0]
    return out


def _run(args, tmp: Path, runs: int = 1) -> dict[str, dict] | None:
    results = []
    for k in range(runs):
        path = tmp / ("run.json" if k == 0 else f"run{k}.json")
        if run_benchmarks(path, args.quick, select=args.select) != 0:
            print("benchcheck: the benchmark run failed (output above)", file=sys.stderr)
            return None
        results.append(load_results(path))
    return median_of_runs(results)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m scabench.perf.benchcheck", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, text in (("check", "run the benchmarks and compare with the baseline"),
                       ("baseline", "run the benchmarks and rewrite the baseline"),
                       ("compare", "compare an existing pytest-benchmark JSON with the baseline")):
        p = sub.add_parser(name, help=text)
        if name == "compare":
            p.add_argument("results", type=Path, help="pytest-benchmark JSON file")
        else:
            p.add_argument("--select", default=None, help="pytest -k expression (default: all; quick: "
                                                          f"'{QUICK_DESELECT}'); a check of selected "
                                                          "benchmarks compares only those, a baseline of "
                                                          "them keeps the other entries")
            p.add_argument("--json", type=Path, default=None, help="also keep the run's JSON here (a check: with "
                                                                   "the re-runs' better figures in it)")
        p.add_argument("--quick", action="store_true", help="the quick sizes (CI); its own baseline section")
        p.add_argument("--baseline", type=Path, default=DEFAULT_BASELINE)
        p.add_argument("--tolerance", type=float, default=TOLERANCE)
        if name == "check":
            p.add_argument("--retries", type=int, default=2, help="re-runs of a failing benchmark (default 2)")
        if name == "baseline":
            p.add_argument("--runs", type=int, default=3, help="runs whose median ratio is the baseline (default 3)")
            p.add_argument("--keep-larger", action="store_true",
                           help="keep, per benchmark, the larger of the committed ratio and this machine's (a baseline "
                                "the checks pass on each CPU they run on)")
    args = parser.parse_args(argv)
    section = "quick" if args.quick else "full"

    with tempfile.TemporaryDirectory(prefix="benchcheck-") as tmpdir:
        tmp = Path(tmpdir)
        if args.command == "compare":
            results = load_results(args.results)
        else:
            runs = args.runs if args.command == "baseline" else 1
            if runs < 1:
                raise SystemExit("benchcheck: --runs must be >= 1")
            results = _run(args, tmp, runs)
            if results is None:
                return 2
            if args.json is not None and args.command == "baseline":
                atomic_write_bytes(args.json, (tmp / "run.json").read_bytes())
        if args.command == "baseline":
            _write_baseline(args.baseline, section, results, describe_machine()["cpu"], keep_larger=args.keep_larger,
                            partial=args.select is not None)
            print(format_table(compare(results, {}, args.tolerance), args.tolerance))
            print(f"benchcheck: wrote the '{section}' section of {args.baseline}")
            return 0
        baseline = _read_baseline(args.baseline, section)
        if not baseline:
            print(f"benchcheck: {args.baseline} has no '{section}' section; run `make bench-baseline`", file=sys.stderr)
        if getattr(args, "select", None) is not None:
            # a selection checks what it ran: the baseline's other benchmarks were not asked for
            baseline = {name: kept for name, kept in baseline.items() if name in results}
        rows = compare(results, baseline, args.tolerance)
        retried = []
        for attempt in range(getattr(args, "retries", 0)):
            retry = [results[r.name]["nodeid"] for r in failed(rows) if r.name in results]
            if not retry:
                break
            print(f"benchcheck: re-running {len(retry)} failing benchmark(s): {', '.join(retry)}",
                  file=sys.stderr)
            again = tmp / f"retry{attempt}.json"
            if run_benchmarks(again, args.quick, targets=retry) == 0:
                retried.append(again)
                results = merge_best(results, load_results(again))
                rows = compare(results, baseline, args.tolerance)
        if getattr(args, "json", None) is not None:
            merged = merged_json(tmp / "run.json", retried, results)
            atomic_write_bytes(args.json, json.dumps(merged, indent=1).encode())
        print(format_table(rows, args.tolerance))
        return 1 if failed(rows) else 0


if __name__ == "__main__":
    sys.exit(main())
