"""Worker processes that die with their parent, and temporary folders that do not outlive their run.

A worker (a unit pool's, a watched backend's) calls :func:`die_with_parent` first: on Linux the
kernel sends it SIGKILL when its parent dies (``PR_SET_PDEATHSIG``), and on every platform a daemon
thread checks once a second that the parent is still the one that started it, and exits otherwise.
So a run killed with SIGKILL leaves no worker behind, even one stuck in a library call. The worker
also gets the default SIGTERM action back (the parent's handler unwinds the parent only) and no
faulthandler dump (its crash is the parent's to report).

Temporary folders are named ``<prefix><pid>-<random>``: :func:`make_temp_folder` removes those of
processes that no longer exist before making its own, so a folder left by a killed run is removed
by the next one.
"""

from __future__ import annotations

import faulthandler
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

__all__ = ["die_with_parent", "make_temp_folder", "pid_alive", "PARENT_CHECK_S"]

#: How often a worker checks that its parent is alive (seconds).
PARENT_CHECK_S = 1.0
_PR_SET_PDEATHSIG = 1


def pid_alive(pid: int) -> bool:
    """Whether a process with this id exists (zombies count as gone on Linux)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except (OSError, IndexError):
        return True


def die_with_parent(parent_pid: int | None = None) -> None:
    """Make this process exit when ``parent_pid`` (default: its current parent) dies."""
    parent = os.getppid() if parent_pid is None else parent_pid
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler: terminate() must end a worker
    faulthandler.disable()  # a worker's crash is the parent's finding, not a dump on the user's terminal
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(PARENT_CHECK_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="scabench-parent-check", daemon=True).start()


def make_temp_folder(prefix: str) -> str:
    """A new temporary folder ``<tmp>/<prefix><pid>-<random>``; first removes those of dead processes."""
    root = Path(tempfile.gettempdir())
    for stale in root.glob(f"{prefix}*"):
        pid = stale.name[len(prefix):].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not pid_alive(int(pid)) and stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)
    return tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}-")
