"""Helpers of the tests that a blocked (SIMD) batch kernel is its scalar kernel run row by row."""

from __future__ import annotations

import numpy as np


def rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` random rotation matrices, shape (n, 3, 3)."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], 1)


def assert_rows_identical(blocked, rows, arrays, flags=()):
    """``blocked(*arrays, *flags, dist, pa, pb, normal)`` writes exactly what ``rows`` writes.

    Parameters
    ----------
    blocked, rows : callable
        Kernels with the calling convention above (inputs, then flags, then the four outputs).
    arrays : sequence of array_like
        Inputs with leading N (made contiguous float64 here).
    flags : sequence
        Scalar arguments between the inputs and the outputs.
    """
    args = [np.ascontiguousarray(x, dtype=float) for x in arrays]
    n = len(args[-1])
    got = [np.empty(n), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))]
    want = [np.empty(n), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))]
    blocked(*args, *flags, *got)
    rows(*args, *flags, *want)
    for name, g, w in zip(("distance", "point_a", "point_b", "normal"), got, want, strict=True):
        differ = ~((g == w) | (np.isnan(g) & np.isnan(w)))
        assert not differ.any(), f"{name}: {int(differ.sum())} values differ, first at row {np.argwhere(differ)[0][0]}"
