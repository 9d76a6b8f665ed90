"""Exact signed distance of the pairs with two ellipsoidal volumes through the support-function identity.

For convex A and B, ``sd(A, B) = -min_{|u| = 1} H(u)`` with ``H = h_A(u) + h_B(-u)``, the support
function of the Minkowski difference ``M``; with two ellipsoids (ellipsoid-ellipsoid,
ellipsoid-elliptical capsule, elliptical capsule pairs)

    H(u) = c.u + r + |L_0^T u| + |L_1^T u| + sum_j |s_j . u|,     L_i = R_i diag(semi_axes_i).

The certified paths of :mod:`two_ellipsoid` solve most pairs; the rest go to the exhaustive search
here: cheap starts polished by Riemannian Newton steps, the branch and bound of :mod:`branch_bound`
(the global minimum to ``1e-12`` times the size of the pair), then Newton in the certified basin so
that ``point_b - point_a = distance * normal`` holds to rounding. Pairs with one ellipsoid are solved
by :func:`one_ellipsoid.ec_round_pair` and its block version (see ``docs/kernels.md``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..tolerance import tol
from .branch_bound import (
    NORM_FOURTH,
    NORM_THIRD,
    STOPPED,
    branch_and_bound,
    cubic_norm,
    semi_axis_range,
    third_derivative_terms,
)
from .h_value import support_value
from .two_ellipsoid import _ellipsoid_terms, certified_solve, stationary_point
from .vec import cross3, dot3, norm3

#: Tolerance of the two-ellipsoid global certificate, relative to the size of the pair.
CERTIFICATE_TOL = tol.certificate_two
#: The polish searches a kink circle when the direction is within this angle (rad) of it.
KINK_POLISH_SINE = tol.kink_polish


@njit(cache=True)
def _plane_basis(s, first, e1, e2):
    """Orthonormal e1, e2 spanning the plane perpendicular to ``s``; e1 along ``first`` if usable."""
    sn = norm3(s)
    sh = s / sn
    f = first - dot3(first, sh) * sh
    fn = norm3(f)
    if fn > 1e-8 * max(norm3(first), 1e-300):
        for i in range(3):
            e1[i] = f[i] / fn
    else:
        # any perpendicular
        if abs(sh[0]) <= abs(sh[1]) and abs(sh[0]) <= abs(sh[2]):
            t = np.array([1.0, 0.0, 0.0])
        elif abs(sh[1]) <= abs(sh[2]):
            t = np.array([0.0, 1.0, 0.0])
        else:
            t = np.array([0.0, 0.0, 1.0])
        f = t - dot3(t, sh) * sh
        fn = norm3(f)
        for i in range(3):
            e1[i] = f[i] / fn
    cross3(sh, e1, e2)


@njit(cache=True)
def _consider(u, c, r, L, ne, S, k, best, ubest):
    n = norm3(u)
    if not (n > 0.0) or not np.isfinite(n):
        return best
    v = u / n
    h = support_value(v, c, r, L, ne, S, k)
    if h < best:
        for i in range(3):
            ubest[i] = v[i]
        return h
    return best


@njit(cache=True)
def _sym2_eig(a, b, d, V, lam):
    """Eigen-decomposition of [[a, b], [b, d]]: columns of V, eigenvalues lam."""
    tr = 0.5 * (a + d)
    diff = 0.5 * (a - d)
    rad = np.sqrt(diff * diff + b * b)
    lam[0] = tr + rad
    lam[1] = tr - rad
    if rad == 0.0:
        V[0, 0], V[1, 0], V[0, 1], V[1, 1] = 1.0, 0.0, 0.0, 1.0
        return
    # eigenvector for lam[0]
    if diff >= 0.0:
        x, y = diff + rad, b
    else:
        x, y = b, rad - diff
    nrm = np.sqrt(x * x + y * y)
    V[0, 0], V[1, 0] = x / nrm, y / nrm
    V[0, 1], V[1, 1] = -V[1, 0], V[0, 0]


@njit(cache=True)
def _kink_points(c, r, L, ne, S, k, best, ubest):
    w = np.empty(3)
    cross3(S[0], S[1], w)
    if norm3(w) > 1e-12 * norm3(S[0]) * norm3(S[1]):
        Lb = np.empty((2, 3, 3))
        for i in range(ne):
            Lb[i] = L[i]
        best = _consider(w, c, r, Lb, ne, S, k, best, ubest)
        best = _consider(-w, c, r, Lb, ne, S, k, best, ubest)
    return best


# --------------------------------------------------------------------------------------------
# Two ellipsoids: Riemannian Newton in the regions, sampled + refined search on kink circles.
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _region_grad_hess(u, w, L, ne, g, H):
    """Euclidean gradient and Hessian of ``w.u + sum |L_i^T u|`` at ``u``; returns the value."""
    val = dot3(w, u)
    for i in range(3):
        g[i] = w[i]
        for j in range(3):
            H[i, j] = 0.0
    for e in range(ne):
        y = np.empty(3)
        for a in range(3):
            y[a] = L[e, 0, a] * u[0] + L[e, 1, a] * u[1] + L[e, 2, a] * u[2]
        ny = norm3(y)
        val += ny
        Ly = np.empty(3)
        for i in range(3):
            Ly[i] = L[e, i, 0] * y[0] + L[e, i, 1] * y[1] + L[e, i, 2] * y[2]
            g[i] += Ly[i] / ny
        for i in range(3):
            for j in range(3):
                LLt = L[e, i, 0] * L[e, j, 0] + L[e, i, 1] * L[e, j, 1] + L[e, i, 2] * L[e, j, 2]
                H[i, j] += LLt / ny - Ly[i] * Ly[j] / (ny * ny * ny)
    return val


@njit(cache=True)
def _region_value(u, w, L, ne):
    val = dot3(w, u)
    for e in range(ne):
        y0 = L[e, 0, 0] * u[0] + L[e, 1, 0] * u[1] + L[e, 2, 0] * u[2]
        y1 = L[e, 0, 1] * u[0] + L[e, 1, 1] * u[1] + L[e, 2, 1] * u[2]
        y2 = L[e, 0, 2] * u[0] + L[e, 1, 2] * u[1] + L[e, 2, 2] * u[2]
        val += np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    return val


@njit(cache=True)
def riemannian_newton(u0, w, L, ne, u_out):
    """Local minimum of the smooth ``w.u + sum |L_i^T u|`` on the unit sphere from ``u0``.

    Newton steps in the tangent plane with the Riemannian Hessian ``P H P - (u.g) P``; when that
    is not positive definite the step falls back to steepest descent; every step is safeguarded
    by backtracking so the value never increases.
    """
    u = u0 / norm3(u0)
    g = np.empty(3)
    H = np.empty((3, 3))
    e1 = np.empty(3)
    e2 = np.empty(3)
    scale = norm3(w)
    for e in range(ne):
        scale += np.sqrt(L[e, 0, 0] ** 2 + L[e, 1, 1] ** 2 + L[e, 2, 2] ** 2 + L[e, 0, 1] ** 2
                         + L[e, 1, 0] ** 2 + L[e, 0, 2] ** 2 + L[e, 2, 0] ** 2 + L[e, 1, 2] ** 2
                         + L[e, 2, 1] ** 2)
    V = np.empty((2, 2))
    lam = np.empty(2)
    val = _region_value(u, w, L, ne)
    for _ in range(60):
        val = _region_grad_hess(u, w, L, ne, g, H)
        _plane_basis(u, g, e1, e2)
        g1 = dot3(e1, g)
        g2 = dot3(e2, g)
        if abs(g1) + abs(g2) <= 1e-15 * scale:
            break
        ug = dot3(u, g)
        He1 = H @ e1
        He2 = H @ e2
        h11 = dot3(e1, He1) - ug
        h12 = dot3(e1, He2)
        h22 = dot3(e2, He2) - ug
        # Newton step through the eigenvalues of the Riemannian Hessian; a (near) zero eigenvalue is a
        # flat direction (a ring of minima on a body of revolution), where the step is left out, as
        # the value cannot resolve it but the gradient across the ring still can.
        _sym2_eig(h11, h12, h22, V, lam)
        top = max(abs(lam[0]), abs(lam[1]))
        newton = lam[1] > -1e-12 * top and lam[0] > 0.0
        if newton:
            x1 = 0.0
            x2 = 0.0
            for q in range(2):
                gq = V[0, q] * g1 + V[1, q] * g2
                if lam[q] > 1e-9 * top:
                    x1 -= gq / lam[q] * V[0, q]
                    x2 -= gq / lam[q] * V[1, q]
                elif abs(gq) > 1e-8 * scale:
                    newton = False  # flat but sloping: not near a minimum yet
        if not newton:
            x1 = -g1 / scale
            x2 = -g2 / scale
        step = 1.0
        improved = False
        for _ls in range(40):
            cand = u + step * (x1 * e1 + x2 * e2)
            cand /= norm3(cand)
            cv = _region_value(cand, w, L, ne)
            # A full Newton step is accepted within rounding of the value: near the optimum the value
            # no longer resolves the direction (error^2), but the Newton step still does.
            if cv <= val or (newton and step == 1.0 and cv <= val + 4e-16 * scale):
                u = cand
                improved = cv < val or step == 1.0
                val = min(val, cv)
                break
            step *= 0.5
        if not improved and step < 1e-12:
            break
        if abs(step * x1) + abs(step * x2) < 1e-16:
            break
    for i in range(3):
        u_out[i] = u[i]
    return val


@njit(cache=True)
def _circle_value(theta, e1, e2, c, r, L, ne, S, k):
    u = np.cos(theta) * e1 + np.sin(theta) * e2
    return support_value(u, c, r, L, ne, S, k)


@njit(cache=True)
def _golden_refine(lo, hi, e1, e2, c, r, L, ne, S, k):
    """Minimum of ``H`` along the circle arc [lo, hi] (golden section, then parabolic polish)."""
    gr = 0.6180339887498949
    a, b = lo, hi
    x1 = b - gr * (b - a)
    x2 = a + gr * (b - a)
    f1 = _circle_value(x1, e1, e2, c, r, L, ne, S, k)
    f2 = _circle_value(x2, e1, e2, c, r, L, ne, S, k)
    for _ in range(120):
        if b - a < 1e-15:
            break
        if f1 <= f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - gr * (b - a)
            f1 = _circle_value(x1, e1, e2, c, r, L, ne, S, k)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + gr * (b - a)
            f2 = _circle_value(x2, e1, e2, c, r, L, ne, S, k)
    return 0.5 * (a + b)


@njit(cache=True)
def _circle_newton(theta, lo, hi, e1, e2, c, r, L, ne, S, k, j):
    """Newton steps on ``H`` along the kink circle of segment ``j`` (golden section only resolves the
    angle to ~sqrt(eps); the witness points need it to the last bits)."""
    g = np.empty(3)
    H = np.empty((3, 3))
    w = np.empty(3)
    scale = norm3(c) + 1e-300
    for _ in range(8):
        u = np.cos(theta) * e1 + np.sin(theta) * e2
        du = -np.sin(theta) * e1 + np.cos(theta) * e2
        for i in range(3):
            w[i] = c[i]
        for o in range(k):
            if o != j:
                sg = 1.0 if dot3(S[o], u) >= 0.0 else -1.0
                w += sg * S[o]
        _region_grad_hess(u, w, L, ne, g, H)
        f1 = dot3(g, du)
        f2 = dot3(du, H @ du) - dot3(g, u)
        if not (f2 > 0.0):
            break
        nxt = theta - f1 / f2
        if nxt < lo or nxt > hi:
            break
        v_old = _circle_value(theta, e1, e2, c, r, L, ne, S, k)
        v_new = _circle_value(nxt, e1, e2, c, r, L, ne, S, k)
        # A tiny step is below what the value resolves (its change is the step squared): trust f2 > 0.
        if v_new > v_old + 4e-16 * (scale + abs(v_old)) and abs(nxt - theta) > 1e-7:
            break
        if abs(nxt - theta) < 1e-16:
            theta = nxt
            break
        theta = nxt
    return theta


@njit(cache=True)
def minimize_two_ellipsoids(c, r, R, D, S, k, ubest):
    """Minimum of ``H`` over unit directions for ``ne = 2``: the certified fast paths of
    :mod:`two_ellipsoid` (:func:`two_ellipsoid.certified_solve`), else :func:`search_two_ellipsoids`.

    Parameters
    ----------
    c : array, shape (3,)
    r : float
    R : array, shape (2, 3, 3)
    D : array, shape (2, 3)
    S : array, shape (2, 3)
    k : int
    ubest : array, shape (3,)

    Returns
    -------
    hmin : float
    """
    L, scale = _two_ellipsoid_data(c, r, R, D, S, k)
    if not _finite(L, scale):
        return _no_answer(ubest)
    work = np.empty((12, 3))
    path, h = certified_solve(c, r, L, S, k, CERTIFICATE_TOL * scale, ubest, work)
    if path != 0:
        return h
    return _search(c, r, R, L, S, k, scale, ubest, ubest.copy())


@njit(cache=True)
def _two_ellipsoid_data(c, r, R, D, S, k):
    """``L[i] = R_i diag(D_i)`` and the size of the pair the certificates are relative to."""
    L = np.empty((2, 3, 3))
    for e in range(2):
        for i in range(3):
            for a in range(3):
                L[e, i, a] = R[e, i, a] * D[e, a]
    scale = norm3(c) + r
    for e in range(2):
        scale += D[e, 0] + D[e, 1] + D[e, 2]
    for j in range(k):
        scale += norm3(S[j])
    return L, scale


@njit(cache=True)
def search_two_ellipsoids(c, r, R, D, S, k, ubest, start):
    """:func:`minimize_two_ellipsoids` without the fast path: the exhaustive search (branch and bound),
    whatever the pair (same arguments, and ``start`` (3,), a direction to consider first, e.g. where
    the fast path's walk ended; zero for none)."""
    L, scale = _two_ellipsoid_data(c, r, R, D, S, k)
    if not _finite(L, scale):
        return _no_answer(ubest)
    return _search(c, r, R, L, S, k, scale, ubest, start)


@njit(cache=True)
def _finite(L, scale):
    """Whether the problem is finite (``scale`` sums every other input, so it is NaN or inf otherwise)."""
    if not abs(scale) < np.inf:
        return False
    for e in range(2):
        for i in range(3):
            for a in range(3):
                if not abs(L[e, i, a]) < np.inf:
                    return False
    return True


@njit(cache=True)
def _no_answer(ubest):
    """NaN for a non-finite problem, direction included: the caller names the offending row; the
    searches' divisions never see such input."""
    for i in range(3):
        ubest[i] = np.nan
    return np.nan


@njit(cache=True)
def _search(c, r, R, L, S, k, scale, ubest, start):
    best = np.inf
    sn = norm3(start)
    if sn > 0.0:
        best = _consider(start / sn, c, r, L, 2, S, k, best, ubest)
    from_start = best
    # A few cheap starts (the centre line, the ellipsoids' axes, the kink points), one polished: the
    # branch and bound needs a good value early to discard cells, not a globally right start.
    cn = norm3(c)
    if cn > 0.0:
        best = _consider(-c / cn, c, r, L, 2, S, k, best, ubest)
    for e in range(2):
        for a in range(3):
            for sg in (-1.0, 1.0):
                best = _consider(sg * R[e, :, a], c, r, L, 2, S, k, best, ubest)
    if k == 2:
        best = _kink_points(c, r, L, 2, S, k, best, ubest)
    atol = CERTIFICATE_TOL * scale
    # Where the caller's start (a fast path's last walk) is still the best, the exact walk certifies
    # it stationary in a step or two, and the polishes would only return it: they are skipped unless
    # the branch and bound finds a lower value.
    stationary = False
    if best == from_start and best < np.inf:
        stationary, best = _certified_stationary(c, r, L, S, k, atol, best, ubest, VALUE_TIE * scale)
    if not stationary:
        best = _polish(c, r, L, 2, S, k, best, ubest)
    # The starts are heuristics when the bodies penetrate: certify the global minimum, then polish
    # the direction in its basin (the certificate gets the value, Newton the last bits). Where the
    # search finds a lower basin, it starts again with a cap around that basin's polished minimum too
    # (the earlier caps stay proven: they bound H below by a higher value).
    centres = np.empty((MAX_CAPS, 3))
    caps = np.zeros(MAX_CAPS)
    for m in range(MAX_CAPS):
        centres[m] = ubest
        caps[m] = local_cap(c, r, L, 2, S, k, centres[m], atol)
        stop_below = best - NEW_BASIN * scale if m + 1 < MAX_CAPS else -np.inf
        incumbent = best
        best, status, _examined = branch_and_bound(c, r, L, 2, S, k, best, ubest, atol, centres[:m + 1],
                                                   caps[:m + 1], stop_below)
        stationary = stationary and best == incumbent
        if not stationary:
            best = _polish(c, r, L, 2, S, k, best, ubest)
        if status != STOPPED:
            break
    if stationary:
        return best
    return _settle(c, r, L, 2, S, k, best, ubest, VALUE_TIE * scale)


@njit(cache=True)
def _certified_stationary(c, r, L, S, k, tol, best, ubest, tie):
    """Whether the exact walk (:func:`two_ellipsoid.stationary_point`) from ``ubest`` ends at a point of
    ``H`` no higher than ``best + tie`` whose witness residual is within ``tol``; then ``ubest`` moves
    there, a stationary point as good as the certified paths return. Returns ``(whether, H there)``.

    ``tie`` is the rounding of ``H``: a walk that starts at a stationary point moves it by ulps, and its
    value may come out an ulp or two higher (the polishes would then run for nothing)."""
    work = np.empty((12, 3))
    done, u0, u1, u2, _h, witness, _xi0, _xi1 = stationary_point(c, r, L, S, k, tol, ubest[0], ubest[1], ubest[2],
                                                                 work)
    if not (done and witness <= tol):
        return False, best
    u = np.empty(3)
    u[0], u[1], u[2] = u0, u1, u2
    h = support_value(u, c, r, L, 2, S, k)
    if not h <= best + tie:
        return False, best
    for i in range(3):
        ubest[i] = u[i]
    return True, h


#: Rounding of ``H`` relative to the size of the pair: values closer than this tie.
VALUE_TIE = 8e-16
#: Caps the exhaustive search proves at most (one per basin it finds), and the drop of the best value
#: (relative to the size of the pair) that counts as a new basin.
MAX_CAPS = 4
NEW_BASIN = 1e-9
#: Fraction of ``3 mu / K3`` used as the cap's chart radius (below 3, the cubic term never wins).
CAP_FRACTION = 2.9
#: Chart radii tried for the cap (1, 1/2, 1/4, ...), then bisection steps between the last two.
CAP_HALVINGS = 24
CAP_BISECTIONS = 6
#: Segments within this sine of their kink circle count as on it (their multiplier enters).
ON_KINK_SINE = 1e-9
#: Kink circles crossing at a smaller sine than this get no corner cap.
PARALLEL_CORNER = 1e-6


@njit(cache=True)
def local_cap(c, r, L, ne, S, k, u, tol):
    """Angular radius of a cap around ``u`` on which ``H >= H(u) - tol`` is proven (``0``: none).

    Each segment enters by a linear minorant tight at ``u`` (``sign(s_j . u) s_j . v`` off its kink
    circle, ``xi_j s_j . v`` with the multiplier that makes ``u`` stationary on it), so ``H >= F + r``
    everywhere with ``F(v) = w . v + sum_e |L_e^T v|`` smooth and ``F(u) + r = H(u)``. In the chart
    ``v = (u + t) / |u + t|`` (``t`` perpendicular to ``u``), ``F(v) >= F(u)`` iff
    ``phi(t) = F(u + t) - F(u) sqrt(1 + |t|^2) >= 0``, and by Taylor's theorem

        phi(t) >= -|g_T| |t| + mu |t|^2 / 2 - K3 |t|^3 / 6,

    with ``g_T`` the tangential gradient, ``mu`` the least eigenvalue of the Riemannian Hessian and
    ``K3 = (2 / sqrt(3)) (sum_e d_max,e^3 / m_e^2 + |F(u)|)`` a bound of the third derivatives of both
    terms of ``phi`` on ``|t| <= tau`` (each is a norm of an affine image of ``t``; ``m_e`` bounds
    ``|L_e^T (u + t)|`` below there: ``max(d_min,e, |L_e^T u| - d_max,e tau)``). So ``H >= H(u) - tol`` on
    ``|t| <= tau <= 2.9 mu / K3(tau)`` if ``|g_T| tau <= tol / 2`` (and, for a segment on its circle,
    ``2 |s . u| <= tol / 2``, the minorant's defect at ``u``): the cap of angular radius ``arctan(tau)``. The
    branch and bound skips the cells inside it, which is where it would otherwise split cells down to
    the tolerance. Where both kink circles cross at ``u`` (a corner) the segments stay exact and the
    linear growth away from the corner carries the bound (:func:`_corner_cap`).

    Parameters
    ----------
    c, r, L, ne, S, k
        As in :func:`branch_bound.cell_lower_bound`.
    u : array, shape (3,)
        A stationary point of ``H`` (unit).
    tol : float
        Absolute tolerance.

    Returns
    -------
    float
        The angular radius (rad), ``0`` when the point is not a strict local minimum this proves.
    """
    for e in range(ne):
        y0 = L[e, 0, 0] * u[0] + L[e, 1, 0] * u[1] + L[e, 2, 0] * u[2]
        y1 = L[e, 0, 1] * u[0] + L[e, 1, 1] * u[1] + L[e, 2, 1] * u[2]
        y2 = L[e, 0, 2] * u[0] + L[e, 1, 2] * u[1] + L[e, 2, 2] * u[2]
        if not 0.0 < y0 * y0 + y1 * y1 + y2 * y2 < np.inf:
            return 0.0  # a degenerate or non-finite term: nothing to prove (and no Hessian)
    w = c.copy()
    on = -1
    corner = False
    for j in range(k):
        sn = norm3(S[j])
        su = dot3(S[j], u)
        if abs(su) > ON_KINK_SINE * sn:
            w += (1.0 if su > 0.0 else -1.0) * S[j]
        elif on < 0:
            on = j
        else:
            corner = True  # two kink circles cross at u
    g = np.empty(3)
    Hm = np.empty((3, 3))
    e1 = np.empty(3)
    e2 = np.empty(3)
    if corner:
        return _corner_cap(u, w, L, ne, S, tol, g, Hm, e1, e2)
    kink = 0.0
    if on >= 0:
        kink = _kink_cap(u, w, L, ne, S[on], tol, g, Hm, e1, e2)
        # the minorant is tight at u only to 2 |s . u|: that must fit in the tolerance
        if not 2.0 * abs(dot3(S[on], u)) <= 0.5 * tol:
            return kink
        # the multiplier that makes u stationary along the normal of the kink circle: xi s_T = -g_T
        _region_grad_hess(u, w, L, ne, g, Hm)
        st = S[on] - dot3(S[on], u) * u
        st2 = dot3(st, st)
        if not st2 > 0.0:
            return kink
        xi = -dot3(g, st) / st2
        if not abs(xi) <= 1.0:
            return kink
        w += xi * S[on]
    val, g1, g2, _h11, _h12, _h22, mu, _rounding, dmax, dmin, yu = _smooth_taylor(u, w, L, ne, g, Hm, e1, e2)
    if not mu > 0.0:
        return kink
    gt = np.sqrt(g1 * g1 + g2 * g2)
    cubic = _third_derivative_norm(L, ne, u, e1, e2) if val >= 0.0 else np.inf
    # the largest tau with tau <= 2.9 mu / K3(tau), or its fourth-order form (both grow with tau, so the
    # test is monotone)
    tau = 1.0
    for _ in range(CAP_HALVINGS):
        if _smooth_cap_holds(tau, val, cubic, ne, dmax, dmin, yu, mu):
            break
        tau *= 0.5
    else:
        return kink
    if not gt * tau <= 0.5 * tol:
        return kink
    # then bisection between the passing tau and the failing 2 tau (the gradient's test is monotone too)
    hi = 2.0 * tau if tau < 1.0 else tau
    for _ in range(CAP_BISECTIONS):
        mid = 0.5 * (tau + hi)
        if gt * mid <= 0.5 * tol and _smooth_cap_holds(mid, val, cubic, ne, dmax, dmin, yu, mu):
            tau = mid
        else:
            hi = mid
    return max(kink, np.arctan(tau))


@njit(cache=True, inline="always")
def _smooth_cap_holds(tau, val, cubic, ne, dmax, dmin, yu, mu):
    """The curvature condition of :func:`local_cap`'s smooth cap on the chart radius ``tau``: the remainder's
    coefficient of :func:`_remainder_coefficient` at most ``(2.9 / 3) mu / 2``. At third order that is
    ``tau <= 2.9 mu / K3(tau)``: on the chart's disc the cubic term cannot beat the quadratic one. Where
    ``F(u) >= 0``, ``sqrt(1 + |t|^2) <= 1 + |t|^2 / 2`` bounds the last term of ``phi`` exactly, and

        phi(t) >= -|g_T| |t| + mu |t|^2 / 2 - |T3| |t|^3 / 6 - K4 |t|^4 / 24

    with ``T3`` (``cubic``: its norm) the ellipsoid terms' third derivative at ``u`` and ``K4`` a bound of
    their fourth derivatives on the disc (:data:`branch_bound.NORM_FOURTH`), so the cap also holds if
    ``|T3| tau / 6 + K4 tau^2 / 24 <= (2.9 / 3) mu / 2``. Where ``H`` is flat at ``u``, ``|T3|`` is often several
    times below ``K3``, and the cap that many times wider."""
    return _remainder_coefficient(tau, abs(val), cubic, ne, dmax, dmin, yu) <= CAP_FRACTION / 3.0 * 0.5 * mu


@njit(cache=True)
def _third_derivative_norm(L, ne, u, e1, e2):
    """:func:`branch_bound.cubic_norm` of the ellipsoid terms' third derivative at the unit ``u`` on the
    plane of the units ``e1``, ``e2`` (perpendicular to ``u``), all arrays of shape (3,)."""
    T1, T2, T3, T4 = 0.0, 0.0, 0.0, 0.0
    for e in range(ne):
        ny, ya, yb, haa, hab, hbb = _ellipsoid_terms(L, e, u[0], u[1], u[2], e1[0], e1[1], e1[2], e2[0], e2[1], e2[2])
        t1, t2, t3, t4 = third_derivative_terms(ny, ya, yb, haa, hab, hbb)
        T1, T2, T3, T4 = T1 + t1, T2 + t2, T3 + t3, T4 + t4
    return cubic_norm(T1, T2, T3, T4)


@njit(cache=True)
def _smooth_taylor(u, w, L, ne, g, Hm, e1, e2):
    """The second-order data of ``F(v) = w . v + sum_e |L_e^T v|`` at ``u`` in the chart of
    :func:`local_cap`: returns ``(F(u), g1, g2, h11, h12, h22, mu, rounding, dmax, dmin, yu)``, the
    tangential gradient and the Riemannian Hessian in the basis ``e1``, ``e2`` (written), ``mu`` its
    least eigenvalue less ``rounding``, a bound of the Hessian's rounding (``mu = -inf`` for a
    degenerate ellipsoid), and per ellipsoid its largest and least semi-axis and ``|L_e^T u|``. ``g`` (3,) and ``Hm`` (3, 3) are work space."""
    val = _region_grad_hess(u, w, L, ne, g, Hm)
    _plane_basis(u, g, e1, e2)
    g1 = dot3(e1, g)
    g2 = dot3(e2, g)
    He1 = Hm @ e1
    He2 = Hm @ e2
    h11 = dot3(e1, He1) - val
    h12 = dot3(e1, He2)
    h22 = dot3(e2, He2) - val
    mu = 0.5 * (h11 + h22) - np.sqrt(0.25 * (h11 - h22) * (h11 - h22) + h12 * h12)
    dmax = np.zeros(2)
    dmin = np.full(2, np.inf)
    yu = np.zeros(2)
    size = abs(val)
    for e in range(ne):
        y0 = L[e, 0, 0] * u[0] + L[e, 1, 0] * u[1] + L[e, 2, 0] * u[2]
        y1 = L[e, 0, 1] * u[0] + L[e, 1, 1] * u[1] + L[e, 2, 1] * u[2]
        y2 = L[e, 0, 2] * u[0] + L[e, 1, 2] * u[1] + L[e, 2, 2] * u[2]
        yu[e] = np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
        dmax[e], dmin[e] = semi_axis_range(L, e)
        if not dmin[e] > 0.0:
            return val, g1, g2, h11, h12, h22, -np.inf, 0.0, dmax, dmin, yu
        size += dmax[e] * dmax[e] / dmin[e]
    # the Hessian's rounding: its entries are of order size
    rounding = 1e-12 * size
    return val, g1, g2, h11, h12, h22, mu - rounding, rounding, dmax, dmin, yu


@njit(cache=True)
def _third_derivative_bound(scale, ne, dmax, dmin, yu, tau):
    """``K3(tau)`` of :func:`local_cap`: on ``|t| <= tau``, ``|L_e^T (u + t)| >= max(d_min,e, |L_e^T u| -
    d_max,e tau)``; ``scale`` is the coefficient of ``sqrt(1 + |t|^2)``."""
    k3 = scale
    for e in range(ne):
        low = max(dmin[e], yu[e] - dmax[e] * tau)
        k3 += dmax[e] * dmax[e] * dmax[e] / (low * low)
    return NORM_THIRD * k3


@njit(cache=True)
def _kink_cap(u, w, L, ne, s, tol, g, Hm, e1, e2):
    """:func:`local_cap` where one segment's kink circle passes through ``u``, kept exact (``w``: the
    other terms). In the tangent plane, ``beta`` across the circle (along ``s_T``, ``sigma = |s_T|``) and
    ``alpha`` along it,

        phi >= -|g_a| |alpha| + lam |beta| + (a11 alpha^2 + 2 a12 alpha beta + a22 beta^2) / 2 - K3 |t|^3 / 6 - delta

    with ``lam = sigma - |g_b| = sigma (1 - |xi|)``, the growth across the kink, and
    ``delta = |s . u| (1 + sqrt(1 + |t|^2))``. On ``|t| <= tau``, ``|a12 alpha beta| <= |a12| tau |beta|`` and
    ``K3 |t|^3 <= K3 tau (alpha^2 + beta^2)``, so ``phi >= -tol / 2`` if ``tau <= 2.9 a11 / K3`` (the curvature
    along the circle carries ``alpha``), ``lam >= tau (|a12| + max(0, -a22) / 2 + K3 tau / 6)`` (the kink
    carries ``beta``), ``|g_a| tau <= tol / 4`` and ``delta <= tol / 4``. The smooth minorant's cap needs
    the least eigenvalue of the whole Hessian instead, which at a kink minimum is often small or
    negative across the circle. Where ``F(u) >= 0``, the fourth-order remainder of
    :func:`_smooth_cap_holds` may take the place of ``K3 tau / 6`` (:func:`_remainder_coefficient`).
    """
    val, g1, g2, h11, h12, h22, mu, rounding, dmax, dmin, yu = _smooth_taylor(u, w, L, ne, g, Hm, e1, e2)
    if not mu > -np.inf:
        return 0.0
    sa, sb = dot3(e1, s), dot3(e2, s)
    sigma = np.sqrt(sa * sa + sb * sb)
    if not sigma > 0.0:
        return 0.0
    d1, d2 = sa / sigma, sb / sigma  # across
    p1, p2 = -d2, d1  # along
    g_across = g1 * d1 + g2 * d2
    g_along = g1 * p1 + g2 * p2
    lam = sigma - abs(g_across)
    if not lam > 0.0:
        return 0.0
    a11 = p1 * (h11 * p1 + h12 * p2) + p2 * (h12 * p1 + h22 * p2)
    a12 = p1 * (h11 * d1 + h12 * d2) + p2 * (h12 * d1 + h22 * d2)
    a22 = d1 * (h11 * d1 + h12 * d2) + d2 * (h12 * d1 + h22 * d2)
    a11 -= rounding  # as for mu
    if not a11 > 0.0:
        return 0.0
    defect = abs(dot3(s, u))
    cubic = _third_derivative_norm(L, ne, u, e1, e2) if val >= 0.0 else np.inf
    # every condition of the cap is monotone in tau: halving from 1, then bisection between the last two
    tau = 1.0
    for _ in range(CAP_HALVINGS):
        if _kink_cap_holds(tau, val, defect, cubic, ne, dmax, dmin, yu, a11, a12, a22, lam, g_along, tol):
            break
        tau *= 0.5
    else:
        return 0.0
    hi = 2.0 * tau if tau < 1.0 else tau
    for _ in range(CAP_BISECTIONS):
        mid = 0.5 * (tau + hi)
        if _kink_cap_holds(mid, val, defect, cubic, ne, dmax, dmin, yu, a11, a12, a22, lam, g_along, tol):
            tau = mid
        else:
            hi = mid
    return np.arctan(tau)


@njit(cache=True, inline="always")
def _kink_cap_holds(tau, val, defect, cubic, ne, dmax, dmin, yu, a11, a12, a22, lam, g_along, tol):
    """The conditions of :func:`_kink_cap` on the chart radius ``tau``, with the remainder's coefficient
    of :func:`_remainder_coefficient` (``cubic``: ``|T3|`` at ``u``, ``inf`` where ``F(u) < 0``)."""
    rem = _remainder_coefficient(tau, abs(val) + defect, cubic, ne, dmax, dmin, yu)
    return (rem <= CAP_FRACTION / 3.0 * 0.5 * a11 and lam >= tau * (abs(a12) + 0.5 * max(0.0, -a22) + rem)
            and abs(g_along) * tau <= 0.25 * tol and defect * (1.0 + np.sqrt(1.0 + tau * tau)) <= 0.25 * tol)


@njit(cache=True, inline="always")
def _remainder_coefficient(tau, scale, cubic, ne, dmax, dmin, yu):
    """A ``C`` with ``|phi's remainder after second order| <= C |t|^2`` on ``|t| <= tau``: ``K3(tau) tau / 6``
    (:func:`_third_derivative_bound`, ``scale`` the coefficient of ``sqrt(1 + |t|^2)``), or where
    ``F(u) >= 0`` (``cubic`` finite) the fourth-order ``|T3| tau / 6 + K4 tau^2 / 24`` of
    :func:`_smooth_cap_holds`, whichever is less."""
    rem = _third_derivative_bound(scale, ne, dmax, dmin, yu, tau) * tau / 6.0
    if cubic < np.inf:
        k4 = 0.0
        for e in range(ne):
            low = max(dmin[e], yu[e] - dmax[e] * tau)
            k4 += dmax[e] * dmax[e] * dmax[e] * dmax[e] / (low * low * low)
        rem = min(rem, cubic * tau / 6.0 + NORM_FOURTH * k4 * tau * tau / 24.0)
    return rem


@njit(cache=True)
def _corner_cap(u, w, L, ne, S, tol, g, Hm, e1, e2):
    """:func:`local_cap` at a corner, where both kink circles cross at ``u`` (both segments kept exact).

    With ``F = w . v + sum_e |L_e^T v|`` (the other terms) and ``phi`` as there,

        phi(t) >= psi(t) + mu |t|^2 / 2 - K3 |t|^3 / 6 - delta,   psi(t) = g_T . t + |s_0 . t| + |s_1 . t|,

    with ``delta = (|s_0 . u| + |s_1 . u|) (1 + sqrt(1 + |t|^2))`` for the corner not being exact. ``psi`` is
    linear on each of the four sectors the lines ``s_j . t = 0`` cut the tangent plane into, each less
    than a half-turn, so its least value on the unit circle, ``gamma``, is at one of the four edge
    directions. A strict corner minimum has ``gamma > 0``: ``H`` grows linearly away from it, and
    ``H >= H(u) - tol`` holds on ``|t| <= tau`` if ``gamma + mu tau / 2 - K3(tau) tau^2 / 6 >= 0`` (the left side
    is concave in ``tau``, so it holds on all of ``[0, tau]``) and ``delta <= tol / 2``. ``mu`` may be
    negative here: the kinks hold the minimum. ``K3(tau) tau / 6`` is the remainder's coefficient of
    :func:`_remainder_coefficient`, fourth order where ``F(u) >= 0``; with it fixed at the cap's ``tau``, the
    left side is linear in ``|t|`` on the disc, so it holds there once it holds at both ends.
    """
    su0 = dot3(S[0], u)
    su1 = dot3(S[1], u)
    val, g1, g2, _h11, _h12, _h22, mu, _rounding, dmax, dmin, yu = _smooth_taylor(u, w, L, ne, g, Hm, e1, e2)
    if not mu > -np.inf:
        return 0.0
    a0, b0 = dot3(e1, S[0]), dot3(e2, S[0])
    a1, b1 = dot3(e1, S[1]), dot3(e2, S[1])
    n0 = np.sqrt(a0 * a0 + b0 * b0)
    n1 = np.sqrt(a1 * a1 + b1 * b1)
    if not abs(a0 * b1 - a1 * b0) > PARALLEL_CORNER * n0 * n1:
        return 0.0  # the circles meet too obliquely to cut the plane into four sectors
    gamma = np.inf
    for j in range(2):
        pa, pb = (-b0 / n0, a0 / n0) if j == 0 else (-b1 / n1, a1 / n1)
        for side in (-1.0, 1.0):
            d1, d2 = side * pa, side * pb
            psi = g1 * d1 + g2 * d2 + abs(a0 * d1 + b0 * d2) + abs(a1 * d1 + b1 * d2)
            gamma = min(gamma, psi)
    if not gamma > 0.0:
        return 0.0
    defect = abs(su0) + abs(su1)
    cubic = _third_derivative_norm(L, ne, u, e1, e2) if val >= 0.0 else np.inf
    tau = 1.0
    for _ in range(CAP_HALVINGS):
        rem = _remainder_coefficient(tau, abs(val) + defect, cubic, ne, dmax, dmin, yu)
        if gamma + 0.5 * mu * tau - rem * tau >= 0.0 and \
                defect * (1.0 + np.sqrt(1.0 + tau * tau)) <= 0.5 * tol:
            return np.arctan(tau)
        tau *= 0.5
    return 0.0


@njit(cache=True)
def _settle(c, r, L, ne, S, k, best, ubest, tie):
    """Make ``ubest`` a stationary point of its own stratum.

    Near the minimum the value no longer resolves the direction (the error is squared), so a
    candidate of equal value to the last bits may be ~1e-8 rad off, which shows in the witness
    points. A final Newton run in the stratum of ``ubest`` is accepted whenever its value ties.
    """
    u = np.empty(3)
    w = np.empty(3)
    near = np.intp(-1)  # not a literal: numba would compile the callees once more, for Literal[int](-1)
    for j in range(k):
        if abs(dot3(S[j], ubest)) <= 1e-7 * norm3(S[j]):
            near = j
    if near < 0:
        for i in range(3):
            w[i] = c[i]
        for j in range(k):
            w += (1.0 if dot3(S[j], ubest) >= 0.0 else -1.0) * S[j]
        riemannian_newton(ubest.copy(), w, L, ne, u)
        consistent = True
        for j in range(k):
            if dot3(S[j], u) * dot3(S[j], ubest) < 0.0:
                consistent = False
        h = support_value(u, c, r, L, ne, S, k)
        if consistent and h <= best + tie:
            for i in range(3):
                ubest[i] = u[i]
            best = min(best, h)
        return best
    e1 = np.empty(3)
    e2 = np.empty(3)
    _plane_basis(S[near], ubest, e1, e2)
    th = _circle_newton(0.0, -1e-4, 1e-4, e1, e2, c, r, L, ne, S, k, near)
    u = np.cos(th) * e1 + np.sin(th) * e2
    h = support_value(u, c, r, L, ne, S, k)
    if h <= best + tie:
        for i in range(3):
            ubest[i] = u[i]
        best = min(best, h)
    return best


@njit(cache=True)
def _polish(c, r, L, ne, S, k, best, ubest):
    """Newton steps from ``ubest`` in every region and along every kink circle it is near (a start
    may have converged across a kink, and a certified direction is only near the minimiser)."""
    u = np.empty(3)
    w = np.empty(3)
    start = ubest.copy()
    for mask in range(1 << k):
        for i in range(3):
            w[i] = c[i]
        for j in range(k):
            sg = 1.0 if (mask >> j) & 1 == 0 else -1.0
            w += sg * S[j]
        riemannian_newton(start, w, L, ne, u)
        best = _consider(u, c, r, L, ne, S, k, best, ubest)
    e1 = np.empty(3)
    e2 = np.empty(3)
    for j in range(k):
        if abs(dot3(S[j], ubest)) > KINK_POLISH_SINE * norm3(S[j]):
            continue
        # e1 is ubest projected on the circle, so the minimiser is near theta = 0.
        _plane_basis(S[j], ubest, e1, e2)
        lo, hi = -KINK_POLISH_SINE, KINK_POLISH_SINE
        th = _golden_refine(lo, hi, e1, e2, c, r, L, ne, S, k)
        th = _circle_newton(th, lo, hi, e1, e2, c, r, L, ne, S, k, j)
        u = np.cos(th) * e1 + np.sin(th) * e2
        best = _consider(u, c, r, L, ne, S, k, best, ubest)
    return best
