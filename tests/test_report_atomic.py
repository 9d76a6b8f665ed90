"""Atomic writes (a failure injected mid-write leaves the old file and no temporary file) and the
unit store behind ``--resume`` (a finished unit is never recomputed; a half-stored one is)."""

from __future__ import annotations

import json
import os
import stat

import pandas as pd
import pytest

from scabench import atomic
from scabench.atomic import atomic_write_bytes, atomic_write_csv, atomic_write_json, atomic_write_text
from scabench.runs.units import Unit, run_units, unit_paths


class InjectedFailure(Exception):
    pass


class _HalfWriter:
    """A file handle that writes half of what it is given, then fails (a full disk, a signal)."""

    def __init__(self, handle, failure):
        self._handle, self._failure = handle, failure

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._handle.close()
        return False

    def write(self, data):
        self._handle.write(data[: len(data) // 2])
        self._handle.flush()
        raise self._failure

    def __getattr__(self, name):
        return getattr(self._handle, name)


def _inject(monkeypatch, where: str, failure: BaseException) -> None:
    if where == "write":
        real_fdopen = os.fdopen
        monkeypatch.setattr(atomic.os, "fdopen", lambda fd, mode: _HalfWriter(real_fdopen(fd, mode), failure))
    elif where == "fsync":
        monkeypatch.setattr(atomic.os, "fsync", lambda fd: (_ for _ in ()).throw(failure))
    elif where == "replace":
        monkeypatch.setattr(atomic.os, "replace", lambda src, dst: (_ for _ in ()).throw(failure))
    else:
        raise ValueError(where)


WRITERS = {
    "bytes": lambda p: atomic_write_bytes(p, b"new contents " * 1000),
    "text": lambda p: atomic_write_text(p, "new contents\n" * 1000),
    "json": lambda p: atomic_write_json(p, {"rows": list(range(1000))}),
    "csv": lambda p: atomic_write_csv(p, pd.DataFrame({"x": range(1000), "y": 0.5})),
}


@pytest.mark.parametrize("writer", sorted(WRITERS))
@pytest.mark.parametrize("where", ["write", "fsync", "replace"])
@pytest.mark.parametrize("failure", [InjectedFailure("disk full (injected)"), KeyboardInterrupt()],
                         ids=["error", "interrupt"])
def test_failed_write_keeps_the_old_file_and_leaves_no_temp_file(tmp_path, monkeypatch, writer, where, failure):
    path = tmp_path / "table.out"
    path.write_bytes(b"old contents")
    _inject(monkeypatch, where, failure)
    with pytest.raises(type(failure)):
        WRITERS[writer](path)
    assert path.read_bytes() == b"old contents"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.out"]


def test_failed_first_write_leaves_nothing(tmp_path, monkeypatch):
    _inject(monkeypatch, "write", InjectedFailure("injected"))
    with pytest.raises(InjectedFailure):
        atomic_write_text(tmp_path / "sub" / "report.md", "# report\n" * 100)
    assert list((tmp_path / "sub").iterdir()) == []


def test_write_replaces_the_file_with_ordinary_permissions(tmp_path):
    path = tmp_path / "report.md"
    path.write_text("old")
    atomic_write_text(path, "new")
    assert path.read_text() == "new"
    mask = os.umask(0o022)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]


def test_json_is_sorted_and_handles_numpy(tmp_path):
    import numpy as np

    path = atomic_write_json(tmp_path / "m.json", {"b": np.int64(2), "a": np.float64(0.5), "c": np.arange(2)})
    assert path.read_text() == '{\n  "a": 0.5,\n  "b": 2,\n  "c": [\n    0,\n    1\n  ]\n}\n'
    with pytest.raises(TypeError, match="not JSON serialisable"):
        atomic_write_json(tmp_path / "bad.json", {"x": object()})
    assert not (tmp_path / "bad.json").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]


# ---------------------------------------------------------------------------------------------
# The unit store
# ---------------------------------------------------------------------------------------------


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
