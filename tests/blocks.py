"""Helpers of the tests that a blocked (SIMD) batch kernel is its scalar kernel run row by row."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st


def _readonly(x) -> np.ndarray:
    """A read-only contiguous float64 copy: the numba types the public API passes (shapes keep
    their arrays read-only), so the kernels compiled for it are reused, not compiled again."""
    a = np.array(x, dtype=float, order="C", copy=True)
    a.setflags(write=False)
    return a


def assert_rows_identical(blocked, rows, arrays, flags=()):
    """``blocked(*arrays, *flags, dist, pa, pb, normal)`` writes exactly what ``rows`` writes.

    Parameters
    ----------
    blocked, rows : callable
        Kernels with the calling convention above (inputs, then flags, then the four outputs).
    arrays : sequence of array_like
        Inputs with leading N (passed as read-only contiguous float64 copies).
    flags : sequence
        Scalar arguments between the inputs and the outputs.
    """
    args = [_readonly(x) for x in arrays]
    n = len(args[-1])
    got = [np.empty(n), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))]
    want = [np.empty(n), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))]
    blocked(*args, *flags, *got)
    rows(*args, *flags, *want)
    for name, g, w in zip(("distance", "point_a", "point_b", "normal"), got, want, strict=True):
        differ = ~((g == w) | (np.isnan(g) & np.isnan(w)))
        assert not differ.any(), f"{name}: {int(differ.sum())} values differ, first at row {np.argwhere(differ)[0][0]}"


_coordinate = st.floats(-1.0, 1.0, allow_nan=False, allow_subnormal=False)
_size = st.floats(1e-3, 1.0, allow_nan=False)
_point = st.tuples(_coordinate, _coordinate, _coordinate)


def origin_pairs(max_size: int) -> st.SearchStrategy[tuple]:
    """Batches of 1 .. ``max_size`` axis-aligned elliptical capsules at the origin (semi-axes in
    [1e-3, 1], half-lengths in [0, 1]) against arbitrary segments in [-1, 1]^3 with radii in
    [0, 0.5]: ``(center, R, D, h, p0, p1, r)`` with leading N."""

    def arrays(rows):
        n = len(rows)
        columns = list(zip(*rows, strict=True))
        return (np.zeros((n, 3)), np.broadcast_to(np.eye(3), (n, 3, 3)), *(np.array(c, float) for c in columns))

    row = st.tuples(st.tuples(_size, _size, _size), st.floats(0.0, 1.0), _point, _point, st.floats(0.0, 0.5))
    return st.lists(row, min_size=1, max_size=max_size).map(arrays)
