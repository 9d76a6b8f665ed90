"""The report's performance table: the batch kernels and the peers' per-call distances, timed in one process."""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

import reference_impl as ri
from scabench.backends import BackendUnavailable, get_backend
from scabench.geometry import body_sized_batch
from scabench.verify.strategies import SIZE_MAX

__all__ = ["PERF_REPEATS", "PER_CALL_SAMPLE", "per_call_peers", "perf_columns", "perf_unit"]

#: Timings of the performance summary: the best of this many runs (a shared machine's noise only adds).
PERF_REPEATS = 5
#: Pairs per pair type timed one call at a time through each peer's adapter.
PER_CALL_SAMPLE = 200


def per_call_peers() -> tuple[str, ...]:
    """The built-in peers timed per call: every registered library backend on its own primitives.

    Tessellated backends (their time depends on the level), the two backends of this package (timed as
    batch kernels) and coal (its own column, ``coal_ns_per_pair``, on more pairs) are left out; a backend
    added to the registry is timed without an edit here.
    """
    from scabench.backends.registry import BUILTIN

    return tuple(name for name, entry in BUILTIN.items()
                 if not entry.tessellated and entry.library != "reference_impl" and name != "coal")


def perf_columns() -> tuple[str, ...]:
    """The measured columns of :func:`perf_unit`'s table (times in ns, and a ratio of times)."""
    return ("kernel_ns_per_pair", "paper_ns_per_pair", "coal_ns_per_pair", "coal_over_kernel",
            *(f"{name}_ns_per_call" for name in per_call_peers()))


def _best_seconds(run, repeats: int = PERF_REPEATS) -> float:
    """The shortest wall time of ``repeats`` calls of ``run()``."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - t0)
    return best


def _per_call_ns(backend, sample) -> float | None:
    """Best-of-``PERF_REPEATS`` nanoseconds per call of the library's own query over ``sample``.

    None where the adapter offers no library timer (:meth:`~scabench.backends.base.BackendBase.time_library_call`):
    the adapter's own per-call time would measure its conversions, not the library.
    """
    if backend.time_library_call(sample[:1]) is None:  # also the warm-up
        return None
    return backend.time_library_call(sample, repeats=PERF_REPEATS) * 1e9


def perf_unit(pairs: int, seed: int, peers: list[str] | None = None) -> pd.DataFrame:
    """Per-pair time of the batch kernels and of the peers' per-call distances, in one process.

    Parameters
    ----------
    pairs : int
        Batch size of the kernels (a tenth of it for pair types with an ellipsoidal body, whose
        kernels search).
    seed : int
        Seed of the random body-sized pairs.
    peers : list of str, optional
        Some of :func:`per_call_peers` to time per call (default all); the others' columns stay empty.

    Returns
    -------
    DataFrame
        One row per pair type: ``kernel_ns_per_pair`` (the exact batch kernel), ``paper_ns_per_pair``
        (where the paper defines the pair), ``coal_ns_per_pair`` (raw ``coal.distance`` per call on coal
        primitives, geometry built beforehand) and ``coal_over_kernel``; and ``<peer>_ns_per_call`` for
        each of :func:`per_call_peers`: the library's own query
        (:meth:`~scabench.backends.base.BackendBase.time_library_call`, objects built beforehand) on the
        first ``pairs // 100`` pairs (at most :data:`PER_CALL_SAMPLE`, at least 10). Empty (None) where a
        peer does not support the pair type, is not installed or was not asked for. Every time is the
        best of :data:`PERF_REPEATS` runs, in ns.
    """
    rng = np.random.default_rng(seed)
    wanted = per_call_peers() if peers is None else tuple(peers)
    unknown = sorted(set(wanted) - set(per_call_peers()))
    if unknown:
        raise ValueError(f"peers: {', '.join(unknown)} are not timed per call; choose from {', '.join(per_call_peers())}")
    timed = {}
    for name in ("coal", *per_call_peers()):
        try:
            timed[name] = get_backend(name) if name == "coal" or name in wanted else None
        except BackendUnavailable:  # the kernels are still timed; this peer's column stays empty
            timed[name] = None
    coal = timed.pop("coal")
    per_call = max(10, min(PER_CALL_SAMPLE, pairs // 100))
    rows = []
    for kind_a, kind_b in ri.PAIR_KINDS:
        n = pairs // 10 if "ellipsoid" in kind_a or "elliptical" in kind_a else pairs
        A = body_sized_batch(kind_a, n, rng, SIZE_MAX / 2)
        B = body_sized_batch(kind_b, n, rng, SIZE_MAX / 2)
        ri.signed_distance(A[:2], B[:2])
        kernel = _best_seconds(lambda: ri.signed_distance(A, B)) / n * 1e9  # noqa: B023 (called at once)
        paper = None
        if ri.paper.supports(kind_a, kind_b):
            ri.paper.signed_distance(A[:2], B[:2])
            paper = _best_seconds(lambda: ri.paper.signed_distance(A, B)) / n * 1e9  # noqa: B023
        raw = None
        if coal is not None and coal.supports(kind_a, kind_b):
            sample = [(A[i], B[i]) for i in range(min(1000, n))]
            raw = coal.time_library_call(sample, repeats=PERF_REPEATS) * 1e9
        row = {"pair": f"{kind_a}-{kind_b}", "pairs": n, "kernel_ns_per_pair": kernel,
               "paper_ns_per_pair": paper, "coal_ns_per_pair": raw,
               "coal_over_kernel": None if raw is None else raw / kernel}
        sample = [(A[i], B[i]) for i in range(min(per_call, n))]
        for name, peer in timed.items():
            supported = peer is not None and peer.supports(kind_a, kind_b)
            row[f"{name}_ns_per_call"] = _per_call_ns(peer, sample) if supported else None
        rows.append(row)
    return pd.DataFrame(rows)
