"""Backend queries that may never return: a worker process watched per call.

A peer library can loop forever inside one query, in C, where the process that made the call
cannot interrupt it. Two arrangements:

- :class:`Watchdog` (the property runner): the whole check runs in a worker that announces every
  backend call to the parent first; a call still running after ``call_timeout_s`` has its input
  read back, the worker is killed and the caller gets ``("hung", (A, B))``, to record and to avoid
  on a rerun of the seeded search (:class:`KnownHang`).
- :class:`RemoteBackend` (the hunter, the accuracy runner's user backends and replays): only each
  ``distance`` call goes to a worker, answered within ``call_timeout_s`` or abandoned with
  :class:`QueryTimeout` (the worker is then replaced).

The first queries of each pair type get ``warm_up_timeout_s`` (default :data:`WARM_UP_TIMEOUT_S`).
Workers are forked where possible, else spawned, and die with their parent. Details: docs/verification.md#watched-worker
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import shutil
import time
from collections.abc import Callable

import numpy as np

import reference_impl as ri
from scabench.backends import get_backend
from scabench.verify.defaults import DEFAULT_CALL_TIMEOUT_S, WARM_UP_TIMEOUT_S

__all__ = [
    "DEFAULT_CALL_TIMEOUT_S",
    "WARM_UP_TIMEOUT_S",
    "KnownHang",
    "QueryFailure",
    "QueryTimeout",
    "QueryCrashed",
    "QueryError",
    "RemoteBackend",
    "Heartbeat",
    "WatchedBackend",
    "Watchdog",
    "check_call_timeout",
    "warm_up",
]

#: Prefix of the watched worker's temporary folder (followed by the parent's pid).
TEMP_PREFIX = "scabench-watchdog-"
#: Size and centre distance of the warm-up shapes (metres): well separated, nothing degenerate.
WARM_UP_SIZE_M = 0.1
WARM_UP_GAP_M = 1.0
#: How often the parent polls its worker (seconds).
_POLL_S = 0.2
#: How long a worker is given to exit before it is killed (seconds).
_KILL_WAIT_S = 5.0


def _ask_to_exit(process, conn) -> None:
    """Ask a live worker to stop (``None`` on its pipe) and give it time to."""
    if process is not None and process.is_alive():
        try:
            conn.send(None)
            process.join(timeout=_KILL_WAIT_S)
        except OSError:
            pass


def _terminate(process) -> None:
    """Terminate a worker process (kill it if it does not stop); nothing if it never started."""
    if process is None or process.pid is None:
        return
    process.terminate()
    process.join(timeout=_KILL_WAIT_S)
    if process.is_alive():
        process.kill()
        process.join()


class KnownHang(Exception):
    """Raised instead of repeating a query that never returned in an earlier worker."""


def check_call_timeout(call_timeout_s, name: str = "call_timeout_s") -> float:
    """Validate a per-call timeout (seconds)."""
    if isinstance(call_timeout_s, bool) or not isinstance(call_timeout_s, (int, float)) \
            or not (np.isfinite(call_timeout_s) and call_timeout_s > 0):
        raise ValueError(f"{name}: expected a positive number of seconds, got {call_timeout_s!r}")
    return float(call_timeout_s)


def _precompile() -> None:
    """Compile the reference kernels here, so that forked workers inherit them."""
    from scabench.runs.warm_up import warm_up_kernels

    warm_up_kernels()


class Heartbeat:
    """Written by the worker before every backend call: by when it must return, and its input.

    Parameters
    ----------
    stamp : multiprocessing.Value
        Shared double: the wall-clock deadline of the running call, 0 when none is running.
    path : str
        File the running call's input ``(A, B)`` is pickled to.
    call_timeout_s : float
    """

    def __init__(self, stamp, path: str, call_timeout_s: float):
        self.stamp = stamp
        self.path = path
        self.allowed_s = call_timeout_s

    def beat(self, A, B) -> None:
        tmp = f"{self.path}.tmp"
        with open(tmp, "wb") as handle:
            pickle.dump((A, B), handle)
        os.replace(tmp, self.path)
        self.stamp.value = time.time() + self.allowed_s

    def clear(self) -> None:
        self.stamp.value = 0.0


class WatchedBackend:
    """A backend whose every ``distance`` call is announced to the watchdog.

    Attributes
    ----------
    avoid : list of (Shape, Shape)
        Inputs on which a query never returned; calling them again raises :class:`KnownHang`.
    """

    def __init__(self, inner, heartbeat: Heartbeat):
        self.inner = inner
        self.heartbeat = heartbeat
        self.avoid: list = []
        self.name = inner.name
        self.version = inner.version

    @property
    def info(self):
        return getattr(self.inner, "info", None)

    def supports(self, kind_a, kind_b):
        return self.inner.supports(kind_a, kind_b)

    def pair_info(self, A, B):
        fn = getattr(self.inner, "pair_info", None)
        return fn(A, B) if callable(fn) else None

    def distance(self, A, B):
        for a, b in self.avoid:
            if A == a and B == b:
                raise KnownHang(f"{self.name} did not return on this input before; not called again")
        self.heartbeat.beat(A, B)
        try:
            return self.inner.distance(A, B)
        finally:
            self.heartbeat.clear()


def _warm_shape(kind: str, center) -> ri.Shape:
    """A plain body-sized shape of ``kind`` centred at ``center``."""
    size = WARM_UP_SIZE_M
    center = np.asarray(center, dtype=np.float64)
    if kind == "sphere":
        return ri.Sphere(center, size)
    if kind == "capsule":
        return ri.Capsule(center - [0.0, 0.0, size], center + [0.0, 0.0, size], size)
    if kind == "ellipsoid":
        return ri.Ellipsoid(center, np.eye(3), [size, 0.5 * size, 0.75 * size])
    return ri.EllipticalCapsule(center, np.eye(3), [size, 0.5 * size, 0.75 * size], size)


def warm_up(backend, pair, heartbeat: Heartbeat | None = None, warm_up_timeout_s: float = WARM_UP_TIMEOUT_S) -> None:
    """First calls of a pair type (both orders, and against a sphere for the zero-length capsule
    property), on well-separated shapes, under the warm-up deadline.

    A backend's first call of each pair type (library start-up, a JIT compilation) can take longer
    than ``call_timeout_s`` and must not be reported as a hang.
    """
    allowed = None
    if heartbeat is not None:
        allowed, heartbeat.allowed_s = heartbeat.allowed_s, warm_up_timeout_s
    try:
        A = _warm_shape(pair[0], [0.0, 0.0, 0.0])
        B = _warm_shape(pair[1], [WARM_UP_GAP_M, 0.0, 0.0])
        shapes = [(A, B), (B, A)]
        if "capsule" in pair:
            shapes += [(_warm_shape("sphere", [0.0, 0.0, 0.0]), B),
                       (A, _warm_shape("sphere", [WARM_UP_GAP_M, 0.0, 0.0]))]
        for X, Y in shapes:
            if backend.supports(X.kind, Y.kind):
                backend.distance(X, Y)
                ri.signed_distance(X, Y)  # the exact reference the hunter compares with
    finally:
        if heartbeat is not None:
            heartbeat.allowed_s = allowed


def _worker(conn, stamp, path: str, call_timeout_s: float, warm_up_timeout_s: float, parent: int) -> None:
    from scabench.runs.lifecycle import die_with_parent

    die_with_parent(parent)
    heartbeat = Heartbeat(stamp, path, call_timeout_s)
    backends: dict = {}
    warm: set = set()
    while True:
        task = conn.recv()
        if task is None:
            return
        try:
            name, pair = task["backend_name"], tuple(task["pair"])
            if name not in backends:
                backends[name] = WatchedBackend(get_backend(name), heartbeat)
            backend = backends[name]
            backend.avoid = list(task["avoid"])
            if (name, pair) not in warm:
                warm.add((name, pair))
                try:
                    warm_up(backend, pair, heartbeat, warm_up_timeout_s)
                except Exception:  # noqa: S110 - the checked queries raise it again, as findings
                    pass
            conn.send(("ok", task["func"](**task["kwargs"], backend=backend)))
        except Exception as exc:
            conn.send(("error", f"{type(exc).__name__}: {exc}"))


class Watchdog:
    """Runs tasks in one worker process and replaces it when a backend call hangs or it dies.

    Parameters
    ----------
    call_timeout_s : float
        A single backend call still running after this long (seconds) is abandoned.
    warm_up_timeout_s : float
        The same for the warm-up calls of each pair type.

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, call_timeout_s: float = DEFAULT_CALL_TIMEOUT_S, warm_up_timeout_s: float = WARM_UP_TIMEOUT_S):
        from scabench.runs.lifecycle import make_temp_folder

        self.call_timeout_s = check_call_timeout(call_timeout_s)
        self.warm_up_timeout_s = check_call_timeout(warm_up_timeout_s, "warm_up_timeout_s")
        # fork (POSIX) inherits the compiled kernels and needs no ``__main__`` guard in user scripts
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        self.ctx = multiprocessing.get_context(method)
        self.folder = make_temp_folder(TEMP_PREFIX)
        self.path = os.path.join(self.folder, "current_call.pkl")
        self.process = None

    def __enter__(self) -> Watchdog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _start(self):
        self.stamp = self.ctx.Value("d", 0.0, lock=False)
        self.conn, child = self.ctx.Pipe()
        if self.ctx.get_start_method() == "fork":
            _precompile()
        self.process = self.ctx.Process(target=_worker, daemon=True, args=(
            child, self.stamp, self.path, self.call_timeout_s, self.warm_up_timeout_s, os.getpid()))
        self.process.start()
        child.close()

    def _kill(self):
        process, self.process = self.process, None
        _terminate(process)

    def run(self, backend_name: str, pair: tuple[str, str], func: Callable, kwargs: dict,
            avoid: list | None = None) -> tuple[str, object]:
        """Call ``func(**kwargs, backend=<watched backend_name>)`` in the worker.

        Parameters
        ----------
        backend_name : str
            Built in the worker with :func:`scabench.backends.get_backend` (once per worker).
        pair : (str, str)
            The pair type warmed up before the first task on it.
        func : callable
            A top-level (picklable) function taking ``backend=``.
        kwargs : dict
            Its other (picklable) arguments.
        avoid : list of (Shape, Shape), optional
            Inputs not to query again (:class:`KnownHang` is raised instead).

        Returns
        -------
        (status, payload)
            ``("ok", value)``, ``("error", message)`` (``func`` raised), ``("hung", (A, B) or None)``
            (a call did not return within ``call_timeout_s``; its input if it could be read back)
            or ``("crashed", exit_code)`` (the worker died).
        """
        if self.process is None or not self.process.is_alive():
            self._start()
        self.stamp.value = 0.0
        self.conn.send({"backend_name": backend_name, "pair": tuple(pair), "func": func, "kwargs": kwargs,
                        "avoid": list(avoid or [])})
        while True:
            try:
                if self.conn.poll(_POLL_S):
                    return self.conn.recv()
            except (EOFError, OSError):  # the worker died mid-message
                pass
            if not self.process.is_alive():
                code = self.process.exitcode
                self._kill()
                return "crashed", code
            deadline = self.stamp.value
            if deadline > 0.0 and time.time() > deadline:
                shapes = None
                try:
                    with open(self.path, "rb") as handle:
                        shapes = pickle.load(handle)
                except (OSError, EOFError, pickle.UnpicklingError):
                    pass
                self._kill()
                return "hung", shapes

    def close(self):
        """Stop the worker and remove its folder."""
        _ask_to_exit(self.process, self.conn)
        self._kill()
        shutil.rmtree(self.folder, ignore_errors=True)


