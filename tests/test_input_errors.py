"""Bad input at the command line and in case files: a one-line message naming the file, the line or
the field, exit status 2, never a traceback; and nothing lost or duplicated without a word."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scabench import cli
from scabench.motion.data import ClipNotFoundError, clip_path, load_clip_registry
from scabench.verify.cases import load_family

FAMILY = """\
schema_version = 1
name = "{name}"
pair = ["sphere", "capsule"]
description = "a small family"

[generator]
seed = 3
per_category = 1
categories = ["far", "near"]

[[special]]
name = "apart"
a = {{ kind = "sphere", center = [0.0, 0.0, 0.0], radius = 0.1 }}
b = {{ kind = "capsule", a = [0.5, 0.0, 0.0], b = [0.5, 0.0, 0.3], radius = 0.05 }}
"""


def _run_cli(args: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(args)
        except SystemExit as exc:  # argparse's usage errors
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def _family(folder: Path, name: str = "tiny", **replace) -> Path:
    text = FAMILY.format(name=name)
    for old, new in replace.items():
        text = text.replace(old.replace("_", " ", 1) if old.startswith("categories") else old, new)
    path = folder / f"{re.sub(r'[^A-Za-z0-9]', '_', name)}.toml"
    path.write_text(text)
    return path


def _accuracy(tmp_path: Path, *cases: Path, extra=()) -> list[str]:
    return ["accuracy", "--cases", *map(str, cases), "--backends", "reference", "--out", str(tmp_path / "acc"),
            "--workers", "1", "--no-progress", *extra]


def test_families_whose_names_differ_only_in_punctuation_keep_their_rows(tmp_path):
    a = _family(tmp_path, "col a")
    b = tmp_path / "second.toml"
    b.write_text(FAMILY.format(name="col_a"))
    code, _, err = _run_cli(_accuracy(tmp_path, a, b))
    assert code == 0, err
    rows = pd.read_csv(tmp_path / "acc" / "accuracy.csv")
    assert sorted(set(rows.family)) == ["col a", "col_a"]
    assert rows.case_id.is_unique


@pytest.mark.parametrize("old, new, message", [
    ('categories = ["far", "near"]', 'categories = ["far", "far"]', "generator.categories[1]: 'far' is listed twice"),
    ("seed = 3", "seed = 2.9", "generator.seed: expected an integer, got 2.9"),
    ("seed = 3", "seed = " + "9" * 300, "generator.seed: must be <= "),
    ("seed = 3", "seed = 1979-05-27", "generator.seed: a TOML date or time is not a valid value here"),
    ("schema_version = 1", "schema_version = true", "schema_version: unsupported version True"),
    ("per_category = 1", "per_category = 1\nsize_min_m = 1e6", "generator.size_min_m: must be <= 10.0"),
    ('radius = 0.05 }', 'radius = 0.05 }\nfound = 5', "special[0].found: expected a table, got int"),
    ("center = [0.0, 0.0, 0.0]", "center = [" + "9" * 400 + ", 0.0, 0.0]", "special[0].a.center: expected numbers"),
    ('radius = 0.05 }', 'radius = 0.05 }\nfound = { x = nan }', "special[0].found.x: expected a finite number"),
])
def test_bad_family_fields_are_named(tmp_path, old, new, message):
    path = tmp_path / "bad.toml"
    path.write_text(FAMILY.format(name="bad").replace(old, new))
    with pytest.raises(ValueError, match=re.escape(f"{path}: {message}")):
        load_family(path)
    code, _, err = _run_cli(_accuracy(tmp_path, path))
    assert code == 2 and str(path) in err and "Traceback" not in err


@pytest.mark.parametrize("content, message", [
    (b"\xff\xfe\x00binary\x00", "not a UTF-8 text file"),
    (b"name = [1, 2", "invalid TOML"),
])
def test_unreadable_case_files_are_named(tmp_path, content, message):
    path = tmp_path / "odd.toml"
    path.write_bytes(content)
    code, _, err = _run_cli(_accuracy(tmp_path, path))
    assert code == 2 and f"{path}: {message}" in err


@pytest.mark.parametrize("target, message", [("missing.toml", "cannot be read (No such file"),
                                             (".", "is a folder, expected a TOML file")])
def test_a_missing_or_folder_cases_argument_is_named(tmp_path, target, message):
    code, _, err = _run_cli(_accuracy(tmp_path, tmp_path / target))
    assert code == 2 and message in err and "Traceback" not in err


@pytest.mark.parametrize("args, message", [
    (["accuracy", "--workers", "0"], "argument --workers: expected an integer >= 1, got 0"),
    (["accuracy", "--per-category", "-5"], "argument --per-category: expected an integer >= 0, got -5"),
    (["accuracy", "--call-timeout", "nan"], "argument --call-timeout: expected a finite number"),
    (["accuracy", "--call-timeout", "0"], "argument --call-timeout: expected a positive number"),
    (["dance", "--clip", "x", "--theta-col-deg", "-10"], "argument --theta-col-deg: expected an angle in degrees"),
    (["dance", "--clip", "x", "--theta-col-deg", "nan"], "argument --theta-col-deg: expected a finite number"),
    (["hunt", "--backend", "fcl", "--budget", "0"], "argument --budget: expected an integer >= 1"),
    (["properties", "--backend", "nope"], "--backend nope: name: unknown backend"),
    (["hunt", "--backend", "nope"], "--backend nope: name: unknown backend"),
    (["run", "--name", "<script>"], "--name '<script>': expected letters, digits"),
])
def test_bad_arguments_are_usage_errors(args, message):
    code, _, err = _run_cli(args)
    assert code == 2 and message in err and "Traceback" not in err


@pytest.mark.parametrize("command", [["accuracy"], ["dance", "--clip", "x"], ["properties", "--backend", "paper"]])
def test_out_pointing_at_a_file_is_refused_before_any_work(tmp_path, command):
    target = tmp_path / "a_file"
    target.write_text("keep me")
    code, _, err = _run_cli([*command, "--out", str(target / "sub")])
    assert code == 2 and "is a file, not a folder" in err
    assert target.read_text() == "keep me"


def test_quick_keeps_backends_named_on_the_command_line(tmp_path):
    path = _family(tmp_path)
    code, _, err = _run_cli(["accuracy", "--cases", str(path), "--backends", "paper", "coal-hull@fine", "--quick",
                             "--out", str(tmp_path / "acc"), "--workers", "1", "--no-progress"])
    assert code == 0, err
    assert {"paper", "coal-hull@fine"} <= set(pd.read_csv(tmp_path / "acc" / "accuracy.csv").backend)


def test_offline_never_downloads(tmp_path, monkeypatch):
    monkeypatch.setenv("SCABENCH_DATA", str(tmp_path / "no-data"))
    name = next(iter(load_clip_registry()))
    calls = []
    monkeypatch.setenv("SCABENCH_OFFLINE", "1")
    with pytest.raises(ClipNotFoundError, match="SCABENCH_OFFLINE is set"):
        clip_path(name, cache=tmp_path / "cache", downloader=lambda *a: calls.append(a))
    assert calls == []
    monkeypatch.delenv("SCABENCH_OFFLINE")
    code, _, err = _run_cli(["dance", "--clip", name, "--offline", "--out", str(tmp_path / "d")])
    assert code == 2 and "SCABENCH_OFFLINE is set" in err


# ---------------------------------------------------------------------------------------------
# Fuzz: mutated case files never give a traceback
# ---------------------------------------------------------------------------------------------

TOML_VALUES = st.sampled_from(["nan", "inf", "-1", "0", "1e6", "2.9", "true", '"text"', "[]", "{}", "1979-05-27",
                               "9" * 40, "9" * 400, '["far", "far"]', "[1, 2]", '"sphere"', "-0.0", "1e-300", "{ x = 1 }"])


@st.composite
def mutated_family(draw):
    lines = FAMILY.format(name="fuzz").splitlines()
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        action = draw(st.sampled_from(["value", "delete", "duplicate", "garbage"]))
        if action == "value" and "=" in lines[i]:
            key = lines[i].split("=", 1)[0]
            lines[i] = f"{key}= {draw(TOML_VALUES)}"
        elif action == "delete":
            del lines[i]
        elif action == "duplicate":
            lines.insert(i, lines[i])
        else:
            lines.insert(i, draw(st.text(max_size=12)))
        if not lines:
            break
    return "\n".join(lines) + "\n"


@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(text=mutated_family())
def test_mutated_case_files_give_exit_2_and_name_the_file_or_succeed(tmp_path_factory, text):
    folder = tmp_path_factory.mktemp("fuzz")
    path = folder / "fuzz.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    code, _, err = _run_cli(["accuracy", "--cases", str(path), "--backends", "reference", "--out",
                             str(folder / "acc"), "--workers", "1", "--no-progress", "--per-category", "1"])
    assert code in (0, 2), err
    assert "Traceback" not in err
    if code == 2:
        assert str(path) in err, err
