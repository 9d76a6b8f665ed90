"""Saved work units are keyed by what they depend on: input files, user backend modules, versions.

A unit reused after any of these changed would put stale numbers in a report; each test changes one
of them between two runs into the same folder and checks the unit is computed again (and that an
unchanged unit is reused and listed in ``units/reused.jsonl``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd
import pytest
from cli_runs import TINY_FAMILY, run_cli
from clips import QUICK_CLIP, short_clip

import scabench.runs.units
from scabench.motion.data import clip_path
from scabench.runs.units import Unit, run_units, unit_dependencies, unit_paths


def reading_unit(counter: str, source: str) -> pd.DataFrame:
    """A unit that reads a number from ``source`` and counts its runs in ``counter``."""
    with open(counter, "a") as fh:
        fh.write("run\n")
    return pd.DataFrame({"value": [float(Path(source).read_text())]})


def declared_unit(counter: str, folder: str) -> pd.DataFrame:
    """Reads ``folder/value.txt``, a file no argument names (it is declared in ``inputs``)."""
    return reading_unit(counter, str(Path(folder) / "value.txt"))


def _folders(tmp_path: Path) -> tuple[Path, Path]:
    """The run folder and a call counter inside it (the unit's output, not one of its inputs)."""
    out = tmp_path / "out"
    out.mkdir()
    return out / "calls.txt", out


def _runs(counter: Path) -> int:
    return len(counter.read_text().split()) if counter.exists() else 0


def _reused(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "units" / "reused.jsonl").read_text().splitlines()]


def test_a_changed_input_file_is_recomputed_and_an_unchanged_one_reused(tmp_path):
    (counter, out), source = _folders(tmp_path), tmp_path / "value.txt"
    source.write_text("1.5")
    units = [Unit("test", "u", reading_unit, {"counter": str(counter), "source": str(source)})]
    assert run_units(units, out, workers=1, progress=False)["u"]["value"][0] == 1.5
    assert run_units(units, out, workers=1, progress=False)["u"]["value"][0] == 1.5
    assert _runs(counter) == 1
    assert [r["key"] for r in _reused(out)] == ["u"]
    source.write_text("2.5")  # same path, other content
    assert run_units(units, out, workers=1, progress=False)["u"]["value"][0] == 2.5
    assert _runs(counter) == 2
    assert _reused(out) == []
    record = json.loads(unit_paths(out, units[0])[1].read_text())
    assert record["dependencies"]["inputs"] == {str(source): scabench.runs.units.file_sha256(source)}


def test_a_declared_input_is_part_of_the_key(tmp_path):
    counter, out = _folders(tmp_path)
    (tmp_path / "value.txt").write_text("1")
    units = [Unit("test", "u", declared_unit, {"counter": str(counter), "folder": str(tmp_path)},
                  inputs=(str(tmp_path / "value.txt"),))]
    run_units(units, out, workers=1, progress=False)
    (tmp_path / "value.txt").write_text("3")
    assert run_units(units, out, workers=1, progress=False)["u"]["value"][0] == 3
    assert _runs(counter) == 2


def test_outputs_under_the_run_folder_are_not_inputs(tmp_path):
    out = tmp_path / "out"
    (out / "series.csv").parent.mkdir(parents=True)
    (out / "series.csv").write_text("written by the unit")
    unit = Unit("test", "u", reading_unit, {"counter": "c", "source": str(out / "series.csv")})
    assert unit_dependencies(unit, out)["inputs"] == {}
    assert list(unit_dependencies(unit)["inputs"]) == [str(out / "series.csv")]


def test_a_library_version_change_recomputes(tmp_path, monkeypatch):
    (counter, out), source = _folders(tmp_path), tmp_path / "value.txt"
    source.write_text("1")
    units = [Unit("test", "u", reading_unit, {"counter": str(counter), "source": str(source)})]
    run_units(units, out, workers=1, progress=False)
    real = scabench.runs.units._environment()
    changed = {**real, "versions": {**real["versions"], "coal": "0.0.0-other"}}
    monkeypatch.setattr(scabench.runs.units, "_environment", lambda: changed)
    run_units(units, out, workers=1, progress=False)
    assert _runs(counter) == 2


PLUGIN = """\
import reference_impl as ri


class Shifted:
    name = "shifted"
    version = "1"

    def supports(self, kind_a, kind_b):
        return True

    def distance(self, A, B):
        r = ri.signed_distance(A, B)
        return ri.DistanceResult(r.distance + {shift}, r.point_a, r.point_b, r.normal)


def make_backend():
    return Shifted()
"""





def test_accuracy_with_a_changed_user_backend_is_recomputed(tmp_path, monkeypatch):
    """The plugin's module is edited between two runs into one folder: the second run's numbers are
    the new module's (each run is a fresh process, modelled by forgetting the imported module)."""
    plugin_dir = tmp_path / "plugins"
    plugin_dir.mkdir()
    monkeypatch.syspath_prepend(str(plugin_dir))
    family = tmp_path / "tiny.toml"
    family.write_text(TINY_FAMILY)
    out = tmp_path / "acc"
    errors = []
    for shift in (0.25, 0.5):
        (plugin_dir / "shifted_plugin.py").write_text(PLUGIN.format(shift=shift))
        monkeypatch.delitem(sys.modules, "shifted_plugin", raising=False)
        code, _, err = run_cli(["accuracy", "--cases", str(family), "--backends", "shifted_plugin:make_backend",
                                 "--out", str(out), "--workers", "1", "--no-progress"])
        assert code == 0, err
        rows = pd.read_csv(out / "accuracy.csv")
        errors.append(float(rows.loc[rows.backend == "shifted", "error"].iloc[0]))
    assert errors == pytest.approx([0.25, 0.5])


def test_dance_on_a_replaced_clip_is_recomputed(tmp_path):
    clip, out = tmp_path / "walk.bvh", tmp_path / "dance"
    seen = []
    for frames in (40, 30):
        short_clip(frames, clip)
        code, _, err = run_cli(["dance", "--clip", str(clip), "--variants", "none", "--out", str(out)])
        assert code == 0, err
        seen.append(json.loads((out / "walk" / "exact" / "metrics.json").read_text())["frames"])
    assert seen == [40, 30]


def test_a_damaged_shipped_clip_is_checked_again_when_its_units_are_reused(tmp_path, monkeypatch):
    from scabench.motion.data import load_clip_registry

    entry = load_clip_registry()[QUICK_CLIP]
    data = tmp_path / "data"
    (data / entry.file).parent.mkdir(parents=True)
    (data / entry.file).write_bytes(clip_path(QUICK_CLIP).read_bytes())
    monkeypatch.setenv("SCABENCH_DATA", str(data))
    args = ["dance", "--clip", QUICK_CLIP, "--variants", "none", "--out", str(tmp_path / "dance"), "--offline"]
    code, _, err = run_cli(args)
    assert code == 0, err
    with open(data / entry.file, "ab") as fh:
        fh.write(b"0 0 0\n")
    code, _, err = run_cli(args)
    assert code == 2 and "sha256" in err and str(data / entry.file) in err
