"""Many point-conic problems at once: :func:`conics.closest3` in lockstep, SIMD-vectorised.

A caller lists up to ``CAPACITY`` problems in the column scratch ``Q`` (``new_scratch()``): semi-axes
``E0 .. E2``, point ``Y0 .. Y2`` and start normal ``G0 .. G2``, one problem per position of each
column; :func:`solve` leaves the signed distance in ``SD`` and the unit normal in ``N0 .. N2``,
bit for bit what :func:`conics.closest3` returns for them. The same operations in the same order
run for every listed problem at once, each frozen once it has converged; a problem this loop does
not take (the hard case, sizes where :func:`conics.closest3` rescales, more than
``VEC_ITERATIONS`` steps) is solved by :func:`conics.closest3` itself.

The full derivation is in ``docs/kernels.md``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .conics import TINY, closest3

#: Problems per list.
CAPACITY = 128
#: Lockstep Halley steps before a problem is left to the scalar code (convergence takes 2-4).
VEC_ITERATIONS = 8

# The caller's columns: semi-axes, point, start normal; the results.
E0, E1, E2, Y0, Y1, Y2, G0, G1, G2 = 0, 1, 2, 3, 4, 5, 6, 7, 8
SD, N0, N1, N2 = 9, 10, 11, 12
# closest3's state.
_Z0, _Z1, _Z2, _QP0, _QP1, _QP2, _Q0, _Q1, _Q2, _EM = 13, 14, 15, 16, 17, 18, 19, 20, 21, 22
_DELTA, _LO, _HI, _IA, _IB, _IC, _DONE, _FLAG = 23, 24, 25, 26, 27, 28, 29, 30
COLUMNS = 31


@njit(cache=True)
def new_scratch():
    """Scratch for one list: ``COLUMNS * CAPACITY`` doubles."""
    return np.zeros(COLUMNS * CAPACITY)


@njit(cache=True, inline="always")
def ellipsoid_problem(Q, i, e0, e1, e2, y0, y1, y2, g0, g1, g2):
    """List ``closest3(e0, e1, e2, y0, y1, y2, g0, g1, g2)`` at position ``i``."""
    Q[E0 * CAPACITY + i], Q[E1 * CAPACITY + i], Q[E2 * CAPACITY + i] = e0, e1, e2
    Q[Y0 * CAPACITY + i], Q[Y1 * CAPACITY + i], Q[Y2 * CAPACITY + i] = y0, y1, y2
    Q[G0 * CAPACITY + i], Q[G1 * CAPACITY + i], Q[G2 * CAPACITY + i] = g0, g1, g2


@njit(cache=True, inline="always")
def ellipse_problem(Q, i, e0, e1, y0, y1, g0, g1):
    """List ``closest2(e0, e1, y0, y1, g0, g1)`` at position ``i`` (its normal's third component is 0)."""
    ellipsoid_problem(Q, i, e0, e1, max(e0, e1), y0, y1, 0.0, g0, g1, 0.0)


@njit(cache=True, inline="always")
def result(Q, i):
    """``(sd, n0, n1, n2)`` of the problem at position ``i`` after :func:`solve`."""
    return Q[SD * CAPACITY + i], Q[N0 * CAPACITY + i], Q[N1 * CAPACITY + i], Q[N2 * CAPACITY + i]


@njit(cache=True, error_model="numpy")
def _solve_setup(Q, c):
    """:func:`conics.closest3` up to its iteration; flags the hard case and rescaled sizes."""
    for i in range(c):
        e0, e1, e2 = Q[E0 * CAPACITY + i], Q[E1 * CAPACITY + i], Q[E2 * CAPACITY + i]
        y0, y1, y2 = Q[Y0 * CAPACITY + i], Q[Y1 * CAPACITY + i], Q[Y2 * CAPACITY + i]
        g0, g1, g2 = Q[G0 * CAPACITY + i], Q[G1 * CAPACITY + i], Q[G2 * CAPACITY + i]
        emax = max(e0, e1, e2)
        unscaled = (emax > 1e-30) & (emax < 1e30)
        tiny = TINY * emax
        y0 = y0 if abs(y0) >= tiny else 0.0
        y1 = y1 if abs(y1) >= tiny else 0.0
        y2 = y2 if abs(y2) >= tiny else 0.0
        em = min(e0, e1, e2)
        q0 = (e0 - em) * (e0 + em)
        q1 = (e1 - em) * (e1 + em)
        q2 = (e2 - em) * (e2 + em)
        p0, p1, p2 = e0 * y0, e1 * y1, e2 * y2
        on_pole = ((p0 != 0.0) & (q0 == 0.0)) | ((p1 != 0.0) & (q1 == 0.0)) | ((p2 != 0.0) & (q2 == 0.0))
        g_at_pole = (p0 / q0 if p0 != 0.0 else 0.0) ** 2 + (p1 / q1 if p1 != 0.0 else 0.0) ** 2 \
            + (p2 / q2 if p2 != 0.0 else 0.0) ** 2
        flag = (not unscaled) | ((not on_pole) & (g_at_pole <= 1.0))
        lo = max(0.0, abs(p0) - q0, abs(p1) - q1, abs(p2) - q2)
        hi = max(lo, abs(p0) + abs(p1) + abs(p2))
        dg = np.sqrt((e0 * g0) ** 2 + (e1 * g1) ** 2 + (e2 * g2) ** 2)
        guess = ((y0 * g0 + y1 * g1 + y2 * g2) - dg) * dg + em * em
        use_guess = ((g0 != 0.0) | (g1 != 0.0) | (g2 != 0.0)) & (guess > lo) & (guess < hi)
        Q[_Z0 * CAPACITY + i], Q[_Z1 * CAPACITY + i], Q[_Z2 * CAPACITY + i] = y0, y1, y2
        Q[_QP0 * CAPACITY + i], Q[_QP1 * CAPACITY + i], Q[_QP2 * CAPACITY + i] = p0, p1, p2
        Q[_Q0 * CAPACITY + i], Q[_Q1 * CAPACITY + i], Q[_Q2 * CAPACITY + i] = q0, q1, q2
        Q[_EM * CAPACITY + i] = em
        Q[_DELTA * CAPACITY + i] = guess if use_guess else lo
        Q[_LO * CAPACITY + i], Q[_HI * CAPACITY + i] = lo, hi
        Q[_IA * CAPACITY + i] = Q[_IB * CAPACITY + i] = Q[_IC * CAPACITY + i] = 0.0
        Q[_FLAG * CAPACITY + i] = 1.0 if flag else 0.0
        Q[_DONE * CAPACITY + i] = 1.0 if flag else 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _term(p, q, delta):
    """:func:`conics._term` without a branch."""
    inv = 1.0 / (delta + q)
    v = p * inv
    zero = p == 0.0
    return (0.0 if zero else v * v), (0.0 if zero else delta * inv), (0.0 if zero else inv)


@njit(cache=True, error_model="numpy")
def _solve_step(Q, c):
    """One step of :func:`conics.closest3`'s loop on every unfinished problem; returns how many
    are still unfinished."""
    pending = 0
    for i in range(c):
        done = Q[_DONE * CAPACITY + i] != 0.0
        delta, lo, hi = Q[_DELTA * CAPACITY + i], Q[_LO * CAPACITY + i], Q[_HI * CAPACITY + i]
        ga, ra, ia = _term(Q[_QP0 * CAPACITY + i], Q[_Q0 * CAPACITY + i], delta)
        gb, rb, ib = _term(Q[_QP1 * CAPACITY + i], Q[_Q1 * CAPACITY + i], delta)
        gc, rc, ic = _term(Q[_QP2 * CAPACITY + i], Q[_Q2 * CAPACITY + i], delta)
        g = ga + gb + gc
        lo = delta if g > 1.0 else lo
        hi = hi if g > 1.0 else delta
        s3 = ga * ra + gb * rb + gc * rc
        s4 = ga * ra * ra + gb * rb * rb + gc * rc * rc
        s3_abs = ga * ia + gb * ib + gc * ic
        # conics._halley_step, its three cases as selects
        a = 1.0 - np.sqrt(g)
        den = 2.0 * s3 * s3 - 3.0 * a * (s3 * s3 - g * s4)
        # (each case's expression ends in its one division: select, then divide once)
        num = -a * g if delta == 0.0 else (-2.0 * a * s3 * g * delta if den > 0.0 else -a * g * delta)
        step = num / (s3_abs if delta == 0.0 else (den if den > 0.0 else s3))
        nd = delta + step
        exact = nd == delta
        inside = (nd > lo) & (nd < hi)
        mid = 0.5 * (lo + hi)
        stuck = (mid == lo) | (mid == hi)
        small = abs(step) < 1e-6 * delta
        ea, eb, ec = step * ia, step * ib, step * ic
        # The four ways out of the scalar loop's body: converged, bisected, small step, plain step.
        stop = exact | ((not inside) & stuck) | (inside & small)
        new_delta = delta if (exact | ((not inside) & stuck)) else (nd if inside else mid)
        shifted = inside & small & (not exact)
        Q[_IA * CAPACITY + i] = (ia * (1.0 - ea + ea * ea) if shifted else ia) if not done else Q[_IA * CAPACITY + i]
        Q[_IB * CAPACITY + i] = (ib * (1.0 - eb + eb * eb) if shifted else ib) if not done else Q[_IB * CAPACITY + i]
        Q[_IC * CAPACITY + i] = (ic * (1.0 - ec + ec * ec) if shifted else ic) if not done else Q[_IC * CAPACITY + i]
        Q[_DELTA * CAPACITY + i] = delta if done else new_delta
        Q[_LO * CAPACITY + i] = Q[_LO * CAPACITY + i] if done else lo
        Q[_HI * CAPACITY + i] = Q[_HI * CAPACITY + i] if done else hi
        finished = done | stop
        Q[_DONE * CAPACITY + i] = 1.0 if finished else 0.0
        pending += 0 if finished else 1
    return pending


@njit(cache=True, error_model="numpy")
def _solve_finish(Q, c):
    """:func:`conics.closest3` after its loop: the signed distance and unit normal."""
    for i in range(c):
        y0, y1, y2 = Q[_Z0 * CAPACITY + i], Q[_Z1 * CAPACITY + i], Q[_Z2 * CAPACITY + i]
        delta = Q[_DELTA * CAPACITY + i]
        # A finished problem has its reciprocals at the final delta (closest3's "fresh"); an
        # unfinished one is flagged and solved again by the scalar code.
        n0, n1, n2 = y0 * Q[_IA * CAPACITY + i], y1 * Q[_IB * CAPACITY + i], y2 * Q[_IC * CAPACITY + i]
        nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        inv = 1.0 / nn
        em = Q[_EM * CAPACITY + i]
        Q[SD * CAPACITY + i] = (delta - em * em) * nn
        Q[N0 * CAPACITY + i], Q[N1 * CAPACITY + i], Q[N2 * CAPACITY + i] = n0 * inv, n1 * inv, n2 * inv


@njit(cache=True, error_model="numpy")
def solve(Q, c):
    """Solve the ``c`` listed problems of ``Q`` (columns ``E0 .. G2`` filled by the caller).

    Afterwards column ``SD`` holds the signed distance and ``N0 .. N2`` the unit normal of each, as
    :func:`conics.closest3` returns them, bit for bit.
    """
    _solve_setup(Q, c)
    for _ in range(VEC_ITERATIONS):
        if _solve_step(Q, c) == 0:
            break
    _solve_finish(Q, c)
    for i in range(c):
        if Q[_FLAG * CAPACITY + i] != 0.0 or Q[_DONE * CAPACITY + i] == 0.0:
            sd, n0, n1, n2 = closest3(Q[E0 * CAPACITY + i], Q[E1 * CAPACITY + i], Q[E2 * CAPACITY + i],
                                      Q[Y0 * CAPACITY + i], Q[Y1 * CAPACITY + i], Q[Y2 * CAPACITY + i],
                                      Q[G0 * CAPACITY + i], Q[G1 * CAPACITY + i], Q[G2 * CAPACITY + i])
            Q[SD * CAPACITY + i] = sd
            Q[N0 * CAPACITY + i], Q[N1 * CAPACITY + i], Q[N2 * CAPACITY + i] = n0, n1, n2
