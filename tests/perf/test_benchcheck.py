"""The regression checker's comparison logic (no timing: figures are made up)."""

import json
import subprocess

import pytest

from scabench.perf import benchcheck
from scabench.perf.benchcheck import Row, compare, failed, format_table, load_results, merge_best


def entry(ratio, ns=10_000.0, coal=1e6, nodeid="tests/benchmarks/x.py::t"):
    """A result; by default a slow kernel, far above the noise floor."""
    return {"nodeid": nodeid, "ns_per_pair": ns, "coal_ns": coal, "ratio": ratio}


def status_of(rows):
    return {r.name: r.status for r in rows}


def test_statuses_against_the_baseline():
    base = {"same": {"ratio": 0.01}, "worse": {"ratio": 0.01}, "edge": {"ratio": 0.01}, "better": {"ratio": 0.01},
            "gone": {"ratio": 0.02}}
    results = {"same": entry(0.0105), "worse": entry(0.0126), "edge": entry(0.0125), "better": entry(0.007),
               "fresh": entry(0.5), "no_peer": entry(None, coal=None)}
    rows = compare(results, base, tolerance=0.25)
    assert status_of(rows) == {"same": "ok", "worse": "REGRESSED", "edge": "ok", "better": "improved",
                               "fresh": "new", "no_peer": "untracked", "gone": "missing"}
    assert [r.name for r in failed(rows)] == ["worse", "gone"]
    assert next(r for r in rows if r.name == "worse").change == pytest.approx(0.26)


def test_a_fast_kernel_must_also_lose_more_than_the_noise_floor():
    """sphere-sphere at ~6 ns against coal's ~1 us per call: 1.7 ns more is +34% but noise."""
    base = {"ss": {"ratio": 0.0055}}
    assert status_of(compare({"ss": entry(0.0074, ns=7.2, coal=974.0)}, base)) == {"ss": "ok"}
    limit = 0.0055 * 1.25 + benchcheck.NOISE_FLOOR_NS / 974.0
    assert status_of(compare({"ss": entry(limit * 1.01, coal=974.0)}, base)) == {"ss": "REGRESSED"}


def test_no_failure_without_regression():
    rows = compare({"a": entry(0.1)}, {"a": {"ratio": 0.1}})
    assert failed(rows) == [] and rows[0].change == 0.0


def test_tolerance_must_be_non_negative():
    with pytest.raises(ValueError, match="tolerance"):
        compare({}, {}, tolerance=-0.1)


def test_merge_keeps_the_better_attempt():
    first = {"a": entry(0.2), "b": entry(0.1), "c": entry(None)}
    retry = {"a": entry(0.15), "b": entry(0.3), "c": entry(0.4)}
    merged = merge_best(first, retry)
    assert [merged[k]["ratio"] for k in "abc"] == [0.15, 0.1, 0.4]


def test_a_retry_that_passes_clears_the_failure():
    base = {"a": {"ratio": 0.1}}
    first = {"a": entry(0.2)}
    assert failed(compare(first, base))
    assert not failed(compare(merge_best(first, {"a": entry(0.11)}), base))


def test_table_lists_every_column_and_the_verdict():
    rows = [Row("test_exact_batch[capsule-capsule]", 18.04, 1500.0, 0.012, 0.01, "ok"),
            Row("gone", None, None, None, 0.5, "missing")]
    text = format_table(rows)
    header = text.splitlines()[0].split()
    assert header == ["kernel", "ns/pair", "coal", "ns", "ratio", "baseline", "change", "status"]
    assert "18.0" in text and "+20%" in text and "FAILED (1: gone)" in text
    assert "passed" in format_table(rows[:1])


def test_load_results_reads_best_round_and_ratio(tmp_path):
    path = tmp_path / "bench.json"
    path.write_text(json.dumps({"benchmarks": [
        {"name": "t[a]", "fullname": "tests/benchmarks/m.py::t[a]",
         "extra_info": {"ns_per_pair": 12.0, "ns_per_pair_min": 10.0, "coal_ns_per_call": 1000.0,
                        "ratio_to_coal": 0.01}},
        {"name": "t[b]", "fullname": "tests/benchmarks/m.py::t[b]", "extra_info": {"ns_per_pair": 5.0}},
    ]}))
    res = load_results(path)
    assert res["t[a]"] == {"nodeid": "tests/benchmarks/m.py::t[a]", "ns_per_pair": 10.0, "coal_ns": 1000.0,
                           "ratio": 0.01}
    assert res["t[b]"]["ratio"] is None and res["t[b]"]["ns_per_pair"] == 5.0
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ValueError, match="pytest-benchmark"):
        load_results(tmp_path / "bad.json")


