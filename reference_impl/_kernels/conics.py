"""Closest points and local minima of the distance from a point to an ellipse or an ellipsoid.

Axis-aligned ellipse/ellipsoid ``sum (x_i / e_i)^2 = 1`` and a query point ``y``: a surface point
whose normal passes through ``y`` is ``x_i = e_i^2 y_i / (t + e_i^2)`` for a root ``t`` of the
secular equation ``sum_i (e_i y_i)^2 / (t + e_i^2)^2 = 1``. The closest point is its largest root
(:func:`closest3`, :func:`closest2`), the second local minimum a root between the two smallest
poles (:func:`second_min3`, :func:`second_min2`), and a point on a principal plane adds the hard-case
points (:func:`hard_point3`, :func:`hard_point2`). The derivation is in ``docs/kernels.md``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..tolerance import tol

#: Newton iterations before giving up (never reached in tests; convergence takes 2-4).
MAX_NEWTON = 80
#: Point coordinates below this fraction of the largest semi-axis are treated as zero.
TINY = tol.tiny_coordinate


@njit(cache=True, inline="always")
def _pow2_scale(x):
    """A power of two ``2^-k`` with ``x * 2^-k`` in [0.5, 1): scaling by it is exact."""
    _, k = math.frexp(x)
    return math.ldexp(1.0, -k)


@njit(cache=True, inline="always")
def _safe_scale(x):
    """1 for sizes where the iteration cannot over/underflow, else :func:`_pow2_scale` (exact)."""
    if x > 1e-30 and x < 1e30:
        return 1.0
    return _pow2_scale(x)


@njit(cache=True, inline="always", error_model="numpy")
def _term(p, q, delta):
    """Contribution of one axis at ``delta``: ``(g, r, inv)`` with ``inv = 1 / (delta + q)``,
    ``g = (p inv)^2`` (``p = e y``) and ``r = delta inv`` in [0, 1] (0 for a weightless axis)."""
    if p == 0.0:
        return 0.0, 0.0, 0.0
    inv = 1.0 / (delta + q)
    v = p * inv
    return v * v, delta * inv, inv


@njit(cache=True, inline="always", error_model="numpy")
def _halley_step(g, s3, s4, delta, s3_abs):
    """Step of Halley's method on ``psi(delta) = G^(-1/2) - 1``.

    ``s3 = sum g_i r_i`` and ``s4 = sum g_i r_i^2`` with ``r_i = delta / d_i`` (so ``G' = -2 s3 / delta``,
    ``G'' = 6 s4 / delta^2``, all scale-free and bounded by G); with ``a = 1 - sqrt(G)`` the step
    ``-2 psi psi' / (2 psi'^2 - psi psi'')`` is ``-2 a s3 G delta / (2 s3^2 - 3 a (s3^2 - G s4))``, and
    Newton's ``-a G delta / s3`` when that denominator is not positive. At ``delta = 0`` (no weight on
    the nearest pole) Newton's step uses ``s3_abs = sum g_i / d_i``.
    """
    a = 1.0 - np.sqrt(g)
    if delta == 0.0:
        return -a * g / s3_abs
    den = 2.0 * s3 * s3 - 3.0 * a * (s3 * s3 - g * s4)
    if den > 0.0:
        return -2.0 * a * s3 * g * delta / den
    return -a * g * delta / s3


@njit(cache=True, error_model="numpy")
def closest3(e0, e1, e2, y0, y1, y2, g0, g1, g2):
    """Closest point of the ellipsoid with semi-axes ``e`` to ``y``.

    ``g`` is an optional guess of the unit normal at the closest point (all zeros: none); it only
    sets the starting point of the iteration.

    Returns
    -------
    tuple
        ``(sd, u0, u1, u2)``: the signed distance (negative inside) and the unit outward normal at
        the closest point (the direction minimising ``h_E(u) - y.u`` over unit ``u``).
    """
    # Exact rescaling (by a power of two) of extreme sizes.
    emax = max(e0, e1, e2)
    sc = _safe_scale(emax)
    e0, e1, e2, emax = e0 * sc, e1 * sc, e2 * sc, emax * sc
    # Coordinates below 1e-150 of the largest semi-axis are zero: the distance moves by less than
    # that, and the iteration's 1 / delta stays far from overflow.
    tiny = TINY * emax
    y0 = y0 * sc if abs(y0 * sc) >= tiny else 0.0
    y1 = y1 * sc if abs(y1 * sc) >= tiny else 0.0
    y2 = y2 * sc if abs(y2 * sc) >= tiny else 0.0
    em = min(e0, e1, e2)
    q0 = (e0 - em) * (e0 + em)
    q1 = (e1 - em) * (e1 + em)
    q2 = (e2 - em) * (e2 + em)
    p0, p1, p2 = e0 * y0, e1 * y1, e2 * y2
    on_pole = (p0 != 0.0 and q0 == 0.0) or (p1 != 0.0 and q1 == 0.0) or (p2 != 0.0 and q2 == 0.0)
    if not on_pole:
        g_at_pole = (p0 / q0 if p0 != 0.0 else 0.0) ** 2 + (p1 / q1 if p1 != 0.0 else 0.0) ** 2 \
            + (p2 / q2 if p2 != 0.0 else 0.0) ** 2
        if g_at_pole <= 1.0:
            # Hard case: t = -e_min^2; x_i from the other axes, x_min from the constraint.
            x0 = e0 * p0 / q0 if q0 > 0.0 else 0.0
            x1 = e1 * p1 / q1 if q1 > 0.0 else 0.0
            x2 = e2 * p2 / q2 if q2 > 0.0 else 0.0
            rad = 1.0 - (x0 / e0) ** 2 - (x1 / e1) ** 2 - (x2 / e2) ** 2
            xm = em * np.sqrt(max(rad, 0.0))
            if q0 == 0.0:
                x0 = xm
            elif q1 == 0.0:
                x1 = xm
            else:
                x2 = xm
            n0, n1, n2 = x0 / (e0 * e0), x1 / (e1 * e1), x2 / (e2 * e2)
            nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
            d = np.sqrt((y0 - x0) ** 2 + (y1 - x1) ** 2 + (y2 - x2) ** 2)
            return -d / sc, n0 / nn, n1 / nn, n2 / nn
    # Bracket: each term alone bounds the root from below; G <= (sum |p|)^2 / delta^2 from above.
    lo = max(0.0, abs(p0) - q0, abs(p1) - q1, abs(p2) - q2)
    hi = max(lo, abs(p0) + abs(p1) + abs(p2))
    delta = lo
    if g0 != 0.0 or g1 != 0.0 or g2 != 0.0:
        # Foot of the guessed normal: y ~ x + t n with x = D^2 g / |D g|, n = g / |D g|.
        dg = np.sqrt((e0 * g0) ** 2 + (e1 * g1) ** 2 + (e2 * g2) ** 2)
        guess = ((y0 * g0 + y1 * g1 + y2 * g2) - dg) * dg + em * em
        if guess > lo and guess < hi:
            delta = guess
    # Halley on psi = G^(-1/2) - 1, in scale-free sums (see _halley_step): cubic convergence.
    ia = ib = ic = 0.0
    fresh = False  # whether ia, ib, ic are 1 / (delta + q) at the final delta
    for _ in range(MAX_NEWTON):
        ga, ra, ia = _term(p0, q0, delta)
        gb, rb, ib = _term(p1, q1, delta)
        gc, rc, ic = _term(p2, q2, delta)
        fresh = True
        g = ga + gb + gc
        if g > 1.0:
            lo = delta
        else:
            hi = delta
        s3 = ga * ra + gb * rb + gc * rc
        s4 = ga * ra * ra + gb * rb * rb + gc * rc * rc
        step = _halley_step(g, s3, s4, delta, ga * ia + gb * ib + gc * ic)
        nd = delta + step
        if nd == delta:
            break  # converged to the last bit
        if not (nd > lo and nd < hi):
            nd = 0.5 * (lo + hi)
            if nd == lo or nd == hi:
                break  # the bracket is one ulp wide
        elif abs(step) < 1e-6 * delta:
            # Cubic convergence: the next step would be below the last bit. Move the reciprocals
            # along: 1 / (d + step) = (1 / d)(1 - e + e^2 - ...), e = step / d < 1e-6.
            delta = nd
            ea, eb, ec = step * ia, step * ib, step * ic
            ia, ib, ic = ia * (1.0 - ea + ea * ea), ib * (1.0 - eb + eb * eb), ic * (1.0 - ec + ec * ec)
            break
        delta = nd
        fresh = False
    if fresh:
        n0, n1, n2 = y0 * ia, y1 * ib, y2 * ic
    else:
        n0 = y0 / (delta + q0) if y0 != 0.0 else 0.0
        n1 = y1 / (delta + q1) if y1 != 0.0 else 0.0
        n2 = y2 / (delta + q2) if y2 != 0.0 else 0.0
    nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    inv = 1.0 / nn
    return (delta - em * em) * nn / sc, n0 * inv, n1 * inv, n2 * inv


@njit(cache=True, error_model="numpy")
def closest2(e0, e1, y0, y1, g0, g1):
    """Closest point of the ellipse with semi-axes ``e`` to ``y``: ``(sd, u0, u1)`` as :func:`closest3`."""
    emax = max(e0, e1)
    sc = _safe_scale(emax)
    e0, e1, emax = e0 * sc, e1 * sc, emax * sc
    tiny = TINY * emax
    y0 = y0 * sc if abs(y0 * sc) >= tiny else 0.0
    y1 = y1 * sc if abs(y1 * sc) >= tiny else 0.0
    em = min(e0, e1)
    q0 = (e0 - em) * (e0 + em)
    q1 = (e1 - em) * (e1 + em)
    p0, p1 = e0 * y0, e1 * y1
    on_pole = (p0 != 0.0 and q0 == 0.0) or (p1 != 0.0 and q1 == 0.0)
    if not on_pole:
        g_at_pole = (p0 / q0 if p0 != 0.0 else 0.0) ** 2 + (p1 / q1 if p1 != 0.0 else 0.0) ** 2
        if g_at_pole <= 1.0:
            x0 = e0 * p0 / q0 if q0 > 0.0 else 0.0
            x1 = e1 * p1 / q1 if q1 > 0.0 else 0.0
            rad = 1.0 - (x0 / e0) ** 2 - (x1 / e1) ** 2
            xm = em * np.sqrt(max(rad, 0.0))
            if q0 == 0.0:
                x0 = xm
            else:
                x1 = xm
            n0, n1 = x0 / (e0 * e0), x1 / (e1 * e1)
            nn = np.sqrt(n0 * n0 + n1 * n1)
            d = np.sqrt((y0 - x0) ** 2 + (y1 - x1) ** 2)
            return -d / sc, n0 / nn, n1 / nn
    lo = max(0.0, abs(p0) - q0, abs(p1) - q1)
    hi = max(lo, abs(p0) + abs(p1))
    delta = lo
    if g0 != 0.0 or g1 != 0.0:
        dg = np.sqrt((e0 * g0) ** 2 + (e1 * g1) ** 2)
        guess = ((y0 * g0 + y1 * g1) - dg) * dg + em * em
        if guess > lo and guess < hi:
            delta = guess
    ia = ib = 0.0
    fresh = False
    for _ in range(MAX_NEWTON):
        ga, ra, ia = _term(p0, q0, delta)
        gb, rb, ib = _term(p1, q1, delta)
        fresh = True
        g = ga + gb
        if g > 1.0:
            lo = delta
        else:
            hi = delta
        step = _halley_step(g, ga * ra + gb * rb, ga * ra * ra + gb * rb * rb, delta, ga * ia + gb * ib)
        nd = delta + step
        if nd == delta:
            break
        if not (nd > lo and nd < hi):
            nd = 0.5 * (lo + hi)
            if nd == lo or nd == hi:
                break
        elif abs(step) < 1e-6 * delta:
            delta = nd
            ea, eb = step * ia, step * ib
            ia, ib = ia * (1.0 - ea + ea * ea), ib * (1.0 - eb + eb * eb)
            break
        delta = nd
        fresh = False
    if fresh:
        n0, n1 = y0 * ia, y1 * ib
    else:
        n0 = y0 / (delta + q0) if y0 != 0.0 else 0.0
        n1 = y1 / (delta + q1) if y1 != 0.0 else 0.0
    nn = np.sqrt(n0 * n0 + n1 * n1)
    inv = 1.0 / nn
    return (delta - em * em) * nn / sc, n0 * inv, n1 * inv


# ----------------------------------------------------------------------------------------------
# The second local minimum: the right root of the gap between the two smallest poles.
# ----------------------------------------------------------------------------------------------


@njit(cache=True, inline="always", error_model="numpy")
def _gap_eval(delta, wp, wa, qa, wb, qb):
    """G and dG/d(delta) at ``t = pole - delta`` (``delta`` in (0, qa)); pole weight ``wp``,
    other poles at distances ``qa <= qb`` to the left with weights ``wa``, ``wb``."""
    g = 0.0
    dg = 0.0
    if wp > 0.0:
        inv = 1.0 / delta
        term = wp * inv * inv
        g += term
        dg -= 2.0 * term * inv
    if wa > 0.0:
        inv = 1.0 / (qa - delta)
        term = wa * inv * inv
        g += term
        dg += 2.0 * term * inv
    if wb > 0.0:
        inv = 1.0 / (qb - delta)
        term = wb * inv * inv
        g += term
        dg += 2.0 * term * inv
    return g, dg


@njit(cache=True, error_model="numpy")
def _gap_bisect_root(a, b, wp, wa, qa, wb, qb):
    """Root of the decreasing ``G - 1`` in ``(a, b]`` (``G(a) > 1 >= G(b)``), to the last bit."""
    for _ in range(1100):
        mid = 0.5 * (a + b)
        if not (mid > a and mid < b):
            break
        g, _ = _gap_eval(mid, wp, wa, qa, wb, qb)
        if g > 1.0:
            a = mid
        else:
            b = mid
    return b


@njit(cache=True, error_model="numpy")
def _gap_root(wp, wa, qa, wb, qb):
    """Smallest ``delta`` in (0, qa) with ``G = 1`` (see :func:`_gap_eval`), or -1 if there is none.

    ``G`` is convex on the gap and +inf at ``delta -> 0``, so it first decreases. Newton on
    ``G^(-1/2)`` climbs from ``sqrt(wp)`` (where the pole term alone makes ``G >= 1``); a step that
    lands where ``G <= 1`` brackets the root, and one that lands past the minimum of ``G`` (``dG >= 0``)
    with ``G > 1`` brackets the minimum, which is then located by bisection on ``dG`` and decides
    whether a root exists. Both rare cases finish by bisection to the last bit.
    """
    delta = np.sqrt(wp)
    if not (delta < qa):
        return -1.0
    hi = qa
    g, dg = _gap_eval(delta, wp, wa, qa, wb, qb)
    if not (g > 1.0):
        return delta
    for _ in range(MAX_NEWTON):
        if not (dg < 0.0):
            return -1.0
        nd = delta + 2.0 * g * (np.sqrt(g) - 1.0) / (-dg)
        if not (nd < hi):
            nd = 0.5 * (delta + hi)
        if not (nd > delta):
            return delta
        gn, dgn = _gap_eval(nd, wp, wa, qa, wb, qb)
        if not (gn > 1.0):
            return _gap_bisect_root(delta, nd, wp, wa, qa, wb, qb)
        if dgn >= 0.0:
            a, b = delta, nd
            for _ in range(1100):
                mid = 0.5 * (a + b)
                if not (mid > a and mid < b):
                    break
                _, dm = _gap_eval(mid, wp, wa, qa, wb, qb)
                if dm < 0.0:
                    a = mid
                else:
                    b = mid
            gm, _ = _gap_eval(b, wp, wa, qa, wb, qb)
            if gm > 1.0 + 1e-9:
                return -1.0
            if gm > 1.0:
                return b  # (numerically) a double root: keep the near-critical point
            return _gap_bisect_root(delta, b, wp, wa, qa, wb, qb)
        delta, g, dg = nd, gn, dgn
    return delta


@njit(cache=True, inline="always")
def _sort3(e0, e1, e2):
    """Indices of ``e`` in descending order."""
    i0, i1, i2 = 0, 1, 2
    v0, v1, v2 = e0, e1, e2
    if v0 < v1:
        v0, v1, i0, i1 = v1, v0, i1, i0
    if v1 < v2:
        v1, v2, i1, i2 = v2, v1, i2, i1
    if v0 < v1:
        v0, v1, i0, i1 = v1, v0, i1, i0
    return i0, i1, i2


@njit(cache=True, inline="always")
def _pick3(i, a, b, c):
    return a if i == 0 else (b if i == 1 else c)


@njit(cache=True, error_model="numpy")
def second_min3(e0, e1, e2, y0, y1, y2):
    """The second local minimum of the distance from ``y`` to the ellipsoid, if it exists.

    Returns ``(found, u0, u1, u2)`` with the unit outward normal at that foot.
    """
    sc = _pow2_scale(max(e0, e1, e2))
    e0, e1, e2 = e0 * sc, e1 * sc, e2 * sc
    y0 = y0 * sc if abs(y0 * sc) >= TINY else 0.0
    y1 = y1 * sc if abs(y1 * sc) >= TINY else 0.0
    y2 = y2 * sc if abs(y2 * sc) >= TINY else 0.0
    i0, i1, i2 = _sort3(e0, e1, e2)
    ea, eb, ec = _pick3(i0, e0, e1, e2), _pick3(i1, e0, e1, e2), _pick3(i2, e0, e1, e2)
    ya, yb, yc = _pick3(i0, y0, y1, y2), _pick3(i1, y0, y1, y2), _pick3(i2, y0, y1, y2)
    if not (eb > ec):
        return False, 0.0, 0.0, 0.0
    wc = (ec * yc) ** 2
    if wc == 0.0:
        return False, 0.0, 0.0, 0.0
    qb = (eb - ec) * (eb + ec)
    qa = (ea - ec) * (ea + ec)
    delta = _gap_root(wc, (eb * yb) ** 2, qb, (ea * ya) ** 2, qa)
    if not (delta > 0.0):
        return False, 0.0, 0.0, 0.0
    # t + e_i^2 = (e_i^2 - e_c^2) - delta
    na = ya / (qa - delta)
    nb = yb / (qb - delta)
    nc = -yc / delta
    nn = np.sqrt(na * na + nb * nb + nc * nc)
    out0 = na if i0 == 0 else (nb if i1 == 0 else nc)
    out1 = na if i0 == 1 else (nb if i1 == 1 else nc)
    out2 = na if i0 == 2 else (nb if i1 == 2 else nc)
    return True, out0 / nn, out1 / nn, out2 / nn


@njit(cache=True, error_model="numpy")
def second_min2(e0, e1, y0, y1):
    """The second local minimum of the distance from ``y`` to the ellipse: ``(found, u0, u1)``."""
    sc = _pow2_scale(max(e0, e1))
    e0, e1 = e0 * sc, e1 * sc
    y0 = y0 * sc if abs(y0 * sc) >= TINY else 0.0
    y1 = y1 * sc if abs(y1 * sc) >= TINY else 0.0
    if e0 >= e1:
        ea, eb, ya, yb, swap = e0, e1, y0, y1, False
    else:
        ea, eb, ya, yb, swap = e1, e0, y1, y0, True
    if not (ea > eb):
        return False, 0.0, 0.0
    wb = (eb * yb) ** 2
    if wb == 0.0:
        return False, 0.0, 0.0
    qa = (ea - eb) * (ea + eb)
    delta = _gap_root(wb, (ea * ya) ** 2, qa, 0.0, qa)
    if not (delta > 0.0):
        return False, 0.0, 0.0
    na = ya / (qa - delta)
    nb = -yb / delta
    nn = np.sqrt(na * na + nb * nb)
    if swap:
        return True, nb / nn, na / nn
    return True, na / nn, nb / nn


@njit(cache=True, error_model="numpy")
def hard_point3(e0, e1, e2, y0, y1, y2, i, sign):
    """The critical point with ``t = -e_i^2`` of a point with ``y_i = 0`` (normal, ``x_i`` of ``sign``).

    Returns ``(found, u0, u1, u2)``; ``found`` is False when the constraint leaves no room
    (``rad < 0``), ``y_i`` is not (numerically) zero, or an axis other than ``i`` has the same
    length and a non-zero coordinate.
    """
    sc = _pow2_scale(max(e0, e1, e2))
    e0, e1, e2 = e0 * sc, e1 * sc, e2 * sc
    y0 = y0 * sc if abs(y0 * sc) >= TINY else 0.0
    y1 = y1 * sc if abs(y1 * sc) >= TINY else 0.0
    y2 = y2 * sc if abs(y2 * sc) >= TINY else 0.0
    if _pick3(i, y0, y1, y2) != 0.0:
        return False, 0.0, 0.0, 0.0
    ei = _pick3(i, e0, e1, e2)
    x0 = x1 = x2 = 0.0
    rad = 1.0
    for j in range(3):
        ej = _pick3(j, e0, e1, e2)
        yj = _pick3(j, y0, y1, y2)
        if j == i:
            continue
        qj = (ej - ei) * (ej + ei)
        if qj == 0.0:
            if yj != 0.0:
                return False, 0.0, 0.0, 0.0
            continue
        xj = ej * ej * yj / qj
        rad -= (xj / ej) ** 2
        if j == 0:
            x0 = xj
        elif j == 1:
            x1 = xj
        else:
            x2 = xj
    if rad < 0.0:
        return False, 0.0, 0.0, 0.0
    xi = sign * ei * np.sqrt(rad)
    if i == 0:
        x0 = xi
    elif i == 1:
        x1 = xi
    else:
        x2 = xi
    n0, n1, n2 = x0 / (e0 * e0), x1 / (e1 * e1), x2 / (e2 * e2)
    nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if not (nn > 0.0):
        return False, 0.0, 0.0, 0.0
    return True, n0 / nn, n1 / nn, n2 / nn


@njit(cache=True, error_model="numpy")
def hard_point2(e0, e1, y0, y1, i, sign):
    """2-D analogue of :func:`hard_point3`: ``(found, u0, u1)``."""
    sc = _pow2_scale(max(e0, e1))
    e0, e1 = e0 * sc, e1 * sc
    y0 = y0 * sc if abs(y0 * sc) >= TINY else 0.0
    y1 = y1 * sc if abs(y1 * sc) >= TINY else 0.0
    if (y0 if i == 0 else y1) != 0.0:
        return False, 0.0, 0.0
    ei = e0 if i == 0 else e1
    ej = e1 if i == 0 else e0
    yj = y1 if i == 0 else y0
    qj = (ej - ei) * (ej + ei)
    if qj == 0.0:
        if yj != 0.0:
            return False, 0.0, 0.0
        xj = 0.0
    else:
        xj = ej * ej * yj / qj
    rad = 1.0 - (xj / ej) ** 2
    if rad < 0.0:
        return False, 0.0, 0.0
    xi = sign * ei * np.sqrt(rad)
    if i == 0:
        n0, n1 = xi / (e0 * e0), xj / (e1 * e1)
    else:
        n0, n1 = xj / (e0 * e0), xi / (e1 * e1)
    nn = np.sqrt(n0 * n0 + n1 * n1)
    if not (nn > 0.0):
        return False, 0.0, 0.0
    return True, n0 / nn, n1 / nn
