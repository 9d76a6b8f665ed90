"""Atomic writes: a failure injected mid-write leaves the old file and no temporary file."""

from __future__ import annotations

import os
import stat

import pandas as pd
import pytest

from scabench import atomic
from scabench.atomic import atomic_write_bytes, atomic_write_csv, atomic_write_json, atomic_write_text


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
