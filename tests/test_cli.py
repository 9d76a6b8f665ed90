"""The command line itself: the parser and its subcommands, ``--help``, what building the parser loads,
``scabench backends``, and usage errors (exit 2, one line). Bad values of the work commands' options are
in ``test_input_errors.py``; the runs in the tests of each stage."""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import signal
import subprocess
import sys

import pytest

from scabench import cli
from scabench.backends import BUILTIN_BACKENDS, TESSELLATED_BACKENDS, available_backends
from scabench.verify.defaults import ACCURACY_PEERS

COMMANDS = ("accuracy", "hunt", "properties", "dance", "run", "backends")
#: Modules that the parser and ``--help`` must not load (slow imports; collision libraries that may be missing).
HEAVY = ("numba", "pandas", "hypothesis", "fcl", "coal", "mujoco", "trimesh", "scipy", "matplotlib", "dask")


def _run_cli(args: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(args)
        except SystemExit as exc:  # argparse: --help and usage errors
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def test_the_parser_has_every_subcommand():
    parser = cli.build_parser()
    subs = _subcommands(parser)
    assert tuple(subs) == COMMANDS
    for name, sub in subs.items():
        assert sub.prog == f"scabench {name}"
        assert callable(sub.get_default("func"))
    minimal = {"accuracy": [], "hunt": ["--backend", "x"], "properties": ["--backend", "x"], "dance": ["--clip", "x"],
               "run": [], "backends": []}
    for name, extra in minimal.items():
        args = parser.parse_args([name, *extra])
        assert args.command == name and args.func is subs[name].get_default("func")


def test_defaults_of_the_work_commands():
    parser = cli.build_parser()
    acc = parser.parse_args(["accuracy"])
    assert (acc.out, acc.cases, acc.backends, acc.quick, acc.workers) == ("reports/accuracy", None, None, False, None)
    assert acc.call_timeout > 0 and acc.warm_up_timeout >= acc.call_timeout
    dance = parser.parse_args(["dance", "--clip", "c"])
    assert (dance.model, dance.theta_col_deg, dance.offline) == ("exact", 2.0, False)
    run = parser.parse_args(["run"])
    assert (run.out, run.name, run.seed, run.resume, run.force) == ("reports", "latest", 0, False, False)


def test_default_accuracy_backends_are_built_in_names():
    known = set(available_backends(levels=True))
    assert set(ACCURACY_PEERS) <= known
    assert len(set(ACCURACY_PEERS)) == len(ACCURACY_PEERS)


@pytest.mark.parametrize("command", [[], *([c] for c in COMMANDS)], ids=lambda c: " ".join(c) or "scabench")
def test_help_exits_0(command):
    code, out, err = _run_cli([*command, "--help"])
    assert code == 0 and err == ""
    assert out.startswith(f"usage: {' '.join(['scabench', *command])}")
    if not command:
        assert all(c in out for c in COMMANDS)


def test_parser_and_help_load_no_heavy_module():
    """In a fresh interpreter: the parser, every ``--help`` and the top-level help import none of :data:`HEAVY`."""
    code = (
        "import contextlib, io, json, sys\n"
        "from scabench import cli\n"
        "cli.build_parser()\n"
        f"for argv in [['--help']] + [[c, '--help'] for c in {list(COMMANDS)!r}]:\n"
        "    with contextlib.redirect_stdout(io.StringIO()):\n"
        "        try:\n"
        "            cli.main(argv)\n"
        "        except SystemExit as exc:\n"
        "            assert exc.code == 0, (argv, exc.code)\n"
        f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in {list(HEAVY)!r})))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == []


def test_backends_lists_every_built_in_backend():
    code, out, err = _run_cli(["backends"])
    assert code == 0, err
    lines = out.splitlines()
    assert len(lines) == len(BUILTIN_BACKENDS)
    status = available_backends()
    for line, name in zip(lines, status, strict=True):
        shown, state = line.split(None, 1)
        assert shown == name
        assert shown.split("@")[0] in BUILTIN_BACKENDS
        assert ("@" in shown) == (shown.split("@")[0] in TESSELLATED_BACKENDS)
        expected = status[name].version if status[name].available else f"unavailable: {status[name].reason}"
        assert state.strip() == expected
    assert [line.split()[0] for line in lines[:2]] == ["reference", "paper"]
    assert "unavailable" not in lines[0]  # the exact reference ships with scabench


@pytest.mark.parametrize("args, message", [
    (["accuracy", "--seed", "-1"], "scabench accuracy: error: argument --seed: expected an integer >= 0, got -1"),
    (["accuracy", "--workers", "two"], "scabench accuracy: error: argument --workers: expected an integer, got 'two'"),
    (["hunt", "--pair", "sphere-sphere"], "scabench hunt: error: the following arguments are required: --backend"),
    (["properties", "--backend", "paper", "--property", "nope"],
     "scabench properties: error: argument --property: invalid choice: 'nope'"),
    (["dance", "--clip", "x", "--model", "fast"], "scabench dance: error: argument --model: invalid choice: 'fast'"),
])
def test_usage_errors_exit_2_with_one_error_line(args, message):
    code, out, err = _run_cli(args)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert lines[0].startswith(f"usage: scabench {args[0]}")
    assert lines[-1].startswith(message)
    assert sum("error:" in line for line in lines) == 1 and "Traceback" not in err


def test_a_bad_pair_is_a_one_line_error():
    code, out, err = _run_cli(["hunt", "--backend", "reference", "--pair", "sphere-cone", "--no-save"])
    assert code == 2 and out == ""
    assert err.startswith("scabench: error: --pair sphere-cone: expected one of ") and err.count("\n") == 1


@pytest.mark.parametrize("args", [["nope"], ["Accuracy"], []], ids=["unknown", "capitalised", "none"])
def test_an_unknown_or_missing_command_exits_2(args):
    code, out, err = _run_cli(args)
    assert code == 2 and out == ""
    last = err.strip().splitlines()[-1]
    assert last.startswith("scabench: error: ")
    assert (f"invalid choice: {args[0]!r}" in last) if args else ("required: COMMAND" in last)


def test_main_restores_the_signal_handler_and_the_offline_switch(tmp_path, monkeypatch):
    from scabench.motion.data import OFFLINE_ENV_VAR

    monkeypatch.delenv(OFFLINE_ENV_VAR, raising=False)
    monkeypatch.setenv("SCABENCH_DATA", str(tmp_path / "no-data"))
    before = signal.getsignal(signal.SIGTERM)
    code, _, err = _run_cli(["dance", "--clip", "no_such_clip", "--offline", "--out", str(tmp_path / "d")])
    assert code == 2 and err.startswith("scabench: error: ") and "Traceback" not in err
    assert OFFLINE_ENV_VAR not in os.environ
    assert signal.getsignal(signal.SIGTERM) is before
    monkeypatch.setenv(OFFLINE_ENV_VAR, "0")
    _run_cli(["dance", "--clip", "no_such_clip", "--offline", "--out", str(tmp_path / "d")])
    assert os.environ[OFFLINE_ENV_VAR] == "0"
    assert list(tmp_path.iterdir()) == []  # nothing written for a clip that is not there