# ------------------------------------------------------------------------------------------
# One query at a time in a worker: RemoteBackend
# ------------------------------------------------------------------------------------------


class QueryFailure(Exception):
    """A backend query that did not come back from the worker; its input is kept.

    Attributes
    ----------
    backend : str
    a, b : Shape
        The input of the query.
    finding : str
        ``"timeout"`` or ``"crash"``.
    """

    finding = ""

    def __init__(self, message: str, backend: str, a, b):
        super().__init__(message)
        self.backend = backend
        self.a = a
        self.b = b


class QueryTimeout(QueryFailure):
    """The query was still running after the call timeout; the worker was killed."""

    finding = "timeout"


class QueryCrashed(QueryFailure):
    """The worker process died inside the query."""

    finding = "crash"


class QueryError(QueryFailure):
    """The backend raised, or returned something that is not a result (a string, a NaN)."""

    finding = "error"


def _query_worker(conn, backend_name: str, parent: int) -> None:
    from scabench.runs.lifecycle import die_with_parent

    die_with_parent(parent)
    backend = get_backend(backend_name)
    while True:
        task = conn.recv()
        if task is None:
            return
        try:
            conn.send(("ok", backend.distance(*task)))
        except Exception as exc:
            try:
                conn.send(("error", exc))
            except Exception:  # an exception that does not pickle
                conn.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))


