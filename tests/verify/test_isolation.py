"""A user's backend cannot take a run down: a raise, a wrong type, a NaN, a hang or a crash of the
worker is a finding row of ``accuracy``, ``hunt`` and ``properties``, and the run goes on; a module or
factory that raises is a one-line error (exit 2). Workers do not outlive their parent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import pytest
from cli_runs import OVERLAPPING_SPECIAL, TINY_FAMILY, run_cli

from scabench.runs.lifecycle import make_temp_folder, pid_alive

PLUGIN = '''\
import functools
import math
import os
import signal
import time

import reference_impl as ri


class Misbehaving:
    version = "1"

    def __init__(self, mode):
        self.mode = mode
        self.name = f"bad-{mode}"

    def supports(self, kind_a, kind_b):
        return True

    def distance(self, A, B):
        if self.mode == "raises":
            raise RuntimeError("the plugin gave up")
        if self.mode == "string":
            return "far away"
        if self.mode == "hangs":
            if os.environ.get("HANG_PID_FILE"):
                with open(os.environ["HANG_PID_FILE"], "w") as fh:
                    fh.write(str(os.getpid()))
            time.sleep(3600)
        if self.mode == "crashes":
            os.kill(os.getpid(), signal.SIGSEGV)
        r = ri.signed_distance(A, B)
        return ri.DistanceResult(math.nan, r.point_a, r.point_b, r.normal)


raises = functools.partial(Misbehaving, "raises")
string = functools.partial(Misbehaving, "string")
nan = functools.partial(Misbehaving, "nan")
hangs = functools.partial(Misbehaving, "hangs")
crashes = functools.partial(Misbehaving, "crashes")


def factory_raises():
    raise RuntimeError("no licence")
'''


#: Short limits so the hanging plugin costs seconds (the watched worker is killed after them).
LIMITS = ["--call-timeout", "1", "--warm-up-timeout", "2"]
EXPECTED_STATUS = {"raises": "error", "string": "error", "nan": "error", "hangs": "timeout", "crashes": "crash"}


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    folder = tmp_path / "plugins"
    folder.mkdir()
    (folder / "misbehaving_plugin.py").write_text(PLUGIN)
    (folder / "broken_on_import.py").write_text("1 / 0\n")
    monkeypatch.syspath_prepend(str(folder))
    return folder




def test_accuracy_turns_every_misbehaviour_into_rows(plugin, tmp_path):
    family = tmp_path / "tiny.toml"
    family.write_text(TINY_FAMILY + OVERLAPPING_SPECIAL)
    backends = [f"misbehaving_plugin:{mode}" for mode in EXPECTED_STATUS]
    code, out, err = run_cli(["accuracy", "--cases", str(family), "--backends", *backends, "--out",
                               str(tmp_path / "acc"), "--workers", "1", "--no-progress", *LIMITS])
    assert code == 0, err
    assert "Traceback" not in err
    rows = pd.read_csv(tmp_path / "acc" / "accuracy.csv")
    for mode, status in EXPECTED_STATUS.items():
        mine = rows[rows.backend == f"bad-{mode}"]
        assert len(mine) == 2 and set(mine.status) == {status}, (mode, mine[["status", "reason"]])
    reasons = rows.set_index("backend")["reason"]
    assert "the plugin gave up" in reasons["bad-raises"].iloc[0]
    assert "returned str" in reasons["bad-string"].iloc[0]
    assert "non-finite" in reasons["bad-nan"].iloc[0]
    assert set(rows[rows.backend == "reference"].status) == {"ok"}


@pytest.mark.parametrize("spec, message", [
    ("broken_on_import:make", "importing 'broken_on_import' raised ZeroDivisionError"),
    ("misbehaving_plugin:factory_raises", "the factory raised RuntimeError: no licence"),
])
@pytest.mark.parametrize("command", ["accuracy", "hunt", "properties"])
def test_a_plugin_that_raises_on_load_is_a_usage_error(plugin, tmp_path, command, spec, message):
    flag = "--backends" if command == "accuracy" else "--backend"
    code, _, err = run_cli([command, flag, spec, "--no-save" if command != "accuracy" else "--no-progress"]
                            + (["--out", str(tmp_path / "x")] if command != "hunt" else []))
    assert code == 2
    assert message in err and "Traceback" not in err


@pytest.mark.parametrize("mode, status", [("raises", "error"), ("hangs", "timeout"), ("crashes", "crash")])
def test_hunt_records_a_failing_backend_as_a_finding(plugin, tmp_path, mode, status):
    found = tmp_path / "found"
    code, out, err = run_cli(["hunt", "--backend", f"misbehaving_plugin:{mode}", "--pair", "sphere-sphere",
                               "--budget", "5", "--found-dir", str(found), *LIMITS])
    assert code == 0, err
    assert "Traceback" not in err
    assert status in out
    saved = list(found.rglob("*.toml"))
    assert saved, "the failing query's input is saved"
    assert any(f'finding = "{status}"' in p.read_text() for p in saved)


@pytest.mark.parametrize("mode, status", [("raises", "error"), ("hangs", "hung")])
def test_properties_record_a_failing_backend_as_a_failed_property(plugin, tmp_path, mode, status):
    code, out, err = run_cli(["properties", "--backend", f"misbehaving_plugin:{mode}", "--pair", "sphere-sphere",
                               "--property", "symmetry", "--budget", "3", "--no-save", "--no-progress",
                               "--out", str(tmp_path / "props"), *LIMITS])
    assert code == 1, err
    assert "Traceback" not in err
    table = pd.read_csv(tmp_path / "props" / "properties.csv")
    assert list(table.status) == [status]


def test_temp_folders_of_dead_processes_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True)
    pid = int(dead.stdout)
    assert not pid_alive(pid)
    prefix = f"scabench-test-{os.getpid()}-"
    import tempfile

    stale = Path(tempfile.gettempdir()) / f"{prefix}{pid}-abc"
    stale.mkdir()
    mine = Path(make_temp_folder(prefix))
    try:
        assert not stale.exists() and mine.is_dir()
    finally:
        mine.rmdir()


#: A script whose two pool workers write their pids and then hang; the parent is killed with SIGKILL.
ORPHAN_SCRIPT = textwrap.dedent("""\
    import os
    import sys
    import time
    from pathlib import Path
    import pandas as pd
    from scabench.runs.units import Unit, run_units

    def stuck(folder, i):
        Path(folder, f"worker{i}.pid").write_text(str(os.getpid()))
        time.sleep(3600)
        return pd.DataFrame()

    if __name__ == "__main__":
        folder = sys.argv[1]
        run_units([Unit("t", f"u{i}", stuck, {"folder": folder, "i": i}) for i in range(2)], Path(folder) / "out",
                  workers=2, progress=False)
