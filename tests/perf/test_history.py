"""scabench.perf.history: append/read round trip, bad lines named by file and line, pytest-benchmark import."""

import json

import pytest

from scabench.perf.history import (
    RENAMED,
    append_record,
    history_table,
    make_record,
    read_history,
    record_from_benchmarks,
)

COMMIT = "0123456789abcdef0123456789abcdef01234567"


def _record(ratio=0.5, suite="full", commit=COMMIT):
    return make_record(commit, "2026-01-01T00:00:00+00:00", suite,
                       {"test_exact_batch[capsule-capsule]": {"kernel_ns": 20.0, "coal_ns": 40.0, "ratio": ratio},
                        "test_parallel": {"kernel_ns": 5.0, "coal_ns": None, "ratio": None}},
                       {"cpu": "test cpu", "cores": 2, "platform": "linux"}, "test")


def test_append_and_read_round_trip(tmp_path):
    path = tmp_path / "history.jsonl"
    append_record(path, _record(0.5))
    first = path.read_bytes()
    append_record(path, _record(0.25, suite="quick"))
    assert path.read_bytes().startswith(first)  # append-only: the old line is kept byte for byte
    records = read_history(path)
    assert [r["suite"] for r in records] == ["full", "quick"]
    assert records[1]["benchmarks"]["test_exact_batch[capsule-capsule]"]["ratio"] == 0.25
    table = history_table(records)
    assert len(table) == 4 and set(table["machine"]) == {"test cpu"}
    assert table.loc[table["benchmark"] == "test_parallel", "ratio"].isna().all()


@pytest.mark.parametrize("line, what", [
    ("{not json", "not JSON"),
    (json.dumps({"commit": COMMIT}), "missing field"),
    (json.dumps({**_record(), "commit": "not-a-commit"}), "commit"),
    (json.dumps({**_record(), "suite": "huge"}), "suite"),
    (json.dumps({**_record(), "benchmarks": {"b": {"kernel_ns": -1.0}}}), "kernel_ns"),
])
def test_bad_line_names_file_and_line(tmp_path, line, what):
    path = tmp_path / "history.jsonl"
    append_record(path, _record())
    with path.open("a") as f:
        f.write(line + "\n")
    with pytest.raises(ValueError, match=rf"history\.jsonl:2: .*{what}"):
        read_history(path)
    with pytest.raises(ValueError, match=r"history\.jsonl:2"):
        append_record(path, _record())  # no appending to a corrupt history


def test_record_from_pytest_benchmark_json(tmp_path):
    bench = {"datetime": "2026-02-03T04:05:06", "benchmarks": [
        {"name": "test_exact_batch[sphere-sphere]", "fullname": "x::test_exact_batch[sphere-sphere]",
         "extra_info": {"ns_per_pair_min": 6.0, "coal_ns_per_call": 600.0, "ratio_to_coal": 0.01}},
        {"name": "test_other", "fullname": "x::test_other", "extra_info": {}}]}
    path = tmp_path / "check.json"
    path.write_text(json.dumps(bench))
    rec = record_from_benchmarks(path, commit=COMMIT, suite="full", machine=None)
    assert rec["date"] == "2026-02-03T04:05:06"
    assert rec["benchmarks"] == {"test_exact_batch[sphere-sphere]": {"kernel_ns": 6.0, "coal_ns": 600.0, "ratio": 0.01}}


def test_committed_history_reads():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "tests" / "benchmarks" / "history.jsonl"
    records = read_history(path)
    assert records and all(len(r["commit"]) == 40 for r in records)


def test_a_renamed_benchmark_continues_under_its_current_name():
    old, new = next(iter(RENAMED.items()))
    entry = {"kernel_ns": 20.0, "coal_ns": 40.0, "ratio": 0.5}
    records = [make_record(COMMIT, "2026-01-01T00:00:00+00:00", "full", {old: entry}, None, "test"),
               make_record(COMMIT, "2026-01-02T00:00:00+00:00", "full", {new: entry}, None, "test")]
    table = history_table(records)
    assert list(table["benchmark"]) == [new, new]
    assert records[0]["benchmarks"] == {old: entry}  # the records keep the name they were written with
