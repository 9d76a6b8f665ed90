"""Compiling the reference kernels before a command's work starts, as a visible progress step.

On a fresh install (or after a kernel edit) numba compiles the kernels on first use, which takes
minutes; the compiled code is then cached (see :func:`reference_impl.kernel_cache_dir`) and later runs load it
in seconds. A command compiles only the kernel groups it needs (:func:`groups_for`), several at once in
separate processes when more than one is missing from the cache, then loads them into this process
so that its forked workers inherit them. The longest group, two-ellipsoid, has its solver compiled
first in a process of its own (:func:`reference_impl.compile_part`) while the other groups compile,
so that its batch kernel then loads the solver from the cache.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections.abc import Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

import numpy as np

__all__ = ["GROUPS", "groups_for", "compile_kernels", "is_cached", "warm_up_kernels"]

#: Kernel groups: one compiled batch kernel each, named by what it computes.
GROUPS = ("sphere-sphere", "sphere-capsule", "capsule-capsule", "one-ellipsoid", "two-ellipsoid", "paper-round",
          "paper-ellipsoid")
#: A group's part compiled before it, in another process when there are several (see the module docstring).
_PART_OF = {"two-ellipsoid": "two-ellipsoid-solver"}
#: Longest compilation first, so that the slowest one starts at once (a group waits for its part).
_ORDER = ("two-ellipsoid-solver", "two-ellipsoid", "one-ellipsoid", "paper-ellipsoid", "capsule-capsule",
          "sphere-capsule", "paper-round", "sphere-sphere")
_ROUND = ("sphere", "capsule")


def _exact_group(kind_a: str, kind_b: str) -> str:
    a, b = sorted((kind_a in _ROUND, kind_b in _ROUND))
    if a and b:  # two round shapes
        kinds = {kind_a, kind_b}
        return "sphere-sphere" if kinds == {"sphere"} else "capsule-capsule" if kinds == {"capsule"} \
            else "sphere-capsule"
    return "one-ellipsoid" if b else "two-ellipsoid"


def groups_for(pairs: Iterable[tuple[str, str]] = (), paper: bool = False, dance: bool = False,
               dance_paper: bool = False) -> list[str]:
    """The kernel groups a command needs.

    Parameters
    ----------
    pairs : iterable of (str, str)
        Pair types the exact reference evaluates (``reference_impl.signed_distance``).
    paper : bool
        The ``paper`` backend evaluates them too (``reference_impl.paper.signed_distance``, where defined).
    dance, dance_paper : bool
        The dance runner (packed mixed batches), and with the paper's collision model.

    Returns
    -------
    list of str
        Some of :data:`GROUPS`.
    """
    import reference_impl as ri

    needed = set()
    for kind_a, kind_b in pairs:
        needed.add(_exact_group(kind_a, kind_b))
        if paper and ri.paper.supports(kind_a, kind_b):
            needed.add("paper-round" if kind_a in _ROUND and kind_b in _ROUND else "paper-ellipsoid")
    if dance or dance_paper:
        needed.add("two-ellipsoid")
    if dance_paper:
        needed |= {"paper-round", "paper-ellipsoid"}
    return [g for g in GROUPS if g in needed]


_SAMPLE_PAIR = {"sphere-sphere": ("sphere", "sphere"), "sphere-capsule": ("sphere", "capsule"),
                "capsule-capsule": ("capsule", "capsule"), "one-ellipsoid": ("capsule", "elliptical_capsule"),
                "two-ellipsoid": ("ellipsoid", "elliptical_capsule"), "paper-round": ("capsule", "capsule"),
                "paper-ellipsoid": ("elliptical_capsule", "capsule")}


def _sample(kind: str, rng) -> object:
    import reference_impl as ri

    n = 2
    c = rng.normal(size=(n, 3)) * 0.3
    if kind == "sphere":
        return ri.Sphere(c, np.full(n, 0.1))
    if kind == "capsule":
        return ri.Capsule(c - 0.1, c + 0.1, np.full(n, 0.05))
    R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    if kind == "ellipsoid":
        return ri.Ellipsoid(c, R, np.full((n, 3), 0.1))
    return ri.EllipticalCapsule(c, R, np.full((n, 3), 0.1), np.full(n, 0.1))


def _run_group(group: str) -> str:
    """Call the group's kernel once (compiling it, or loading it from the cache); a part: compile it."""
    import reference_impl as ri
    from reference_impl.compile import PARTS

    if group in PARTS:
        ri.compile_part(group)
        return group
    rng = np.random.default_rng(0)
    kind_a, kind_b = _SAMPLE_PAIR[group]
    A, B = _sample(kind_a, rng), _sample(kind_b, rng)
    if group.startswith("paper-"):
        ri.paper.signed_distance(A, B)
    else:
        ri.signed_distance(A, B)
    return group


