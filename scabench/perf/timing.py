"""The report's performance table: the batch kernels and coal's per-call distance, timed in one process."""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

import reference_impl as ri
from scabench.backends import BackendUnavailable, get_backend
from scabench.geometry import body_sized_batch
from scabench.verify.strategies import SIZE_MAX

__all__ = ["PERF_REPEATS", "perf_unit"]

#: Timings of the performance summary: the best of this many runs (a shared machine's noise only adds).
PERF_REPEATS = 5


def _best_seconds(run, repeats: int = PERF_REPEATS) -> float:
    """The shortest wall time of ``repeats`` calls of ``run()``."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - t0)
    return best


def perf_unit(pairs: int, seed: int) -> pd.DataFrame:
    """Per-pair time of the batch kernels and of coal's per-call distance, in one process (best of
    ``PERF_REPEATS`` runs each).

    Returns one row per pair type: ``kernel_ns_per_pair``, ``paper_ns_per_pair`` (where defined),
    ``coal_ns_per_pair`` (coal primitives; None where coal has no primitive or is not installed) and
    their ratio.
    """
    rng = np.random.default_rng(seed)
    try:
        coal = get_backend("coal")
    except BackendUnavailable:  # the kernels are still timed; coal's columns stay empty
        coal = None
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
        peer = None
        if coal is not None and coal.supports(kind_a, kind_b):
            from scabench.backends.coal_backend import time_raw_distance

            sample = [(A[i], B[i]) for i in range(min(1000, n))]
            peer = min(time_raw_distance(sample) for _ in range(PERF_REPEATS)) * 1e9
        rows.append({"pair": f"{kind_a}-{kind_b}", "pairs": n, "kernel_ns_per_pair": kernel,
                     "paper_ns_per_pair": paper, "coal_ns_per_pair": peer,
                     "coal_over_kernel": None if peer is None else peer / kernel})
    return pd.DataFrame(rows)
