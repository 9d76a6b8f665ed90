"""One run per report folder: a lock file holding the pid and start time of the run that owns it.

``<folder>/.scabench.runs.lock`` is created exclusively when a run starts and removed when it ends. A
second run of the same folder (``--resume`` and ``--force`` included) is refused while the holder
lives; the lock of a run that was killed (its pid gone, or now another process's) is taken over.
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

from scabench.runs.lifecycle import pid_alive

__all__ = ["FolderLock", "FolderBusy", "LOCK_NAME"]

LOCK_NAME = ".scabench.runs.lock"


class FolderBusy(ValueError):
    """Another live run holds the folder's lock."""


def _start_ticks(pid: int) -> int | None:
    """The process's start time in clock ticks since boot (Linux), to tell a reused pid apart."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return int(fh.read().rsplit(b")", 1)[1].split()[19])
    except (OSError, IndexError, ValueError):
        return None


#: A lock file younger than this with no readable record is being written by another run (seconds).
_WRITE_GRACE_S = 5.0


def _age_s(path: Path) -> float:
    try:
        return time.time() - path.stat().st_mtime
    except OSError:
        return float("inf")


def _holder_alive(holder: dict) -> bool:
    pid = holder.get("pid")
    if not isinstance(pid, int) or holder.get("host") != socket.gethostname():
        return isinstance(pid, int)  # another machine's run (a shared folder): assume it lives
    if not pid_alive(pid):
        return False
    ticks = holder.get("start_ticks")
    return ticks is None or _start_ticks(pid) in (None, ticks)


class FolderLock:
    """Exclusive use of a folder by this process; use as a context manager.

    Parameters
    ----------
    folder : path
        Created if missing.

    Raises
    ------
    FolderBusy
        On entry, if a live process holds the lock (the message names its pid and start time).
    """

    def __init__(self, folder: str | os.PathLike):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.held = False

    def __enter__(self) -> FolderLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def acquire(self) -> None:
        try:
            self._acquire()
        except FolderBusy:
            raise
        except OSError as exc:
            raise ValueError(f"{self.folder}: cannot be written ({exc.strerror or exc})") from None

    def _acquire(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        record = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                  "start_ticks": _start_ticks(os.getpid())}
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                holder = self.holder()
                if holder is None and _age_s(self.path) < _WRITE_GRACE_S:  # being written by a starting run
                    holder = {"pid": "?", "started": "just now"}
                if holder is not None and (holder["pid"] == "?" or _holder_alive(holder)):
                    raise FolderBusy(f"{self.folder}: in use by another scabench run (pid {holder['pid']}, started "
                                     f"{holder.get('started', '?')}); wait for it to finish or stop it") from None
                self.path.unlink(missing_ok=True)  # a killed run's lock
                continue
            with os.fdopen(fd, "w") as fh:
                json.dump(record, fh)
            self.held = True
            return
        raise FolderBusy(f"{self.folder}: could not take {LOCK_NAME} (another run is starting)")

    def holder(self) -> dict | None:
        """The lock's record, or None if it is missing or unreadable (a run killed while writing it)."""
        try:
            holder = json.loads(self.path.read_text())
        except (OSError, ValueError):
            return None
        return holder if isinstance(holder, dict) else None

    def release(self) -> None:
        if self.held:
            holder = self.holder()
            if holder is None or holder.get("pid") == os.getpid():
                self.path.unlink(missing_ok=True)
            self.held = False