""")
#: How long the kill test waits for the workers to start and, after the kill, to go (seconds); generous,
#: polled: a loaded machine only makes it slower.
ORPHAN_WAIT_S = 120


def _wait_for(condition, what: str) -> None:
    deadline = time.monotonic() + ORPHAN_WAIT_S
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"gave up waiting ({ORPHAN_WAIT_S} s) for {what}")
        time.sleep(0.2)


def test_pool_workers_do_not_outlive_a_killed_parent(tmp_path):
    script = tmp_path / "stuck_run.py"
    script.write_text(ORPHAN_SCRIPT)
    parent = subprocess.Popen([sys.executable, str(script), str(tmp_path)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        pid_files = [tmp_path / f"worker{i}.pid" for i in range(2)]
        _wait_for(lambda: all(p.exists() and p.read_text() for p in pid_files), "both workers to start")
        workers = [int(p.read_text()) for p in pid_files]
        assert all(pid_alive(w) for w in workers)
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        _wait_for(lambda: not any(pid_alive(w) for w in workers), "the workers to exit after their parent")
    finally:
        if parent.poll() is None:
            parent.kill()


def test_sigterm_stops_the_watched_worker_and_removes_its_folder(plugin, tmp_path):
    """``properties`` on a backend that hangs, terminated while its worker is stuck in a query."""
    pid_file = tmp_path / "worker.pid"
    env = {**os.environ, "HANG_PID_FILE": str(pid_file),
           "PYTHONPATH": os.pathsep.join([str(plugin), os.environ.get("PYTHONPATH", "")])}
    parent = subprocess.Popen([sys.executable, "-m", "scabench.cli", "properties", "--backend",
                               "misbehaving_plugin:hangs", "--pair", "sphere-sphere", "--property", "symmetry",
                               "--no-save", "--no-progress", "--out", str(tmp_path / "props"),
                               "--call-timeout", "600", "--warm-up-timeout", "600"],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: pid_file.exists() and pid_file.read_text(), "the worker to hang")
        worker = int(pid_file.read_text())
        import tempfile

        folders = list(Path(tempfile.gettempdir()).glob(f"scabench-watchdog-{parent.pid}-*"))
        assert folders, "the watched worker's folder exists while it runs"
        parent.send_signal(signal.SIGTERM)
        _, err = parent.communicate(timeout=ORPHAN_WAIT_S)
        assert parent.returncode == 143 and "terminated" in err and "Traceback" not in err
        _wait_for(lambda: not pid_alive(worker), "the worker to exit")
        assert not any(f.exists() for f in folders)
    finally:
        if parent.poll() is None:
            parent.kill()


def test_a_plugin_found_in_the_working_directory_leaves_sys_path_as_it_was(tmp_path, monkeypatch):
    from scabench.backends import get_backend

    (tmp_path / "cwd_plugin.py").write_text(PLUGIN)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    monkeypatch.delitem(sys.modules, "cwd_plugin", raising=False)
    before = list(sys.path)
    assert get_backend("cwd_plugin:raises").name == "bad-raises"
    assert sys.path == before


def crashing_unit(value: int) -> pd.DataFrame:
    """A unit whose process dies (a library's segfault) for value 0."""
    if value == 0:
        os.kill(os.getpid(), signal.SIGSEGV)
    return pd.DataFrame({"value": [value]})


def test_a_unit_that_crashes_its_pool_worker_is_a_failure_not_an_exception(tmp_path):
    from scabench.runs.units import Unit, run_units

    failures: list = []
    units = [Unit("t", f"u{i}", crashing_unit, {"value": i}) for i in range(2)]
    frames = run_units(units, tmp_path, workers=2, progress=False, failures=failures)
    assert "u0" in {f.key for f in failures}
    assert "u0" not in frames
    assert all("BrokenProcessPool" in f.error or "terminated abruptly" in f.error for f in failures)
