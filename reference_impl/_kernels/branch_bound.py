"""Certified global minimum of the support function ``H`` over the sphere of directions.

The sphere is covered by the cells of a cube's faces; each cell's lower bound replaces each
ellipsoid term by its linear minorant at the cell's centre (exact there, tight to second order)
and keeps the segment terms exact, minimised in closed form over the cell's cap; where that does not
discard the cell, the same bound linearised halfway to its own minimum may, and then a second-order
bound (Taylor with a proven remainder, :func:`taylor_cell_bound`). Cells are split best first until
none can beat the best value by more than the tolerance (derivation and cost in ``docs/kernels.md``);
a cell budget stops a pathological case, reported through the return flag.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..tolerance import tol
from .h_value import support_value
from .segments import perpendicular_unit
from .two_ellipsoid import _ellipsoid_terms
from .vec import cross3, dot3, norm3

#: Cube-face cells per side at the start (6 * 3 * 3 = 54 cells of angular radius < 0.45 rad).
START_CELLS = 3
#: Cells smaller than this (cube-face units, ~ angular size) are not split further.
MIN_SIZE = tol.cell_size
#: Cells examined before the search gives up certifying (a pathological, degenerate pair).
MAX_CELLS = 50_000
#: Open cells held at most.
HEAP_CAPACITY = 1 << 15
#: How :func:`branch_and_bound` ended: the minimum proven, the cell budget spent, or stopped early
#: because the best value fell below the caller's threshold.
CERTIFIED = 1
OUT_OF_CELLS = 0
STOPPED = 2
#: Slack of the cap and half-space feasibility tests (relative chord, absolute sine).
CHORD_SLACK = tol.chord_slack
PLANE_SLACK = tol.plane_slack


@njit(cache=True, inline="always")
def _in_cap(u0, chord, x0, x1, x2):
    d0, d1, d2 = x0 - u0[0], x1 - u0[1], x2 - u0[2]
    lim = chord * (1.0 + CHORD_SLACK) + 1e-15
    return d0 * d0 + d1 * d1 + d2 * d2 <= lim * lim


@njit(cache=True, inline="always")
def _in_halfspaces(Sh, k, signs, x0, x1, x2):
    for j in range(k):
        if signs[j] * (Sh[j, 0] * x0 + Sh[j, 1] * x1 + Sh[j, 2] * x2) < -PLANE_SLACK:
            return False
    return True


@njit(cache=True)
def cell_lower_bound(u0, rho, c, r, L, ne, S, k, scratch):
    """Lower bound of ``H`` over the cap of angular radius ``rho`` around the unit ``u0``.

    For each sign pattern ``sigma`` of the segments, ``min v_sigma . u`` over the cap cut by the
    half-spaces ``sigma_j s_j . u >= 0`` is attained at the unconstrained minimiser, on the cap circle,
    on a great circle ``s_j . u = 0`` or at a vertex; the vertices do not depend on ``sigma`` and are
    computed once.

    Parameters
    ----------
    u0 : array, shape (3,)
    rho : float
        Angular radius, ``0 < rho < pi / 2``.
    c : array, shape (3,)
    r : float
    L : array, shape (2, 3, 3)
        ``L[i] = R_i diag(semi_axes_i)``; the first ``ne`` are used.
    ne : int
    S : array, shape (2, 3)
    k : int
    scratch : array, shape (>= 15, 3)
        Work space (no allocation in the search's inner loop).

    Returns
    -------
    float
    """
    return _cap_lower_bound(u0, u0, np.sin(0.5 * rho), c, r, L, ne, S, k, scratch)


@njit(cache=True)
def cell_lower_bound_at(u0, lin, rho, c, r, L, ne, S, k, scratch):
    """:func:`cell_lower_bound` with the ellipsoid terms linearised at the unit ``lin`` (3,) instead of
    the cap's centre: ``|L^T v| >= (L^T lin / |L^T lin|) . L^T v`` holds for every ``lin``, so the bound is
    valid wherever it is tight. ``scratch[13]`` holds the direction of its minimum on return."""
    return _cap_lower_bound(u0, lin, np.sin(0.5 * rho), c, r, L, ne, S, k, scratch)


@njit(cache=True)
def _cap_lower_bound(u0, lin, half_chord, c, r, L, ne, S, k, scratch):
    """:func:`cell_lower_bound_at` of the cap whose half chord is ``half_chord = sin(rho / 2)``: its cosine
    and sine, and the points where it meets a kink circle, follow without trigonometry. Writes the
    direction of the bound's minimum to ``scratch[13]`` (``scratch[14]`` is work space)."""
    segments = np.empty((3, 3))
    segment_units(S, k, segments)
    vertices = np.empty((VERTICES, VERTEX_COLUMNS))
    npts, fixed, negative = _cap_vertices(u0, half_chord, S, segments, k, vertices)
    w = scratch[0]
    ellipsoid_minorant(c, L, ne, lin, w)
    return _cap_minimum(u0, half_chord, w, r, S, segments, k, vertices, npts, fixed, negative, scratch)


#: Rows and columns of the table of a cap's fixed candidates (:func:`_cap_vertices`): per segment the
#: point of its kink circle nearest the cap's centre and the two where the circle meets the cap's rim,
#: and the circles' two crossings; per row the direction ``x`` (3), ``s_j . x`` (2), ``s_j . x / |s_j|``
#: (2), whether ``x`` lies in the cap (1 or 0), and ``w . x`` (filled by :func:`_cap_minimum`).
VERTICES = 8
VERTEX_COLUMNS = 9


@njit(cache=True)
def segment_units(S, k, out):
    """Unit normals of the kink circles (``out[j]``, ``j < k``) and, for two segments, one of the
    circles' crossings ``(s_0 x s_1) / |s_0 x s_1|`` in ``out[2]`` (zero where they are parallel).

    Parameters
    ----------
    S : array, shape (2, 3)
    k : int
    out : array, shape (3, 3)
    """
    for j in range(k):
        sn = norm3(S[j])
        for i in range(3):
            out[j, i] = S[j, i] / sn
    out[2, 0], out[2, 1], out[2, 2] = 0.0, 0.0, 0.0
    if k == 2:
        cross3(S[0], S[1], out[2])
        xn = norm3(out[2])
        for i in range(3):
            out[2, i] = out[2, i] / xn if xn > 0.0 else 0.0


@njit(cache=True, inline="always")
def ellipsoid_minorant(c, L, ne, lin, w):
    """``w = c + sum_e L_e L_e^T lin / |L_e^T lin|``: ``w . u`` minorises the centre and ellipsoid terms of
    ``H - r`` and is tight at the unit ``lin`` (3,) (``|L^T u| >= (L^T lin / |L^T lin|) . L^T u``)."""
    for i in range(3):
        w[i] = c[i]
    for e in range(ne):
        y0 = L[e, 0, 0] * lin[0] + L[e, 1, 0] * lin[1] + L[e, 2, 0] * lin[2]
        y1 = L[e, 0, 1] * lin[0] + L[e, 1, 1] * lin[1] + L[e, 2, 1] * lin[2]
        y2 = L[e, 0, 2] * lin[0] + L[e, 1, 2] * lin[1] + L[e, 2, 2] * lin[2]
        inv = 1.0 / np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
        for i in range(3):
            w[i] += (L[e, i, 0] * y0 + L[e, i, 1] * y1 + L[e, i, 2] * y2) * inv


@njit(cache=True, inline="always")
def _cap_vertices(u0, half_chord, S, units, k, V):
    """The candidates of the cap's bound that do not depend on the minorant (table ``V``, layout at
    :data:`VERTICES`). ``units``: :func:`segment_units`.

    Returns ``(npts, fixed, negative)``: the rows filled; the bits of the segments whose kink circle
    misses the cap, which have one sign on all of it (only the sign patterns that agree with those can
    reach the minimum), and of those negative there."""
    chord = 2.0 * half_chord
    cr = 1.0 - 2.0 * half_chord * half_chord
    sr = 2.0 * half_chord * np.sqrt(1.0 - half_chord * half_chord)
    npts = 0
    fixed = 0
    negative = 0
    # sin(rho (1 + slack) + 1e-15) <= sin(rho) + 2 slack sin(rho) + 1e-15 (rho <= pi sin(rho) / 2)
    miss = min(1.0, sr * (1.0 + 2.0 * CHORD_SLACK) + 1e-15)
    for j in range(k):
        sh0, sh1, sh2 = units[j, 0], units[j, 1], units[j, 2]
        us = u0[0] * sh0 + u0[1] * sh1 + u0[2] * sh2
        if abs(us) > miss:
            fixed |= 1 << j
            if us < 0.0:
                negative |= 1 << j
            continue
        e0, e1, e2 = u0[0] - us * sh0, u0[1] - us * sh1, u0[2] - us * sh2
        pn = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        if pn <= 0.0:
            continue
        e0, e1, e2 = e0 / pn, e1 / pn, e2 / pn
        # the great circle's point nearest to u0 (any point of it would do where v is normal to it)
        V[npts, 0], V[npts, 1], V[npts, 2] = e0, e1, e2
        npts += 1
        # the cap's rim meets the great circle at angle +-gamma from e: x = cos(gamma) e + sin(gamma) f
        # has x . u0 = cos(gamma) pn, so cos(gamma) = cos(rho) / pn; pn - cos(rho) is summed from
        # (1 - cos(rho)) and (1 - pn), which do not cancel, to stay accurate for small cells
        gap = 2.0 * half_chord * half_chord - us * us / (1.0 + pn)
        if gap < 0.0:
            continue
        cg = cr / pn
        sg = np.sqrt(gap * (pn + cr)) / pn
        f0, f1, f2 = sh1 * e2 - sh2 * e1, sh2 * e0 - sh0 * e2, sh0 * e1 - sh1 * e0
        for side in (-1.0, 1.0):
            V[npts, 0], V[npts, 1], V[npts, 2] = cg * e0 + side * sg * f0, cg * e1 + side * sg * f1, cg * e2 + side * sg * f2
            npts += 1
    if k == 2 and fixed == 0 and (units[2, 0] != 0.0 or units[2, 1] != 0.0 or units[2, 2] != 0.0):
        for side in (-1.0, 1.0):
            V[npts, 0], V[npts, 1], V[npts, 2] = side * units[2, 0], side * units[2, 1], side * units[2, 2]
            npts += 1
    for q in range(npts):
        x0, x1, x2 = V[q, 0], V[q, 1], V[q, 2]
        for j in range(k):
            V[q, 3 + j] = S[j, 0] * x0 + S[j, 1] * x1 + S[j, 2] * x2
            V[q, 5 + j] = units[j, 0] * x0 + units[j, 1] * x1 + units[j, 2] * x2
        V[q, 7] = 1.0 if _in_cap(u0, chord, x0, x1, x2) else 0.0
    return npts, fixed, negative


@njit(cache=True, inline="always")
def _cap_minimum(u0, half_chord, w, r, S, units, k, V, npts, fixed, negative, scratch):
    """``r + min`` over the cap of the minorant ``w . x + sum_j |s_j . x|``, from the candidates of
    :func:`_cap_vertices`; its direction goes to ``scratch[13]`` (``scratch[1:3]`` and ``[14]`` are
    work space).

    For each sign pattern ``sigma`` of the segments, ``min v_sigma . u`` over the cap cut by the
    half-spaces ``sigma_j s_j . u >= 0`` is attained at the unconstrained minimiser, on the cap's rim, on
    a great circle ``s_j . u = 0`` or at a vertex."""
    v = scratch[1]
    signs = scratch[2]
    arg = scratch[13]
    cand = scratch[14]
    arg[0], arg[1], arg[2] = u0[0], u0[1], u0[2]
    chord = 2.0 * half_chord
    cr = 1.0 - 2.0 * half_chord * half_chord
    sr = 2.0 * half_chord * np.sqrt(1.0 - half_chord * half_chord)
    for q in range(npts):
        V[q, 8] = w[0] * V[q, 0] + w[1] * V[q, 1] + w[2] * V[q, 2]
    lb = np.inf
    for mask in range(1 << k):
        if mask & fixed != negative:
            continue
        for i in range(3):
            v[i] = w[i]
        for j in range(k):
            signs[j] = 1.0 if (mask >> j) & 1 == 0 else -1.0
            for i in range(3):
                v[i] += signs[j] * S[j, i]
        nv = norm3(v)
        if nv == 0.0:
            lb = min(lb, 0.0)
            continue
        # 1. the unconstrained minimiser
        x0, x1, x2 = -v[0] / nv, -v[1] / nv, -v[2] / nv
        if _in_cap(u0, chord, x0, x1, x2) and _in_halfspaces(units, k, signs, x0, x1, x2):
            if -nv < lb:
                lb = -nv
                arg[0], arg[1], arg[2] = x0, x1, x2
            continue
        m = np.inf
        # 2. the point of the cap circle nearest to -v
        vu = dot3(v, u0)
        t0, t1, t2 = -v[0] + vu * u0[0], -v[1] + vu * u0[1], -v[2] + vu * u0[2]
        tn = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        if tn <= 1e-300 * nv:
            # -v is +-u0: the whole circle has one value; any tangent will do
            t0, t1, t2 = u0[1] - u0[2], u0[2] - u0[0], u0[0] - u0[1]
            tu = t0 * u0[0] + t1 * u0[1] + t2 * u0[2]
            t0, t1, t2 = t0 - tu * u0[0], t1 - tu * u0[1], t2 - tu * u0[2]
            tn = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        x0, x1, x2 = cr * u0[0] + sr * t0 / tn, cr * u0[1] + sr * t1 / tn, cr * u0[2] + sr * t2 / tn
        if _in_halfspaces(units, k, signs, x0, x1, x2):
            mv = v[0] * x0 + v[1] * x1 + v[2] * x2
            if mv < m:
                m = mv
                cand[0], cand[1], cand[2] = x0, x1, x2
        # 3. the minimiser on each great circle s_j . u = 0
        for j in range(k):
            vs = v[0] * units[j, 0] + v[1] * units[j, 1] + v[2] * units[j, 2]
            t0, t1, t2 = v[0] - vs * units[j, 0], v[1] - vs * units[j, 1], v[2] - vs * units[j, 2]
            tn = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            if tn > 0.0:
                x0, x1, x2 = -t0 / tn, -t1 / tn, -t2 / tn
                if _in_cap(u0, chord, x0, x1, x2) and _in_halfspaces(units, k, signs, x0, x1, x2):
                    mv = v[0] * x0 + v[1] * x1 + v[2] * x2
                    if mv < m:
                        m = mv
                        cand[0], cand[1], cand[2] = x0, x1, x2
        # 4. the vertices (their products with w and the segments are in the table)
        for q in range(npts):
            if V[q, 7] == 0.0:
                continue
            mv = V[q, 8]
            feasible = True
            for j in range(k):
                if signs[j] * V[q, 5 + j] < -PLANE_SLACK:
                    feasible = False
                mv += signs[j] * V[q, 3 + j]
            if feasible and mv < m:
                m = mv
                cand[0], cand[1], cand[2] = V[q, 0], V[q, 1], V[q, 2]
        if m < lb:
            lb = m
            arg[0], arg[1], arg[2] = cand[0], cand[1], cand[2]
    if lb == np.inf:
        # every candidate rejected by rounding (not expected): fall back to the crude bound
        lb = -norm3(w)
        for j in range(k):
            lb -= norm3(S[j])
    return r + lb


#: Bound of the third derivative of the Euclidean norm along a line, ``max |d^3 |y| / dt^3| =
#: 2 / sqrt(3) |d|^3 / |y|^2`` (the cell bound's and :func:`support.local_cap`'s remainders).
NORM_THIRD = 1.1547005383792517
#: The same for the fourth derivative, ``max |d^4 |y| / dt^4| = 3 |d|^4 / |y|^3``: along the line,
#: ``|y| = |d| sqrt(x^2 + h^2)`` and ``|d^4 sqrt(x^2 + h^2) / dx^4| = 3 h^2 |4 x^2 - h^2| / (x^2 + h^2)^(7/2)``,
#: at most ``3 / (x^2 + h^2)^(3/2)``.
NORM_FOURTH = 3.0


@njit(cache=True, inline="always")
def third_derivative_terms(ny, ya, yb, haa, hab, hbb):
    """The third derivative of ``|L^T (u + t)|`` at ``t = 0`` on the plane spanned by the units ``a``, ``b``
    (perpendicular to ``u``), from :func:`two_ellipsoid._ellipsoid_terms`'s values there: its components
    ``(T_aaa, T_aab, T_abb, T_bbb)``, by ``D^3 |y| [p, q, r] = 3 (y.p)(y.q)(y.r) / |y|^5 - ((p.q)(y.r) +
    (p.r)(y.q) + (q.r)(y.p)) / |y|^3``."""
    inv = 1.0 / ny
    return (-3.0 * ya * haa * inv, -(yb * haa + 2.0 * ya * hab) * inv, -(ya * hbb + 2.0 * yb * hab) * inv,
            -3.0 * yb * hbb * inv)


@njit(cache=True, inline="always")
def cubic_norm(taaa, taab, tabb, tbbb):
    """A bound of ``max_{|t| = 1} |T(t, t, t)|`` for a symmetric tensor on the plane (Cauchy-Schwarz against
    ``(t1^3, sqrt(3) t1^2 t2, sqrt(3) t1 t2^2, t2^3)``, a unit vector)."""
    return np.sqrt(taaa * taaa + 3.0 * taab * taab + 3.0 * tabb * tabb + tbbb * tbbb)
#: Newton steps on the multiplier of the trust-region bound (any multiplier gives a valid bound), and
#: the least eigenvalue of ``B + nu I`` relative to ``|B|`` it keeps (its condition number at most 1e6).
TRUST_STEPS = 6
CONDITION_MARGIN = 1e-6


@njit(cache=True, error_model="numpy")
def taylor_cell_bound(u0, half_chord, c, r, L, ne, S, k, dmax, dmin):
    """Second-order lower bound of ``H`` over the cap of half chord ``sin(rho / 2)`` around the unit
    ``u0`` (``-inf`` where it does not apply: ``F(u0) < 0``, or ``rho > pi / 3``).

    In the chart ``v = (u0 + t) / |u0 + t|``, ``t`` perpendicular to ``u0`` and ``|t| <= tau = tan(rho)``,
    ``H(v) >= r + m`` iff ``phi(t) = F(u0 + t) - m |u0 + t| >= 0`` for the positively homogeneous
    ``F = H - r``. The segments whose kink circle misses the cap have one sign on it and are linear;
    one whose circle crosses it enters by its minorant ``xi s . v`` (``|xi| <= 1``, chosen to cancel the
    tangential gradient along it at ``u0``). By Taylor's theorem, with ``g`` and ``A`` the tangential
    gradient and Hessian of ``F`` at ``u0`` and ``K3`` a bound of the ellipsoid terms' third
    derivatives on the chart's disc (as in :func:`support.local_cap`), for ``m <= F(u0)`` and
    ``F(u0) >= 0`` (``m |u0 + t| <= m (1 + |t|^2 / 2)`` for ``m >= 0``, ``<= m`` otherwise),

        phi(t) >= F(u0) - m + g . t + t^T (A - F(u0) I) t / 2 - E,   E = K3 tau^3 / 6,

    so ``m = F(u0) + T - E`` is a bound, ``T`` a lower bound of the trust-region problem
    ``min_{|t| <= tau} g . t + t^T B t / 2`` (:func:`_trust_region_bound`). One order further, with ``T3``
    the third derivative of the ellipsoid terms at ``u0`` (:func:`third_derivative_terms`) and ``K4`` a
    bound of their fourth derivatives on the disc, ``E = |T3| tau^3 / 6 + K4 tau^4 / 24`` holds as well;
    the smaller of the two is used. ``|T3|`` is often several times below ``K3``: the terms' third
    derivatives partly cancel, and ``K3`` takes each at its worst over all directions and the disc.
    Exact to second order where :func:`cell_lower_bound` is exact to first: near a flat minimum the
    search's cells stop splitting much sooner.

    Parameters
    ----------
    u0 : array, shape (3,)
    half_chord : float
        ``sin(rho / 2)`` of the cap's angular radius ``rho``.
    c, r, L, ne, S, k
        As in :func:`cell_lower_bound`.
    dmax, dmin : arrays, shape (ne,)
        The largest and least semi-axis of each ellipsoid (the column norms of ``L[e]``).

    Returns
    -------
    float
    """
    cq = np.sqrt(1.0 - half_chord * half_chord)
    sr = 2.0 * half_chord * cq
    cr = 1.0 - 2.0 * half_chord * half_chord
    if not cr >= 0.5:
        return -np.inf
    tau = sr / cr * (1.0 + 1e-12) + 1e-300
    a0, a1, a2 = perpendicular_unit(u0[0], u0[1], u0[2])
    b0, b1, b2 = u0[1] * a2 - u0[2] * a1, u0[2] * a0 - u0[0] * a2, u0[0] * a1 - u0[1] * a0
    # F(u0) (= grad . u0 by homogeneity) and the gradient in the basis a, b: the centre, the segments of
    # one sign on the cap, the ellipsoids; the ellipsoid terms' Hessian; K3; the size the rounding is
    # relative to
    wx, wy, wz = c[0], c[1], c[2]
    crossing = 0
    for j in range(k):
        sn = norm3(S[j])
        us = (S[j, 0] * u0[0] + S[j, 1] * u0[1] + S[j, 2] * u0[2]) / sn
        if abs(us) <= sr * (1.0 + 2.0 * CHORD_SLACK) + 1e-15:
            crossing |= 1 << j
            continue
        sg = 1.0 if us > 0.0 else -1.0
        wx, wy, wz = wx + sg * S[j, 0], wy + sg * S[j, 1], wz + sg * S[j, 2]
    f0 = wx * u0[0] + wy * u0[1] + wz * u0[2]
    g1 = wx * a0 + wy * a1 + wz * a2
    g2 = wx * b0 + wy * b1 + wz * b2
    A11, A12, A22 = 0.0, 0.0, 0.0
    T1, T2, T3, T4 = 0.0, 0.0, 0.0, 0.0
    k3 = 0.0
    k4 = 0.0
    size = abs(r)
    for e in range(ne):
        ny, ya, yb, haa, hab, hbb = _ellipsoid_terms(L, e, u0[0], u0[1], u0[2], a0, a1, a2, b0, b1, b2)
        f0 += ny
        g1 += ya
        g2 += yb
        A11 += haa
        A12 += hab
        A22 += hbb
        t1, t2, t3, t4 = third_derivative_terms(ny, ya, yb, haa, hab, hbb)
        T1, T2, T3, T4 = T1 + t1, T2 + t2, T3 + t3, T4 + t4
        low = max(dmin[e], ny - dmax[e] * tau)
        if not low > 0.0:
            return -np.inf
        d3 = dmax[e] * dmax[e] * dmax[e] / (low * low)
        k3 += d3
        k4 += d3 * dmax[e] / low
        size += ny + dmax[e] * dmax[e] / low
    # a crossing segment: |s . v| >= xi s . v, xi cancelling the tangential gradient along s
    for j in range(k):
        if not (crossing >> j) & 1:
            continue
        sa = S[j, 0] * a0 + S[j, 1] * a1 + S[j, 2] * a2
        sb = S[j, 0] * b0 + S[j, 1] * b1 + S[j, 2] * b2
        tt = sa * sa + sb * sb
        xi = min(1.0, max(-1.0, -(g1 * sa + g2 * sb) / tt)) if tt > 0.0 else 0.0
        f0 += xi * (S[j, 0] * u0[0] + S[j, 1] * u0[1] + S[j, 2] * u0[2])
        g1 += xi * sa
        g2 += xi * sb
    if not f0 >= 0.0:
        return -np.inf
    size += f0
    # the remainder after the second-order terms: third order with K3, or the third derivative at u0
    # and fourth order with K4, whichever is less (the latter wins on all but the largest cells)
    tau3 = tau * tau * tau
    remainder = min(NORM_THIRD * k3 * tau3 / 6.0,
                    cubic_norm(T1, T2, T3, T4) * tau3 / 6.0 + NORM_FOURTH * k4 * tau3 * tau / 24.0)
    trust = _trust_region_bound(g1, g2, A11 - f0, A12, A22 - f0, tau)
    # rounding: the data are exact to ulps of size (the Hessian's entries are at most of order size)
    slack = 1e-13 * size + 1e-9 * abs(trust) + 1e-14 * (abs(g1) + abs(g2)) * tau
    bound = r + f0 + trust - remainder - slack
    return bound if bound > -np.inf else -np.inf  # NaN from degenerate data: no bound


@njit(cache=True, error_model="numpy")
def _trust_region_bound(g1, g2, B11, B12, B22, tau):
    """A lower bound of ``min_{|t| <= tau} g . t + t^T B t / 2`` for a symmetric 2 x 2 ``B``.

    Weak duality: for any ``nu >= 0`` with ``B + nu I`` positive definite the minimum is at least
    ``-g^T (B + nu I)^{-1} g / 2 - nu tau^2 / 2``; Newton steps on ``1 / |(B + nu I)^{-1} g| = 1 / tau`` (the
    secular equation, nearly linear in ``nu``) make it exact at convergence. ``-inf`` where ``B + nu I`` is
    not positive definite in floating point (the multiplier at the edge of its range, or data not finite);
    divisions by zero on the way give inf or NaN, which the steps and that test reject."""
    least = 0.5 * (B11 + B22) - np.sqrt(0.25 * (B11 - B22) * (B11 - B22) + B12 * B12)
    # B + nu I no worse conditioned than 1e6: its inverse's rounding stays within the caller's slack
    # (and above 0 when B is: the linear term alone has its minimum at nu = |g| / tau)
    margin = CONDITION_MARGIN * (abs(B11) + abs(B22) + 2.0 * abs(B12) + (abs(g1) + abs(g2)) / tau) + 1e-300
    floor = max(0.0, margin - least)
    if least >= margin:
        det = B11 * B22 - B12 * B12
        t1 = (B22 * g1 - B12 * g2) / det
        t2 = (B11 * g2 - B12 * g1) / det
        if t1 * t1 + t2 * t2 <= tau * tau:
            return -0.5 * (g1 * t1 + g2 * t2)  # the unconstrained minimum is inside the disc
    nu = floor
    for _ in range(TRUST_STEPS):
        p11, p22 = B11 + nu, B22 + nu
        det = p11 * p22 - B12 * B12
        t1 = (p22 * g1 - B12 * g2) / det
        t2 = (p11 * g2 - B12 * g1) / det
        tn2 = t1 * t1 + t2 * t2
        if not tn2 > 0.0:
            break
        # d|t|/dnu = -t . (B + nu I)^{-1} t / |t|
        s1 = (p22 * t1 - B12 * t2) / det
        s2 = (p11 * t2 - B12 * t1) / det
        tn = np.sqrt(tn2)
        if abs(tn - tau) <= 1e-7 * tau:
            break  # converged: the dual falls short of the minimum by O(nu (|t| - tau)^2)
        nxt = nu - (1.0 / tn - 1.0 / tau) * tn2 * tn / (t1 * s1 + t2 * s2)
        nu = nxt if nxt > floor else floor
    p11, p22 = B11 + nu, B22 + nu
    det = p11 * p22 - B12 * B12
    if not (p11 > 0.0 and det > 0.0 and nu < np.inf):
        return -np.inf
    value = -0.5 * (p22 * g1 * g1 - 2.0 * B12 * g1 * g2 + p11 * g2 * g2) / det - 0.5 * nu * tau * tau
    return value if value > -np.inf else -np.inf  # NaN: no bound


@njit(cache=True, inline="always")
def semi_axis_range(L, e):
    """``(largest, least)`` semi-axis of ellipsoid ``e``: the column norms of ``L[e]`` (2, 3, 3)."""
    dmax, dmin = 0.0, np.inf
    for a in range(3):
        d = np.sqrt(L[e, 0, a] * L[e, 0, a] + L[e, 1, a] * L[e, 1, a] + L[e, 2, a] * L[e, 2, a])
        dmax = max(dmax, d)
        dmin = min(dmin, d)
    return dmax, dmin


@njit(cache=True, inline="always")
def _face_point(face, s, t, out):
    axis = face // 2
    out[axis] = 1.0 - 2.0 * (face % 2)
    out[(axis + 1) % 3] = s
    out[(axis + 2) % 3] = t
    inv = 1.0 / norm3(out)
    for i in range(3):
        out[i] *= inv


@njit(cache=True, inline="always")
def _cell_cap(face, s0, t0, size, centre, corner):
    """Centre (written to ``centre``) and half chord ``sin(rho / 2)`` of the cap of angular radius
    ``rho`` that holds a cube-face cell (rounded up)."""
    _face_point(face, s0 + 0.5 * size, t0 + 0.5 * size, centre)
    chord2 = 0.0
    for cs in (0.0, 1.0):
        for ct in (0.0, 1.0):
            _face_point(face, s0 + cs * size, t0 + ct * size, corner)
            d0, d1, d2 = corner[0] - centre[0], corner[1] - centre[1], corner[2] - centre[2]
            chord2 = max(chord2, d0 * d0 + d1 * d1 + d2 * d2)
    return min(1.0, 0.5 * np.sqrt(chord2)) * (1.0 + 2e-12) + 1e-16


@njit(cache=True)
def _probe(u, c, r, L, ne, S, k, best, ubest, margin):
    """``H`` at ``u`` (normalised in place); replaces the best if lower by more than ``margin`` (the caller's
    best is usually a polished minimiser, which a point of equal value to the last bits must not
    replace)."""
    n = norm3(u)
    if not n > 0.0:
        return best
    for i in range(3):
        u[i] /= n
    h = support_value(u, c, r, L, ne, S, k)
    if h < best - margin:
        for i in range(3):
            ubest[i] = u[i]
        return h
    return best


@njit(cache=True)
def branch_and_bound(c, r, L, ne, S, k, best, ubest, tol, cap_centres, caps, stop_below):
    """Lower ``best`` to within ``tol`` of ``min_{|u| = 1} H(u)``; ``ubest`` follows.

    Cells inside a cap (angular radius ``caps[q]`` around ``cap_centres[q]``) are skipped: the caller
    has proven ``H >= best - tol`` there (:func:`support.local_cap`; a radius of 0: no cap). The search
    stops early once ``best`` falls below ``stop_below``: the caller can then polish the new basin's
    minimum and start again with a cap there too, instead of splitting that neighbourhood down to the
    tolerance (``-inf``: never).

    Parameters
    ----------
    c, r, L, ne, S, k
        As in :func:`cell_lower_bound`.
    best : float
        Best value known so far (``H(ubest)``; ``inf`` if none).
    ubest : array, shape (3,)
        Its direction, updated in place.
    tol : float
        Absolute tolerance of the certificate.
    cap_centres : array, shape (m, 3)
    caps : array, shape (m,)
        Angular radii (rad).
    stop_below : float

    Returns
    -------
    best : float
    status : int
        ``CERTIFIED``; ``OUT_OF_CELLS`` if the cell budget ran out, or ``STOPPED`` below ``stop_below``
        (either way the value is the best found, not proven).
    examined : int
        Cells examined.
    """
    heap = np.empty(HEAP_CAPACITY)
    cells = np.empty((HEAP_CAPACITY, 4))  # face, s0, t0, size
    n = np.intp(0)  # not a literal 0: numba would compile the callees once more, for Literal[int](0)
    scratch = np.empty((18, 3))
    units = np.empty((3, 3))
    segment_units(S, k, units)
    vertices = np.empty((VERTICES, VERTEX_COLUMNS))
    # each ellipsoid's largest and least semi-axis (the second-order bound's third derivatives)
    axes = np.empty((2, ne))
    for e in range(ne):
        axes[0, e], axes[1, e] = semi_axis_range(L, e)
    # sine and cosine of half of each cap's radius (shrunk by a relative 1e-9) for the cells' test
    cap_half = np.empty((caps.shape[0], 2))
    for q in range(caps.shape[0]):
        cap_half[q, 0] = np.sin(0.5 * caps[q] * (1.0 - 1e-9))
        cap_half[q, 1] = np.cos(0.5 * caps[q] * (1.0 - 1e-9))
    examined = 0
    step = 2.0 / START_CELLS
    for face in range(6):
        for a in range(START_CELLS):
            for b in range(START_CELLS):
                lb, best = _examine(face, -1.0 + a * step, -1.0 + b * step, step, c, r, L, ne, S, k, best,
                                    ubest, tol, scratch, units, vertices, cap_centres, caps, cap_half,
                                    axes)
                examined += 1
                if best < stop_below:
                    return best, STOPPED, examined
                n = _heap_push(heap, cells, n, lb, face, -1.0 + a * step, -1.0 + b * step, step)
    # Best first: the cell of least bound is split until no cell can beat the best by tol.
    status = CERTIFIED
    while n > 0:
        lb = heap[0]
        if lb >= best - tol:
            break
        face, s0, t0, size = int(cells[0, 0]), cells[0, 1], cells[0, 2], cells[0, 3]
        n = _heap_pop(heap, cells, n)
        if size < MIN_SIZE:
            continue  # resolved below what the bound can tell; the polish takes over
        if examined + 4 > MAX_CELLS or n + 4 > HEAP_CAPACITY:
            status = OUT_OF_CELLS
            break
        half = 0.5 * size
        for cs in (0.0, 1.0):
            for ct in (0.0, 1.0):
                clb, best = _examine(face, s0 + cs * half, t0 + ct * half, half, c, r, L, ne, S, k, best,
                                     ubest, tol, scratch, units, vertices, cap_centres, caps, cap_half,
                                     axes)
                examined += 1
                if best < stop_below:
                    return best, STOPPED, examined
                if clb < best - tol:
                    n = _heap_push(heap, cells, n, clb, face, s0 + cs * half, t0 + ct * half, half)
    return best, status, examined


# inlined (as is _cell_cap): a call passing its twenty arrays cost about a tenth of a cell
@njit(cache=True, inline="always")
def _examine(face, s0, t0, size, c, r, L, ne, S, k, best, ubest, tol, scratch, units, vertices, cap_centres, caps,
             cap_half, axes):
    """Bound a cell and, unless the bound discards it, probe it (its centre and the nearest points of
    the kink circles through it). ``units``: :func:`segment_units`; ``vertices``: work space of
    :func:`_cap_vertices`; ``cap_half`` (m, 2): the sine and cosine of half of each cap's radius;
    ``axes`` (2, ne): each ellipsoid's largest and least semi-axis. The first-order bound first, then
    the same bound linearised halfway to its own minimum, and the second-order one (about as costly
    again) only where neither discards the cell.

    Returns ``(lower_bound, best)``; the bound is ``inf`` for a cell inside a proven cap."""
    centre = scratch[16]
    probe = scratch[17]
    half_chord = _cell_cap(face, s0, t0, size, centre, probe)
    half_cos = np.sqrt(1.0 - half_chord * half_chord)
    for q in range(caps.shape[0]):
        if not caps[q] > 0.0:
            continue
        # inside when angle(centre, cap centre) + rho <= cap, in half angles (no trigonometry per cell):
        # sin(angle / 2) = |centre - cap centre| / 2 <= sin(cap / 2) cos(rho / 2) - cos(cap / 2) sin(rho / 2)
        lim = cap_half[q, 0] * half_cos - cap_half[q, 1] * half_chord - 1e-16
        d0 = centre[0] - cap_centres[q, 0]
        d1 = centre[1] - cap_centres[q, 1]
        d2 = centre[2] - cap_centres[q, 2]
        if lim > 0.0 and 0.25 * (d0 * d0 + d1 * d1 + d2 * d2) <= lim * lim:
            return np.inf, best
    npts, fixed, negative = _cap_vertices(centre, half_chord, S, units, k, vertices)
    w = scratch[0]
    ellipsoid_minorant(c, L, ne, centre, w)
    lb = _cap_minimum(centre, half_chord, w, r, S, units, k, vertices, npts, fixed, negative, scratch)
    if lb < best - tol:
        # linearised again halfway to where that bound is least: on a cell on a slope of H the minorants
        # are then tight near the cell's low side, where the minimum is, instead of at its centre
        lin = scratch[15]
        arg = scratch[13]
        for i in range(3):
            lin[i] = 0.5 * (centre[i] + arg[i])
        n = norm3(lin)
        if n > 0.0:
            for i in range(3):
                lin[i] /= n
            ellipsoid_minorant(c, L, ne, lin, w)
            again = _cap_minimum(centre, half_chord, w, r, S, units, k, vertices, npts, fixed, negative, scratch)
            if again > lb:  # (a NaN from degenerate data is never taken)
                lb = again
    if lb < best - tol:
        lb = max(lb, taylor_cell_bound(centre, half_chord, c, r, L, ne, S, k, axes[0], axes[1]))
    if lb >= best - tol:
        return lb, best  # discarded: no point of it can lower the best by more than tol, so no probe
    best = _probe(centre, c, r, L, ne, S, k, best, ubest, 1e-3 * tol)
    # Minima very often sit on a kink circle, where H grows linearly across: probe the circles'
    # points nearest to the centre too, or no centre would get within tol of such a minimum.
    for j in range(k):
        us = dot3(units[j], centre)
        if abs(us) < 2.0 * half_chord * half_cos:  # sin(rho)
            for i in range(3):
                probe[i] = centre[i] - us * units[j, i]
            best = _probe(probe, c, r, L, ne, S, k, best, ubest, 1e-3 * tol)
    return lb, best


@njit(cache=True)
def _heap_push(heap, cells, n, key, face, s0, t0, size):
    i = n
    heap[i] = key
    cells[i, 0], cells[i, 1], cells[i, 2], cells[i, 3] = face, s0, t0, size
    while i > 0:
        parent = (i - 1) // 2
        if heap[parent] <= heap[i]:
            break
        _swap(heap, cells, i, parent)
        i = parent
    return n + 1


@njit(cache=True)
def _heap_pop(heap, cells, n):
    n -= 1
    if n == 0:
        return 0
    heap[0] = heap[n]
    for q in range(4):
        cells[0, q] = cells[n, q]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= n:
            break
        child = left
        if left + 1 < n and heap[left + 1] < heap[left]:
            child = left + 1
        if heap[i] <= heap[child]:
            break
        _swap(heap, cells, i, child)
        i = child
    return n


@njit(cache=True, inline="always")
def _swap(heap, cells, i, j):
    heap[i], heap[j] = heap[j], heap[i]
    for q in range(4):
        cells[i, q], cells[j, q] = cells[j, q], cells[i, q]