def test_baseline_round_trip_keeps_only_ratios_with_a_peer(tmp_path):
    path = tmp_path / "baseline.json"
    benchcheck._write_baseline(path, "quick", {"a": entry(0.1), "b": entry(None)}, "cpu A")
    benchcheck._write_baseline(path, "full", {"a": entry(0.2)}, "cpu A")
    assert benchcheck._read_baseline(path, "quick") == {"a": {"ratio": 0.1, "ns_per_pair": 10_000.0, "coal_ns": 1e6,
                                                              "cpu": "cpu A"}}
    assert benchcheck._read_baseline(path, "full")["a"]["ratio"] == 0.2
    assert benchcheck._read_baseline(tmp_path / "none.json", "full") == {}


def test_a_baseline_for_two_cpus_keeps_the_larger_ratio_of_each_benchmark(tmp_path):
    path = tmp_path / "baseline.json"
    benchcheck._write_baseline(path, "quick", {"a": entry(0.1), "b": entry(0.5), "c": entry(0.3)}, "cpu A")
    benchcheck._write_baseline(path, "quick", {"a": entry(0.2), "b": entry(0.4), "d": entry(0.7)}, "cpu B",
                               keep_larger=True)
    merged = benchcheck._read_baseline(path, "quick")
    assert {k: (e["ratio"], e["cpu"]) for k, e in merged.items()} == {
        "a": (0.2, "cpu B"), "b": (0.5, "cpu A"), "c": (0.3, "cpu A"), "d": (0.7, "cpu B")}
    benchcheck._write_baseline(path, "quick", {"a": entry(0.05)}, "cpu B")  # a plain refresh replaces the section
    assert list(benchcheck._read_baseline(path, "quick")) == ["a"]


def test_compare_command_exit_codes(tmp_path, capsys):
    results = tmp_path / "r.json"
    results.write_text(json.dumps({"benchmarks": [
        {"name": "t", "fullname": "m.py::t", "extra_info": {"ns_per_pair_min": 1e4, "coal_ns_per_call": 1e6,
                                                              "ratio_to_coal": 0.01}}]}))
    base = tmp_path / "baseline.json"
    base.write_text(json.dumps({"full": {"t": {"ratio": 0.01}}, "quick": {"t": {"ratio": 0.005}}}))
    assert benchcheck.main(["compare", str(results), "--baseline", str(base)]) == 0
    assert benchcheck.main(["compare", str(results), "--baseline", str(base), "--quick"]) == 1
    assert "REGRESSED" in capsys.readouterr().out


def test_targets_table_fills_the_issue_rows(tmp_path):
    path = tmp_path / "bench.json"
    path.write_text(json.dumps({"benchmarks": [
        {"name": "test_exact_batch[capsule-capsule]", "fullname": "x",
         "extra_info": {"ns_per_pair_min": 18.0, "coal_ns_per_call": 1200.0, "ratio_to_coal": 0.015}},
        {"name": "test_dance_full_clip[iterate+smooth_join]", "fullname": "y", "extra_info": {"seconds_min": 2.5}},
        {"name": "test_posture_one_call", "fullname": "z", "extra_info": {"us_per_posture_min": 5.0}},
    ]}))
    table = benchcheck.targets_table(path)
    rows = {r.benchmark: r for r in table.itertuples()}
    assert set(rows) == {"test_exact_batch[capsule-capsule]", "test_dance_full_clip[iterate+smooth_join]", "test_posture_one_call"}
    assert rows["test_exact_batch[capsule-capsule]"].met and rows["test_exact_batch[capsule-capsule]"].target == "<= 20 ns/pair"
    assert not rows["test_dance_full_clip[iterate+smooth_join]"].met and rows["test_dance_full_clip[iterate+smooth_join]"].unit == "s"
    assert rows["test_posture_one_call"].met


def test_baseline_is_the_median_run():
    runs = [{"a": entry(0.3), "b": entry(None)}, {"a": entry(0.1)}, {"a": entry(0.2), "c": entry(0.5)}]
    med = benchcheck.median_of_runs(runs)
    assert med["a"]["ratio"] == 0.2 and med["b"]["ratio"] is None and med["c"]["ratio"] == 0.5


