"""The support function ``H(u)`` of the Minkowski difference of two packed primitives (see :mod:`support`)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .vec import dot3


@njit(cache=True)
def support_value(u, c, r, L, ne, S, k):
    """``H(u)`` for a unit direction ``u``.

    Parameters
    ----------
    u : array, shape (3,)
    c : array, shape (3,)
    r : float
    L : array, shape (2, 3, 3)
        ``L[i] = R_i diag(semi_axes_i)``; the first ``ne`` are used.
    ne : int
    S : array, shape (2, 3)
        Segment half-vectors; the first ``k`` are used.
    k : int
    """
    h = dot3(c, u) + r
    for i in range(ne):
        y0 = L[i, 0, 0] * u[0] + L[i, 1, 0] * u[1] + L[i, 2, 0] * u[2]
        y1 = L[i, 0, 1] * u[0] + L[i, 1, 1] * u[1] + L[i, 2, 1] * u[2]
        y2 = L[i, 0, 2] * u[0] + L[i, 1, 2] * u[1] + L[i, 2, 2] * u[2]
        h += np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    for j in range(k):
        h += abs(S[j, 0] * u[0] + S[j, 1] * u[1] + S[j, 2] * u[2])
    return h
