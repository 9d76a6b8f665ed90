"""``scabench run`` and its report folder: one run per folder (a lock), ``--resume`` and ``--force``
only on report folders, and unusable ``--out`` folders refused before any work."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from cli_runs import quick_run_args, run_cli
from clips import short_clip

from scabench.motion.dance_units import clip_label
from scabench.runs.lock import LOCK_NAME, FolderBusy, FolderLock

#: How long to wait for the lock-holding helper process to start (seconds); polled, generous.
HELPER_START_S = 120
HOLDER = ("import sys, time\nfrom scabench.runs.lock import FolderLock\nFolderLock(sys.argv[1]).acquire()\n"
          "print('held', flush=True)\ntime.sleep(600)\n")






@pytest.mark.parametrize("flag", ["--resume", "--force"])
def test_resume_and_force_leave_a_folder_that_is_not_a_report_alone(tmp_path, flag):
    draft = tmp_path / "victim" / "notes" / ".draft.tmp"
    draft.parent.mkdir(parents=True)
    draft.write_text("my notes")
    code, _, err = run_cli(quick_run_args(tmp_path, "victim", flag))
    assert code == 2
    assert "not a scabench report" in err and flag in err
    assert draft.read_text() == "my notes"
    assert sorted(p.name for p in (tmp_path / "victim").iterdir()) == ["notes"]


@pytest.fixture
def held(tmp_path):
    """A report folder whose lock is held by another live process."""
    folder = tmp_path / "busy"
    (folder / "units").mkdir(parents=True)
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(folder)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        yield folder, holder.pid
    finally:
        holder.kill()
        holder.wait(timeout=HELPER_START_S)


@pytest.mark.parametrize("extra", [(), ("--resume",), ("--force",)])
def test_a_folder_in_use_by_a_live_run_is_refused(tmp_path, held, extra):
    folder, pid = held
    code, _, err = run_cli(quick_run_args(tmp_path, "busy", *extra))
    assert code == 2
    assert f"in use by another scabench run (pid {pid}" in err
    assert (folder / "units").is_dir(), "--force did not delete the live run's folder"
    assert json.loads((folder / LOCK_NAME).read_text())["pid"] == pid


def test_the_lock_of_a_killed_run_is_taken_over_and_released(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True,
                          check=True)
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": int(dead.stdout), "host": os.uname().nodename,
                                                  "started": "earlier"}))
    with FolderLock(tmp_path):
        assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == os.getpid()
        with pytest.raises(FolderBusy, match=f"pid {os.getpid()}"):
            FolderLock(tmp_path).acquire()
    assert not (tmp_path / LOCK_NAME).exists()


def test_out_pointing_at_a_file_is_a_usage_error(tmp_path):
    target = tmp_path / "a_file"
    target.write_text("not a folder")
    code, _, err = run_cli(quick_run_args(target, "x"))
    assert code == 2 and "is a file, not a folder" in err and "Traceback" not in err
    assert target.read_text() == "not a folder"


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write into a read-only folder")
def test_a_read_only_out_is_refused_before_any_work(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        code, _, err = run_cli(quick_run_args(folder, "x", "--resume"))
    finally:
        folder.chmod(0o700)
    assert code == 2 and "is not writable" in err


@pytest.mark.parametrize("clip, label", [
    ("../../walk30", "walk30"), ("x/walk.BVH", "walk"), ("a b/Tänzer.bvh", "T_nzer"), ("..", "clip"),
    ("cmu_131_01_start_walk_stop", "cmu_131_01_start_walk_stop"),
])
def test_clip_labels_are_plain_folder_names(clip, label):
    assert clip_label(clip) == label


def test_dance_outputs_stay_under_out_whatever_the_clip_path(tmp_path, monkeypatch):
    work = tmp_path / "work"
    short_clip(20, work / "x" / "walk.BVH")
    short_clip(20, tmp_path / "walk30")
    monkeypatch.chdir(work)
    for clip in ("x/walk.BVH", "../walk30"):
        code, _, err = run_cli(["dance", "--clip", clip, "--variants", "none", "--out", "out"])
        assert code == 0, err
    assert (work / "out" / "walk" / "exact" / "metrics.json").is_file()
    assert (work / "out" / "walk30" / "exact" / "metrics.json").is_file()
    assert sorted(p.name for p in work.iterdir()) == ["out", "x"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk30", "work"]
