"""Every foot of a normal from a point to an ellipse or an ellipsoid.

For the axis-aligned ellipse/ellipsoid ``sum (x_i / e_i)^2 = 1`` and a query point ``y``, a surface
point ``x`` whose normal line passes through ``y`` satisfies ``x_i = e_i^2 y_i / (t + e_i^2)`` for a
real ``t`` solving the secular equation

    G(t) = sum_i (e_i y_i / (t + e_i^2))^2 = 1,

and ``y = x + t n`` with the outward normal ``n_i = x_i / e_i^2 = y_i / (t + e_i^2)``; ``t > 0`` outside.
``G`` is convex between consecutive poles ``-e_i^2``: it has one root right of the last pole (the
closest point, as in Eberly, "Distance from a point to an ellipse, an ellipsoid, or a
hyperellipsoid"), one left of the first pole (the farthest point) and zero or two in each gap
between poles. Each root is bracketed and found by bisection to the last bit, so no starting guess
can mislead it. When ``y_i = 0`` the pole ``-e_i^2`` loses its weight and the critical points with
``t = -e_i^2`` (``x_i`` free, fixed by the constraint) are added explicitly. Equal semi-axes merge
their poles. The caller gets all critical directions, so the minimum over them is global.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Upper bound on the number of normals returned (6 roots + 2 per degenerate pole + 2 per axis).
MAX_FEET = 20


@njit(cache=True)
def _f(t, e2, w, n):
    total = -1.0
    for i in range(n):
        if w[i] > 0.0:
            d = t + e2[i]
            if d == 0.0:
                return np.inf
            total += w[i] / (d * d)
    return total


@njit(cache=True)
def _df(t, e2, w, n):
    total = 0.0
    for i in range(n):
        if w[i] > 0.0:
            d = t + e2[i]
            if d == 0.0:
                continue  # only reached at a merged pole's neighbour; the bracket logic copes
            total -= 2.0 * w[i] / (d * d * d)
    return total


@njit(cache=True)
def _bisect_f(lo, hi, e2, w, n, f_lo_positive):
    """Root of G - 1 in (lo, hi), given the sign at lo (the sign at hi is the opposite)."""
    for _ in range(400):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        v = _f(mid, e2, w, n)
        if v == 0.0:
            return mid
        if (v > 0.0) == f_lo_positive:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit(cache=True)
def _bisect_df(lo, hi, e2, w, n):
    """Zero of the increasing G' in (lo, hi)."""
    for _ in range(400):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        v = _df(mid, e2, w, n)
        if v == 0.0:
            return mid
        if v < 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit(cache=True)
def _foot(t, y, e, e2, n, x):
    """Surface point ``x_i = e_i^2 y_i / (t + e_i^2)``; components whose pole ``t`` sits on
    (numerically: a root within one ulp of a pole) are completed from the surface equation."""
    rad = 1.0
    for i in range(n):
        d = t + e2[i]
        if d != 0.0:
            x[i] = e2[i] * y[i] / d
            rad -= x[i] * x[i] / e2[i]
    for i in range(n):
        if t + e2[i] == 0.0:
            x[i] = e[i] * np.sqrt(max(rad, 0.0))
            if y[i] < 0.0:
                x[i] = -x[i]
            rad = 0.0


@njit(cache=True)
def _push_root(t, y, e, e2, n, out, count):
    x = np.empty(n)
    _foot(t, y, e, e2, n, x)
    norm = 0.0
    for i in range(n):
        out[count, i] = x[i] / e2[i]  # outward normal
        norm += out[count, i] * out[count, i]
    if norm > 0.0 and np.isfinite(norm):
        return count + 1
    return count


