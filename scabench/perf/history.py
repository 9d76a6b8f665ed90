"""The performance history: one JSON line per recorded benchmark run, keyed by commit.

``tests/benchmarks/baseline.json`` holds one set of kernel/coal ratios, replaced on purpose; the
pytest-benchmark JSON of a run is overwritten by the next. The history keeps every recorded run, so
the report can show how each kernel's ratio to coal moved across commits. Each line is a JSON object::

    {"commit": "<40 hex>", "date": "<ISO 8601>", "suite": "full" | "quick", "machine": {...} or null,
     "source": "<where the figures came from>",
     "benchmarks": {"<benchmark name>": {"kernel_ns": float, "coal_ns": float or null,
                                         "ratio": float or null}}}

``kernel_ns`` is the benchmark's best round per pair, ``coal_ns`` coal's per-call time on the same
pairs in the same run and ``ratio`` their quotient (as in :mod:`scabench.perf.benchcheck`).

Usage::

    python -m scabench.perf.history record --json .benchmarks/check.json --history tests/benchmarks/history.jsonl
    python -m scabench.perf.history seed --history tests/benchmarks/history.jsonl   # from the baselines in git
    python -m scabench.perf.history show --history tests/benchmarks/history.jsonl
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

from scabench.atomic import atomic_write_text
from scabench.runs.machine import describe_machine

__all__ = ["DEFAULT_HISTORY", "SUITES", "RENAMED", "make_record", "check_record", "read_history", "append_record",
           "record_from_benchmarks", "records_from_baselines", "history_table", "main"]

#: The committed history (relative to the repository root).
DEFAULT_HISTORY = Path("tests/benchmarks/history.jsonl")
#: The benchmark sizes a record can be of (the two sections of the baseline).
SUITES = ("full", "quick")
_COMMIT = re.compile(r"^[0-9a-f]{7,40}$")
_BASELINE_PATHS = ("tests/benchmarks/baseline.json",)
#: Benchmarks renamed since they were recorded (old name -> current name): the records keep the name
#: they were written with, the table shows one line per benchmark.
RENAMED = {"test_dance_full_clip[ours]": "test_dance_full_clip[iterate+smooth_join]"}


def _number(value, what: str, *, optional: bool) -> float | None:
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{what}: expected a positive finite number{' or null' if optional else ''}, got {value!r}")
    return float(value)


def check_record(record) -> dict:
    """Validate one history record and return it normalised.

    Parameters
    ----------
    record : dict
        A decoded line (see the module docstring for the fields).

    Returns
    -------
    dict
        The same fields, with numbers as floats.

    Raises
    ------
    ValueError
        A missing or malformed field, named.
    """
    if not isinstance(record, dict):
        raise ValueError(f"expected a JSON object, got {type(record).__name__}")
    missing = [k for k in ("commit", "date", "suite", "machine", "source", "benchmarks") if k not in record]
    if missing:
        raise ValueError(f"missing field(s) {missing}")
    commit = record["commit"]
    if not isinstance(commit, str) or not _COMMIT.match(commit):
        raise ValueError(f"commit: expected a hexadecimal git commit, got {commit!r}")
    if record["suite"] not in SUITES:
        raise ValueError(f"suite: expected one of {SUITES}, got {record['suite']!r}")
    if not isinstance(record["date"], str) or not record["date"]:
        raise ValueError(f"date: expected an ISO 8601 string, got {record['date']!r}")
    if record["machine"] is not None and not isinstance(record["machine"], dict):
        raise ValueError(f"machine: expected an object or null, got {record['machine']!r}")
    benchmarks = record["benchmarks"]
    if not isinstance(benchmarks, dict) or not benchmarks:
        raise ValueError("benchmarks: expected a non-empty object of benchmark name -> figures")
    clean = {}
    for name, entry in benchmarks.items():
        if not isinstance(entry, dict):
            raise ValueError(f"benchmarks[{name!r}]: expected an object, got {entry!r}")
        clean[name] = {"kernel_ns": _number(entry.get("kernel_ns"), f"benchmarks[{name!r}].kernel_ns", optional=False),
                       "coal_ns": _number(entry.get("coal_ns"), f"benchmarks[{name!r}].coal_ns", optional=True),
                       "ratio": _number(entry.get("ratio"), f"benchmarks[{name!r}].ratio", optional=True)}
    return {**record, "commit": commit, "benchmarks": clean}


def make_record(commit: str, date: str, suite: str, benchmarks: dict, machine: dict | None, source: str) -> dict:
    """A validated history record (see the module docstring)."""
    return check_record({"commit": commit, "date": date, "suite": suite, "machine": machine, "source": source,
                         "benchmarks": benchmarks})


def read_history(path: str | os.PathLike) -> list[dict]:
    """Every record of a history file, in file order (a missing file is an empty history).

    Raises
    ------
    ValueError
        A line that is not a valid record, as ``<file>:<line>: <what is wrong>``.
    """
    path = Path(path)
    if not path.exists():
        return []
    records = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            records.append(check_record(json.loads(line)))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}:{number}: not JSON ({exc.msg} at column {exc.colno})") from None
        except ValueError as exc:
            raise ValueError(f"{path}:{number}: {exc}") from None
    return records


def append_record(path: str | os.PathLike, record: dict) -> Path:
    """Append one record to a history file (the existing lines are checked and kept byte for byte).

    The file is rewritten atomically, so an interrupted append leaves the old history intact.
    """
    path = Path(path)
    line = json.dumps(check_record(record), sort_keys=True, separators=(",", ":"))
    read_history(path)  # refuse to append to a corrupt history
    old = path.read_text(encoding="utf-8") if path.exists() else ""
    if old and not old.endswith("\n"):
        old += "\n"
    atomic_write_text(path, old + line + "\n")
    return path


def _git(*args, cwd=None) -> str:
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=True, timeout=30).stdout


def record_from_benchmarks(json_path: str | os.PathLike, *, commit: str, suite: str, machine: dict | None,
                           date: str | None = None) -> dict:
    """A record from a pytest-benchmark JSON (``make bench`` / ``make bench-check`` write one).

    Parameters
    ----------
    json_path : path
        The pytest-benchmark JSON; read with :func:`scabench.perf.benchcheck.load_results`.
    commit : str
        The commit the benchmarks ran on.
    suite : str
        ``"full"`` or ``"quick"``.
    machine : dict or None
        CPU, cores and platform of the machine that ran them.
    date : str, optional
        When they ran (default: the JSON's ``datetime``).
    """
    from scabench.perf.benchcheck import load_results

    results = load_results(json_path)
    benchmarks = {name: {"kernel_ns": e["ns_per_pair"], "coal_ns": e["coal_ns"], "ratio": e["ratio"]}
                  for name, e in sorted(results.items()) if e["ns_per_pair"] is not None}
    if not benchmarks:
        raise ValueError(f"{json_path}: no benchmark with a time per pair")
    stamp = date or json.loads(Path(json_path).read_text()).get("datetime") or "unknown"
    return make_record(commit, stamp, suite, benchmarks, machine, f"pytest-benchmark {Path(json_path).name}")


def records_from_baselines(repo: str | os.PathLike = ".", paths=_BASELINE_PATHS) -> list[dict]:
    """Records recovered from every committed version of the benchmark baseline, oldest first.

    Each version's ``full`` and ``quick`` sections become one record each, keyed by the commit that
    wrote them and dated by it, when they differ from the previous version's (a commit that refreshed
    one section carries the other unchanged: not a new measurement). The baseline records no machine
    (``machine`` is null).
    """
    records = []
    last: dict = {}
    for rel in paths:
        log = _git("log", "--reverse", "--format=%H %cI", "--", rel, cwd=repo).split("\n")
        for line in filter(None, log):
            commit, date = line.split(" ", 1)
            try:
                data = json.loads(_git("show", f"{commit}:{rel}", cwd=repo))
            except (subprocess.CalledProcessError, json.JSONDecodeError):
                continue  # deleted in that commit, or not JSON
            for suite in SUITES:
                section = data.get(suite) or {}
                benchmarks = {name: {"kernel_ns": e.get("ns_per_pair"), "coal_ns": e.get("coal_ns"),
                                     "ratio": e.get("ratio")}
                              for name, e in sorted(section.items()) if isinstance(e, dict) and e.get("ns_per_pair")}
                if benchmarks and benchmarks != last.get(suite):
                    last[suite] = benchmarks
                    records.append(make_record(commit, date, suite, benchmarks, None, f"{rel} at {commit[:7]}"))
    return records


def history_table(records: list[dict]):
    """The history as a long table: one row per record and benchmark.

    Returns
    -------
    pandas.DataFrame
        Columns ``order`` (record index), ``commit`` (short), ``date``, ``suite``, ``benchmark`` (the
        current name, see :data:`RENAMED`), ``kernel_ns``, ``coal_ns``, ``ratio``, ``machine`` (the CPU, or "not recorded").
    """
    import pandas as pd

    rows = []
    for k, r in enumerate(records):
        cpu = (r["machine"] or {}).get("cpu") or "not recorded"
        for name, e in r["benchmarks"].items():
            rows.append({"order": k, "commit": r["commit"][:7], "date": r["date"], "suite": r["suite"],
                         "benchmark": RENAMED.get(name, name), **e, "machine": cpu})
    return pd.DataFrame(rows, columns=["order", "commit", "date", "suite", "benchmark", "kernel_ns", "coal_ns",
                                       "ratio", "machine"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m scabench.perf.history", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="append one record from a pytest-benchmark JSON")
    rec.add_argument("--json", type=Path, required=True, help="pytest-benchmark JSON of the run")
    rec.add_argument("--suite", choices=SUITES, default="full")
    rec.add_argument("--commit", default=None, help="default: git rev-parse HEAD")
    seed = sub.add_parser("seed", help="append the baselines recovered from git history that are not recorded yet")
    show = sub.add_parser("show", help="print the history as a table")
    for p in (rec, seed, show):
        p.add_argument("--history", type=Path, default=DEFAULT_HISTORY)
    args = parser.parse_args(argv)
    try:
        if args.command == "show":
            print(history_table(read_history(args.history)).to_string(index=False))
            return 0
        if args.command == "seed":
            have = {(r["commit"], r["suite"]) for r in read_history(args.history)}
            new = [r for r in records_from_baselines() if (r["commit"], r["suite"]) not in have]
            for r in new:
                append_record(args.history, r)
            print(f"history: appended {len(new)} record(s) from the baselines in git history to {args.history}")
            return 0
        if not args.json.is_file():
            raise ValueError(f"--json {args.json}: no such file (run `make bench` or `make bench-check` first)")
        dirty = bool(_git("status", "--porcelain", "--untracked-files=no").strip())
        commit = args.commit or _git("rev-parse", "HEAD").strip()
        record = record_from_benchmarks(args.json, commit=commit, suite=args.suite, machine=describe_machine())
        if dirty and args.commit is None:
            record["source"] += " (uncommitted changes in the working tree)"
        append_record(args.history, record)
        print(f"history: appended {len(record['benchmarks'])} benchmarks of {commit[:7]} ({args.suite}) to "
              f"{args.history}")
        return 0
    except ValueError as exc:
        print(f"history: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