def test_a_baseline_of_selected_benchmarks_replaces_only_their_entries(tmp_path):
    path = tmp_path / "baseline.json"
    benchcheck._write_baseline(path, "full", {"a": entry(0.1), "b": entry(0.5)}, "cpu A")
    benchcheck._write_baseline(path, "full", {"b": entry(0.05), "c": entry(0.3)}, "cpu A", partial=True)
    assert {k: e["ratio"] for k, e in benchcheck._read_baseline(path, "full").items()} == {
        "a": 0.1, "b": 0.05, "c": 0.3}


def test_a_quick_selection_narrows_the_quick_run(monkeypatch, tmp_path):
    """``--quick --select`` runs the selected benchmarks among the quick ones only: a quick baseline
    must not gain entries the quick check never runs (they would be reported missing)."""
    seen = {}

    def fake_run(cmd, env, capture_output, text):
        seen["k"] = cmd[cmd.index("-k") + 1]
        seen["quick"] = env.get(benchcheck.QUICK_ENV)
        return subprocess.CompletedProcess(cmd, 0, "", "")

    monkeypatch.setattr(benchcheck.subprocess, "run", fake_run)
    assert benchcheck.run_benchmarks(tmp_path / "run.json", quick=True, select="exact_batch") == 0
    assert seen == {"k": f"(exact_batch) and ({benchcheck.QUICK_DESELECT})", "quick": "1"}
    assert benchcheck.run_benchmarks(tmp_path / "run.json", quick=True) == 0
    assert seen["k"] == benchcheck.QUICK_DESELECT
    assert benchcheck.run_benchmarks(tmp_path / "run.json", quick=False, select="exact_batch") == 0
    assert seen == {"k": "exact_batch", "quick": None}


def test_a_check_of_selected_benchmarks_compares_only_those(monkeypatch, tmp_path, capsys):
    """``check --select``: the baseline's benchmarks outside the selection are not reported missing
    (nor fail the check); a selected one that regressed still fails it."""
    path = tmp_path / "baseline.json"
    benchcheck._write_baseline(path, "full", {"a": entry(0.1), "b": entry(0.5)}, "cpu A")

    def fake_run(json_path, quick, targets=None, select=None):
        json_path.write_text(json.dumps({"benchmarks": [
            {"name": "a", "fullname": "tests/benchmarks/x.py::a", "stats": {"min": 1.0, "median": 1.0},
             "extra_info": {"ns_per_pair": 10_000.0, "ns_per_pair_min": 10_000.0, "coal_ns_per_call": 1e6,
                            "ratio_to_coal": ratio}}]}))
        return 0

    monkeypatch.setattr(benchcheck, "run_benchmarks", fake_run)
    ratio = 0.1
    assert benchcheck.main(["check", "--select", "a", "--baseline", str(path), "--retries", "0"]) == 0
    assert "missing" not in capsys.readouterr().out
    ratio = 0.2
    assert benchcheck.main(["check", "--select", "a", "--baseline", str(path), "--retries", "0"]) == 1
    assert benchcheck.main(["check", "--baseline", str(path), "--retries", "0"]) == 1
    assert "missing" in capsys.readouterr().out


def test_the_kept_json_of_a_check_has_the_figures_it_judged(monkeypatch, tmp_path):
    """``check --json``: a benchmark that failed and passed on its re-run is kept with the re-run's entry
    (the report and the history read this file); the others keep the first run's."""
    path = tmp_path / "baseline.json"
    benchcheck._write_baseline(path, "full", {"a": entry(0.1), "b": entry(0.5)}, "cpu A")

    def bench(name, ratio, tag):
        return {"name": name, "fullname": f"tests/benchmarks/x.py::{name}", "stats": {"min": 1.0, "median": 1.0},
                "extra_info": {"ns_per_pair": 10_000.0, "ns_per_pair_min": 10_000.0, "coal_ns_per_call": 1e6,
                               "ratio_to_coal": ratio, "tag": tag}}

    def fake_run(json_path, quick, targets=None, select=None):
        if targets is None:
            found = [bench("a", 0.2, "first"), bench("b", 0.5, "first")]
        else:
            found = [bench("a", 0.1, "retry")]
        json_path.write_text(json.dumps({"benchmarks": found}))
        return 0

    monkeypatch.setattr(benchcheck, "run_benchmarks", fake_run)
    kept = tmp_path / "check.json"
    assert benchcheck.main(["check", "--baseline", str(path), "--retries", "1", "--json", str(kept)]) == 0
    tags = {b["name"]: b["extra_info"]["tag"] for b in json.loads(kept.read_text())["benchmarks"]}
    assert tags == {"a": "retry", "b": "first"}
    assert load_results(kept)["a"]["ratio"] == 0.1