def _stamp(group: str) -> Path:
    from reference_impl import kernel_cache_dir

    return Path(kernel_cache_dir()) / f"scabench-warm-{group}"


def is_cached(group: str) -> bool:
    """Whether ``group`` was compiled into the current kernel cache before (by :func:`compile_kernels`)."""
    return _stamp(group).exists()


def _mark(group: str) -> None:
    try:
        path = _stamp(group)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.touch()
    except OSError:  # a read-only cache only costs the "first run" label
        pass


def compile_kernels(groups: Iterable[str] | None = None, progress: bool = True, workers: int | None = None) -> list[str]:
    """Compile (or load from the cache) the kernel groups a command needs, in this process.

    Groups missing from the cache are compiled first, in up to ``workers`` processes at once, with a
    progress bar "compiling kernels (first run only)" on stderr; every group is then loaded here.

    Parameters
    ----------
    groups : iterable of str, optional
        Some of :data:`GROUPS` (default all; see :func:`groups_for`).
    progress : bool
        Show the progress bar when something compiles.
    workers : int, optional
        Compiling processes (default: the usable cores, at most one per group).

    Returns
    -------
    list of str
        The groups that had to be compiled.

    Raises
    ------
    ValueError
        If a group is unknown.
    """
    groups = list(GROUPS if groups is None else groups)
    unknown = sorted(set(groups) - set(GROUPS))
    if unknown:
        raise ValueError(f"unknown kernel group(s) {', '.join(unknown)}; known: {', '.join(GROUPS)}")
    cold = [g for g in groups if not is_cached(g)]
    parts = {_PART_OF[g] for g in cold if g in _PART_OF and not is_cached(_PART_OF[g])}
    tasks = [t for t in _ORDER if t in cold or t in parts]
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    workers = max(1, min(workers, len(tasks)))
    if tasks:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), desc="compiling kernels (first run only)", unit="step", file=sys.stderr,
                   disable=not progress, leave=True)
        try:
            _compile_tasks(tasks, workers, bar)
        finally:
            bar.close()
    for group in groups:
        _run_group(group)  # from the cache now
        _mark(group)
    return cold


def _compile_tasks(tasks: list[str], workers: int, bar) -> None:
    """Compile ``tasks`` (groups and parts, in priority order), a group only after its part is done."""
    done: set[str] = set()

    def finished(task: str) -> None:
        done.add(task)
        _mark(task)
        bar.set_postfix_str(task)
        bar.update()

    def ready(task: str) -> bool:
        part = _PART_OF.get(task)
        return part is None or part not in tasks or part in done

    pending = list(tasks)
    if workers == 1:
        for task in pending:  # _ORDER puts every part before its group
            _run_group(task)
            finished(task)
        return
    # spawn: the compiling processes start clean and only write numba's cache
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        running = {}
        while pending or running:
            for task in [t for t in pending if ready(t)][:workers - len(running)]:
                pending.remove(task)
                running[pool.submit(_run_group, task)] = task
            completed, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in completed:
                future.result()
                finished(running.pop(future))


def warm_up_kernels(groups: Iterable[str] | None = None, progress: bool = False) -> None:
    """Compile (or load from numba's cache) the batch kernels in this process.

    Called before worker processes are forked, so that they inherit the compiled code instead of each
    compiling it again. ``groups``: see :func:`compile_kernels` (default all).
    """
    compile_kernels(groups, progress=progress)
