"""Compiling the batch kernels once, in the parent process, before workers start."""

from __future__ import annotations

import numpy as np

import reference_impl as ri
from scabench.geometry import body_sized_batch

__all__ = ["warm_up_kernels"]


def warm_up_kernels() -> None:
    """Compile (or load from numba's cache) the batch kernels in this process.

    Called before the worker processes are forked, so that they inherit the compiled code instead
    of each compiling it again (on a fresh clone or after a kernel edit, one compilation instead
    of one per worker).
    """
    rng = np.random.default_rng(0)
    for kind_a, kind_b in ri.PAIR_KINDS:
        A = body_sized_batch(kind_a, 2, rng)
        B = body_sized_batch(kind_b, 2, rng)
        ri.signed_distance(A, B)
        if ri.paper.supports(kind_a, kind_b):
            ri.paper.signed_distance(A, B)