@njit(cache=True)
def normal_feet(e, y, out):
    """Outward normals at every foot of a normal from ``y`` to an axis-aligned ellipse/ellipsoid.

    Parameters
    ----------
    e : array, shape (n,)
        Semi-axes, n = 2 or 3, each > 0.
    y : array, shape (n,)
        Query point in the shape's local frame.
    out : array, shape (MAX_FEET, n)
        Written with (unnormalised) outward normals, one per critical point, plus the axis
        directions, which are critical whenever ``y`` lies on axes.

    Returns
    -------
    count : int
        Number of rows of ``out`` written.
    """
    n = e.shape[0]
    e2 = e * e
    w = np.empty(n)
    ymax = 0.0
    emax = 0.0
    for i in range(n):
        w[i] = e2[i] * y[i] * y[i]
        ymax = max(ymax, abs(y[i]))
        emax = max(emax, e[i])
    count = 0
    # Axis directions first: exact critical points when y is on the axes (e.g. the centre).
    for i in range(n):
        for sgn in (1.0, -1.0):
            for j in range(n):
                out[count, j] = 0.0
            out[count, i] = sgn
            count += 1
    # Distinct poles, ascending (-e_max^2 first), with merged weights.
    order = np.argsort(-e2)
    poles = np.empty(n)
    weight = np.empty(n)
    npoles = 0
    for k in range(n):
        i = order[k]
        p = -e2[i]
        # Semi-axes equal to ~1e-13 share a pole: the gap between them is too narrow for floats.
        if npoles > 0 and p - poles[npoles - 1] <= 1e-13 * abs(p):
            weight[npoles - 1] += w[i]
        else:
            poles[npoles] = p
            weight[npoles] = w[i]
            npoles += 1
    ynorm = 0.0
    for i in range(n):
        ynorm += y[i] * y[i]
    ynorm = np.sqrt(ynorm)
    reach = emax * ynorm
    if reach > 0.0:
        # Right of the last pole: G decreases to 0; one root (the closest point).
        lo = poles[npoles - 1]
        if weight[npoles - 1] > 0.0 or _f(lo, e2, w, n) > 0.0:
            hi = max(reach, lo + reach)
            count = _push_root(_bisect_f(lo, hi, e2, w, n, True), y, e, e2, n, out, count)
        # Left of the first pole: G increases from 0; one root (the farthest point).
        hi = poles[0]
        if weight[0] > 0.0 or _f(hi, e2, w, n) > 0.0:
            lo = hi - reach - abs(hi)
            count = _push_root(_bisect_f(lo, hi, e2, w, n, False), y, e, e2, n, out, count)
        # Gaps between poles: G convex, zero or two roots around its minimum.
        for k in range(npoles - 1):
            lo = poles[k]
            hi = poles[k + 1]
            lo_inf = weight[k] > 0.0
            hi_inf = weight[k + 1] > 0.0
            if not lo_inf and _df(lo, e2, w, n) >= 0.0:
                tm = lo
            elif not hi_inf and _df(hi, e2, w, n) <= 0.0:
                tm = hi
            else:
                tm = _bisect_df(lo, hi, e2, w, n)
            fm = _f(tm, e2, w, n)
            if fm == 0.0:
                count = _push_root(tm, y, e, e2, n, out, count)
            elif fm < 0.0:
                if tm > lo and (lo_inf or _f(lo, e2, w, n) > 0.0):
                    count = _push_root(_bisect_f(lo, tm, e2, w, n, True), y, e, e2, n, out, count)
                if tm < hi and (hi_inf or _f(hi, e2, w, n) > 0.0):
                    count = _push_root(_bisect_f(tm, hi, e2, w, n, False), y, e, e2, n, out, count)
    # Weightless poles: t = -e_i^2 with x_i free.
    for k in range(npoles):
        if weight[k] > 0.0:
            continue
        t = poles[k]
        rad = 1.0
        first = -1
        for j in range(n):
            if abs(e2[j] + t) <= 1e-13 * abs(t):
                if first < 0:
                    first = j
            else:
                xj = e2[j] * y[j] / (e2[j] + t)
                rad -= xj * xj / e2[j]
        if rad < 0.0 or first < 0:
            continue
        for sgn in (1.0, -1.0):
            for j in range(n):
                if abs(e2[j] + t) <= 1e-13 * abs(t):
                    out[count, j] = 0.0
                else:
                    out[count, j] = y[j] / (e2[j] + t)
            out[count, first] = sgn * np.sqrt(rad) * e[first] / e2[first]
            count += 1
    return count


@njit(cache=True)
def closest_point(e, y, x_out):
    """Closest surface point of an axis-aligned ellipse/ellipsoid and the signed distance to it.

    Uses the largest root of the secular equation (right of the last pole), with the weightless
    pole of a point on the smallest axis' plane handled as in Eberly's algorithm.

    Parameters
    ----------
    e : array, shape (n,)
        Semi-axes.
    y : array, shape (n,)
        Query point, local frame.
    x_out : array, shape (n,)
        Written with the closest surface point.

    Returns
    -------
    signed_distance : float
        Negative inside.
    """
    n = e.shape[0]
    e2 = e * e
    w = np.empty(n)
    emin2 = np.inf
    level = 0.0
    for i in range(n):
        w[i] = e2[i] * y[i] * y[i]
        emin2 = min(emin2, e2[i])
        level += y[i] * y[i] / e2[i]
    inside = level < 1.0
    lo = -emin2
    wlast = 0.0
    for i in range(n):
        if e2[i] - emin2 <= 1e-13 * emin2:
            wlast += w[i]
    best = np.inf
    ynorm = 0.0
    emax = 0.0
    for i in range(n):
        ynorm += y[i] * y[i]
        emax = max(emax, e[i])
    reach = emax * np.sqrt(ynorm)
    if wlast > 0.0 or _f(lo, e2, w, n) > 0.0:
        t = _bisect_f(lo, max(reach, lo + reach), e2, w, n, True) if reach > 0.0 else 0.0
        _foot(t, y, e, e2, n, x_out)
        dist2 = 0.0
        for i in range(n):
            dist2 += (y[i] - x_out[i]) ** 2
        best = dist2
    if wlast == 0.0:
        # x_i free on the smallest axes: t = -emin^2.
        rad = 1.0
        first = -1
        xs = np.empty(n)
        for j in range(n):
            if e2[j] - emin2 <= 1e-13 * emin2:
                xs[j] = 0.0
                if first < 0:
                    first = j
            else:
                xs[j] = e2[j] * y[j] / (e2[j] - emin2)
                rad -= xs[j] * xs[j] / e2[j]
        if rad >= 0.0:
            xs[first] = e[first] * np.sqrt(rad)
            if y[first] < 0.0:
                xs[first] = -xs[first]
            dist2 = 0.0
            for i in range(n):
                dist2 += (y[i] - xs[i]) ** 2
            if dist2 < best:
                best = dist2
                for i in range(n):
                    x_out[i] = xs[i]
    d = np.sqrt(best)
    return -d if inside else d
