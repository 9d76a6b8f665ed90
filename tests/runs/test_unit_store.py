"""The unit store behind ``--resume``: a finished unit is never recomputed; a half-stored one is."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from scabench.runs.units import Unit, run_units, unit_paths


class InjectedFailure(Exception):
    """Stands for a process killed at a chosen point."""


def counted_unit(counter: str, value: int) -> pd.DataFrame:
    """A unit that appends a line to ``counter`` every time it runs."""
    with open(counter, "a") as fh:
        fh.write(f"{value}\n")
    return pd.DataFrame({"value": [value, value + 1]})


def _units(counter, n=4):
    return [Unit("test", f"u{i}", counted_unit, {"counter": str(counter), "value": i}) for i in range(n)]


def _runs(counter) -> list[int]:
    return [int(x) for x in counter.read_text().split()] if counter.exists() else []


def test_resumed_units_are_not_recomputed(tmp_path):
    counter = tmp_path / "calls.txt"
    frames = run_units(_units(counter), tmp_path, workers=1, progress=False)
    assert _runs(counter) == [0, 1, 2, 3]
    again = run_units(_units(counter), tmp_path, workers=1, progress=False)
    assert _runs(counter) == [0, 1, 2, 3]
    assert all(frames[k].equals(again[k]) for k in frames)
    run_units(_units(counter), tmp_path, workers=1, progress=False, resume=False)
    assert _runs(counter) == [0, 1, 2, 3] * 2


def test_changed_arguments_are_recomputed(tmp_path):
    counter = tmp_path / "calls.txt"
    run_units(_units(counter), tmp_path, workers=1, progress=False)
    changed = [Unit("test", "u0", counted_unit, {"counter": str(counter), "value": 10})]
    frames = run_units(changed, tmp_path, workers=1, progress=False)
    assert _runs(counter) == [0, 1, 2, 3, 10]
    assert list(frames["u0"]["value"]) == [10, 11]


def test_a_unit_whose_record_was_not_written_is_recomputed(tmp_path, monkeypatch):
    """A failure between a unit's CSV and its record: the unit is not counted as finished."""
    import scabench.runs.units

    counter = tmp_path / "calls.txt"
    real_json = scabench.runs.units.atomic_write_json

    def failing_record(path, obj):
        if obj["key"] == "u2":
            raise InjectedFailure("killed between the table and its record")
        return real_json(path, obj)

    monkeypatch.setattr(scabench.runs.units, "atomic_write_json", failing_record)
    with pytest.raises(InjectedFailure):
        run_units(_units(counter), tmp_path, workers=1, progress=False)
    csv, record = unit_paths(tmp_path, _units(counter)[2])
    assert csv.exists() and not record.exists()
    monkeypatch.setattr(scabench.runs.units, "atomic_write_json", real_json)
    frames = run_units(_units(counter), tmp_path, workers=1, progress=False)
    assert _runs(counter) == [0, 1, 2, 2, 3]
    assert sorted(frames) == ["u0", "u1", "u2", "u3"]
    assert json.loads(record.read_text())["rows"] == 2
    assert not list(tmp_path.rglob("*.tmp"))


def test_duplicate_unit_keys_are_refused(tmp_path):
    counter = tmp_path / "calls.txt"
    with pytest.raises(ValueError, match="duplicate unit keys"):
        run_units(_units(counter) + _units(counter)[:1], tmp_path, workers=1, progress=False)
    assert _runs(counter) == []