class RemoteBackend:
    """A backend whose ``distance`` runs in a worker process, with a time limit per call.

    Everything else (``name``, ``version``, ``info``, ``supports``, ``pair_info``) is answered by a
    copy built in this process, which never queries the library.

    Parameters
    ----------
    backend_name : str
        A name :func:`scabench.backends.get_backend` accepts (built-in or ``package.module:factory``).
    call_timeout_s : float
        A ``distance`` call not answered within this long (seconds) raises :class:`QueryTimeout`
        and the worker is replaced by a fresh one on the next call.
    warm_up_timeout_s : float
        The same for the warm-up calls.

    Notes
    -----
    The first call of each ordered pair of shape kinds in a worker is preceded by warm-up calls on
    plain, well-separated shapes with ``warm_up_timeout_s`` (library start-up is not a hang). A
    warm-up call that does not return makes every later query of that pair type raise
    :class:`QueryTimeout` at once. Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, backend_name: str, call_timeout_s: float = DEFAULT_CALL_TIMEOUT_S,
                 warm_up_timeout_s: float = WARM_UP_TIMEOUT_S):
        self.call_timeout_s = check_call_timeout(call_timeout_s)
        self.warm_up_timeout_s = check_call_timeout(warm_up_timeout_s, "warm_up_timeout_s")
        self.warm_up_failed: dict = {}
        self.backend_name = backend_name
        self.local = get_backend(backend_name)  # fails early on an unknown or unavailable backend
        self.name = self.local.name
        self.version = self.local.version
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        self.ctx = multiprocessing.get_context(method)
        self.process = None
        self.conn = None
        self.warm: set = set()
        self.restarts = 0

    @property
    def info(self):
        return getattr(self.local, "info", None)

    def supports(self, kind_a, kind_b) -> bool:
        return self.local.supports(kind_a, kind_b)

    def pair_info(self, A, B):
        fn = getattr(self.local, "pair_info", None)
        return fn(A, B) if callable(fn) else None

    def __enter__(self) -> RemoteBackend:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _start(self) -> None:
        self.conn, child = self.ctx.Pipe()
        if self.ctx.get_start_method() == "fork":
            _precompile()
        self.process = self.ctx.Process(target=_query_worker, args=(child, self.backend_name, os.getpid()),
                                        daemon=True)
        self.process.start()
        child.close()
        self.warm = set()

    def _kill(self) -> None:
        process, self.process = self.process, None
        if self.conn is not None:
            self.conn.close()
            self.conn = None
        _terminate(process)

    def _call(self, A, B, timeout_s: float):
        if self.process is None or not self.process.is_alive():
            if self.process is not None:
                self.restarts += 1
            self._kill()
            self._start()
        try:
            self.conn.send((A, B))
            ready = self.conn.poll(timeout_s)
            if ready:
                status, payload = self.conn.recv()
        except (EOFError, OSError, BrokenPipeError):
            code = self.process.exitcode if self.process is not None else None
            self._kill()
            raise QueryCrashed(f"{self.name}: the worker died inside the query (exit code {code})",
                               self.name, A, B) from None
        if not ready:
            self._kill()
            self.restarts += 1
            raise QueryTimeout(f"{self.name}: the query did not return within {timeout_s:g} s", self.name, A, B)
        if status == "error":
            raise payload
        return payload

    def distance(self, A, B):
        """Signed distance from the worker.

        Raises
        ------
        QueryTimeout
            No answer within ``call_timeout_s`` (the worker is replaced).
        QueryCrashed
            The worker died inside the query.
        """
        kinds = (A.kind, B.kind)
        if kinds in self.warm_up_failed:
            raise type(self.warm_up_failed[kinds])(str(self.warm_up_failed[kinds]), self.name, A, B)
        if kinds not in self.warm:
            for X, Y in _warm_pairs(kinds):
                if not self.local.supports(X.kind, Y.kind):
                    continue
                try:
                    self._call(X, Y, self.warm_up_timeout_s)
                except QueryFailure as exc:
                    self.warm_up_failed[kinds] = type(exc)(f"{exc} (a warm-up query of {kinds[0]}-{kinds[1]}; "
                                                           "its later queries are not made)", self.name, A, B)
                    raise self.warm_up_failed[kinds] from None
                except Exception:  # noqa: S110 - the query itself raises it again, as a finding
                    pass
            self.warm.add(kinds)
        return self._call(A, B, self.call_timeout_s)

    def close(self) -> None:
        """Stop the worker."""
        _ask_to_exit(self.process, self.conn)
        self._kill()


def _warm_pairs(kinds) -> list:
    A = _warm_shape(kinds[0], [0.0, 0.0, 0.0])
    B = _warm_shape(kinds[1], [WARM_UP_GAP_M, 0.0, 0.0])
    return [(A, B)]
