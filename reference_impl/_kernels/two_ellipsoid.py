"""Certified fast paths of the pairs with two ellipsoidal volumes.

``H(u) = c.u + r + sum_i |L_i^T u| + sum_j |s_j . u|`` (see :mod:`support`) is minimised over unit
``u`` by Newton steps on the sphere with an active-set walk over the kink circles ``s_j . u = 0``.
Separated pairs (:func:`separated_solve`): a convex problem, certified by the duality gap
``|x| + H(u)`` of the point ``x`` of the Minkowski difference at the final direction. Penetrating
and touching pairs (:func:`penetrating_solve`): the walk from the best of a few starts, certified
by :func:`inner_bound`, the exact global minimum of an inner one-ellipsoid body that touches ``M``
at the final direction (a schedule of such bodies, twisted about the touching direction, with one or
both segments exact; after the first, bodies that curve down at ``u`` are not solved: :func:`_saddle`),
or by two such bodies, one per half of the sphere, where ``H`` has two basins.
:func:`certified_solve` picks the order of the two from the cheap starts. Both also ask the witness
residual ``|x - H(u) u|`` to be within the tolerance. Rows that do not certify are left to the
exhaustive search (:mod:`support`); the derivations are in ``docs/kernels.md``. All code is scalar
apart from the callers' work arrays.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..tolerance import tol
from .eigen3 import eigh3
from .one_ellipsoid import EPS, GAP_TOL, exhaustive_solve, fast_solve, two_segment_minimum
from .segments import perpendicular_unit

#: Newton and support steps per pair before the fast path gives up.
MAX_STEPS = 60
#: Stratum changes before the fast path gives up (a walk that cycles).
MAX_WALK = 12
#: Gilbert steps of the warm start: at least, and at most (while H < 0 is not reached).
MIN_WARM = 1
MAX_WARM = 24
#: A Newton step shorter than this (rad) ends the iteration in its stratum: the next one would be
#: below rounding (quadratic convergence).
STEP_TOL = tol.newton_step
#: Largest step (rad) taken at once; Newton far from the minimum is only trusted this far.
MAX_STEP = 0.5
#: Doublings of a step of the flipped model (where ``H`` curves down) while ``H`` keeps falling.
MAX_GROW = 4
#: Two kink circles closer than this sine meet too obliquely for the walk (their intersection is
#: refused).
PARALLEL_SINE = tol.oblique_circles
#: Segments within this sine of parallel are merged into one (the gap grows by about sine x length).
MERGE_SINE = tol.merge_segments


@njit(cache=True, inline="always", error_model="numpy")
def _ellipsoid_terms(L, e, u0, u1, u2, d0, d1, d2, f0, f1, f2):
    """``|y|``, ``y.(L^T d) / |y|``, ``y.(L^T f) / |y|`` and the tangent Hessian entries of ``|L_e^T u|``
    in the directions ``d``, ``f`` (``y = L_e^T u``)."""
    y0 = L[e, 0, 0] * u0 + L[e, 1, 0] * u1 + L[e, 2, 0] * u2
    y1 = L[e, 0, 1] * u0 + L[e, 1, 1] * u1 + L[e, 2, 1] * u2
    y2 = L[e, 0, 2] * u0 + L[e, 1, 2] * u1 + L[e, 2, 2] * u2
    a0 = L[e, 0, 0] * d0 + L[e, 1, 0] * d1 + L[e, 2, 0] * d2
    a1 = L[e, 0, 1] * d0 + L[e, 1, 1] * d1 + L[e, 2, 1] * d2
    a2 = L[e, 0, 2] * d0 + L[e, 1, 2] * d1 + L[e, 2, 2] * d2
    b0 = L[e, 0, 0] * f0 + L[e, 1, 0] * f1 + L[e, 2, 0] * f2
    b1 = L[e, 0, 1] * f0 + L[e, 1, 1] * f1 + L[e, 2, 1] * f2
    b2 = L[e, 0, 2] * f0 + L[e, 1, 2] * f1 + L[e, 2, 2] * f2
    ny = np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    inv = 1.0 / ny
    ya = (y0 * a0 + y1 * a1 + y2 * a2) * inv
    yb = (y0 * b0 + y1 * b1 + y2 * b2) * inv
    hdd = (a0 * a0 + a1 * a1 + a2 * a2 - ya * ya) * inv
    hdf = (a0 * b0 + a1 * b1 + a2 * b2 - ya * yb) * inv
    hff = (b0 * b0 + b1 * b1 + b2 * b2 - yb * yb) * inv
    return ny, ya, yb, hdd, hdf, hff


@njit(cache=True, inline="always", error_model="numpy")
def _ellipsoid_point(L, e, u0, u1, u2):
    """Support point ``L L^T u / |L^T u|`` of the ellipsoid term ``e``."""
    y0 = L[e, 0, 0] * u0 + L[e, 1, 0] * u1 + L[e, 2, 0] * u2
    y1 = L[e, 0, 1] * u0 + L[e, 1, 1] * u1 + L[e, 2, 1] * u2
    y2 = L[e, 0, 2] * u0 + L[e, 1, 2] * u1 + L[e, 2, 2] * u2
    inv = 1.0 / np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    return ((L[e, 0, 0] * y0 + L[e, 0, 1] * y1 + L[e, 0, 2] * y2) * inv,
            (L[e, 1, 0] * y0 + L[e, 1, 1] * y1 + L[e, 1, 2] * y2) * inv,
            (L[e, 2, 0] * y0 + L[e, 2, 1] * y1 + L[e, 2, 2] * y2) * inv)


@njit(cache=True, inline="always", error_model="numpy")
def _stratum_value(L, wx, wy, wz, u0, u1, u2):
    """``w.u + |L_0^T u| + |L_1^T u|``: ``H - r`` in a stratum whose segments are folded into ``w``."""
    v = wx * u0 + wy * u1 + wz * u2
    for e in range(2):
        y0 = L[e, 0, 0] * u0 + L[e, 1, 0] * u1 + L[e, 2, 0] * u2
        y1 = L[e, 0, 1] * u0 + L[e, 1, 1] * u1 + L[e, 2, 1] * u2
        y2 = L[e, 0, 2] * u0 + L[e, 1, 2] * u1 + L[e, 2, 2] * u2
        v += np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    return v


@njit(cache=True, inline="always", error_model="numpy")
def _unit(x0, x1, x2):
    n = np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    return x0 / n, x1 / n, x2 / n


@njit(cache=True, inline="always", error_model="numpy")
def _onto_circle(Se, j, v0, v1, v2):
    """The unit ``v`` projected onto the kink circle ``s_j . u = 0`` of the segment ``Se[j]``, normalised."""
    sn2 = Se[j, 0] * Se[j, 0] + Se[j, 1] * Se[j, 1] + Se[j, 2] * Se[j, 2]
    sv = (Se[j, 0] * v0 + Se[j, 1] * v1 + Se[j, 2] * v2) / sn2
    return _unit(v0 - sv * Se[j, 0], v1 - sv * Se[j, 1], v2 - sv * Se[j, 2])


@njit(cache=True, inline="always", error_model="numpy")
def _gradient_along(L, wx, wy, wz, u0, u1, u2, d0, d1, d2):
    """``d . grad`` of :func:`_stratum_value` at ``u`` (``d`` need not be unit)."""
    g = wx * d0 + wy * d1 + wz * d2
    for e in range(2):
        _, ya, _, _, _, _ = _ellipsoid_terms(L, e, u0, u1, u2, d0, d1, d2, d0, d1, d2)
        g += ya
    return g


@njit(cache=True, inline="always", error_model="numpy")
def _support_point(c, r, L, S, k, u0, u1, u2):
    """The support point ``x(u)`` of the Minkowski difference (a segment perpendicular to ``u``: its end)."""
    x0, x1, x2 = c[0] + r * u0, c[1] + r * u1, c[2] + r * u2
    for e in range(2):
        p0, p1, p2 = _ellipsoid_point(L, e, u0, u1, u2)
        x0, x1, x2 = x0 + p0, x1 + p1, x2 + p2
    for j in range(k):
        sg = 1.0 if S[j, 0] * u0 + S[j, 1] * u1 + S[j, 2] * u2 >= 0.0 else -1.0
        x0, x1, x2 = x0 + sg * S[j, 0], x1 + sg * S[j, 1], x2 + sg * S[j, 2]
    return x0, x1, x2


@njit(cache=True, error_model="numpy")
def separated_solve(c, r, L, S, k, tol, u_out, work):
    """Certified signed distance of a separated two-ellipsoid pair, or a refusal.

    Parameters
    ----------
    c : array, shape (3,)
    r : float
    L : array, shape (2, 3, 3)
        ``L[i] = R_i diag(semi_axes_i)``.
    S : array, shape (2, 3)
        Segment half-vectors; the first ``k`` are used.
    k : int
    tol : float
        Accepted duality gap (absolute).
    u_out : array, shape (3,)
        Written with the minimising direction when certified.
    work : array, shape (3, 3)
        Work space; ``work[2, :k]`` holds the segments' multipliers on return.

    Returns
    -------
    certified : bool
    h : float
        ``min H`` (``-distance``) when certified, else the least ``H`` seen.
    gap : float
        The duality gap of the final direction (-1 when the walk gave up before one).
    """
    cn = np.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
    if not cn > 0.0:
        return False, np.inf, -1.0
    # Warm start: Gilbert's steps from the point c of M (the centres' difference) until the direction
    # -p / |p| of the point p nearest the origin so far has H < 0, i.e. proves the bodies apart.
    p0, p1, p2 = c[0], c[1], c[2]
    u0, u1, u2 = -c[0] / cn, -c[1] / cn, -c[2] / cn
    q0, q1, q2 = u0, u1, u2
    best = _h(c, r, L, S, k, u0, u1, u2)
    for it in range(MAX_WARM):
        if best < 0.0 and it >= MIN_WARM:
            break
        x0, x1, x2 = _support_point(c, r, L, S, k, q0, q1, q2)
        e0, e1, e2 = x0 - p0, x1 - p1, x2 - p2
        ee = e0 * e0 + e1 * e1 + e2 * e2
        if not ee > 0.0:
            break
        lam = min(1.0, max(0.0, -(p0 * e0 + p1 * e1 + p2 * e2) / ee))
        p0, p1, p2 = p0 + lam * e0, p1 + lam * e1, p2 + lam * e2
        pn = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
        if not pn > 0.0:
            return False, best, -1.0
        q0, q1, q2 = -p0 / pn, -p1 / pn, -p2 / pn
        hv = _h(c, r, L, S, k, q0, q1, q2)
        if hv < best:
            best = hv
            u0, u1, u2 = q0, q1, q2
    # np.bool_, not a literal: numba would compile _walk (and inner_bound) once for each value of the flag
    done, u0, u1, u2, ke, sgm = _walk(c, r, L, S, k, tol, u0, u1, u2, np.bool_(False), work)
    if not done:
        return False, best, -1.0
    h, witness, xn = _certificate(c, r, L, S, k, ke, sgm, u0, u1, u2, work)
    gap = xn + h
    u_out[0], u_out[1], u_out[2] = u0, u1, u2
    return h < 0.0 and gap <= tol and witness <= tol, h, gap


@njit(cache=True, error_model="numpy")
def _walk(c, r, L, S, k, tol, u0, u1, u2, exact_hessian, work):
    """Newton steps and the active-set walk from ``u`` to a stationary point of ``H`` (see the module
    docstring). Returns ``(done, u0, u1, u2, ke, sgm)``; ``done`` is False when the walk gave up.

    ``work`` (3, 3): rows 0-1 receive the segments (parallel ones merged), ``work[2, 0:2]`` the
    multipliers of the kink circles the direction ends on (``nan`` for a segment off its circle).
    Also returned: the number of segments after merging and the sign of the merge.
    ``exact_hessian`` uses the Riemannian Hessian as it is wherever it is positive definite (a
    penetrating pair's minimum, ``H - r > 0``), with the flipped sign only where it is not; without it
    the sign is always flipped (the separated path).
    """
    # Exactly parallel segments share one kink circle: merged into one segment (the point of M and the
    # bound below still use each segment, so an almost parallel pair only widens the gap).
    Se = work[0:2]
    ke = k
    sgm = 1.0
    for j in range(k):
        for i in range(3):
            Se[j, i] = S[j, i]
    if k == 2:
        n0 = S[0, 1] * S[1, 2] - S[0, 2] * S[1, 1]
        n1 = S[0, 2] * S[1, 0] - S[0, 0] * S[1, 2]
        n2 = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        l0 = np.sqrt(S[0, 0] * S[0, 0] + S[0, 1] * S[0, 1] + S[0, 2] * S[0, 2])
        l1 = np.sqrt(S[1, 0] * S[1, 0] + S[1, 1] * S[1, 1] + S[1, 2] * S[1, 2])
        if np.sqrt(n0 * n0 + n1 * n1 + n2 * n2) <= MERGE_SINE * l0 * l1:
            sgm = 1.0 if S[0, 0] * S[1, 0] + S[0, 1] * S[1, 1] + S[0, 2] * S[1, 2] >= 0.0 else -1.0
            for i in range(3):
                Se[0, i] = S[0, i] + sgm * S[1, i]
            ke = 1
    work[2, 0] = np.nan
    work[2, 1] = np.nan
    # Stratum: act_j (on circle j) or sign sg_j of s_j . u.
    sg0 = 1.0
    sg1 = 1.0
    if ke >= 1 and Se[0, 0] * u0 + Se[0, 1] * u1 + Se[0, 2] * u2 < 0.0:
        sg0 = -1.0
    if ke >= 2 and Se[1, 0] * u0 + Se[1, 1] * u1 + Se[1, 2] * u2 < 0.0:
        sg1 = -1.0
    act0 = False
    act1 = False
    walks = 0
    done = False
    t0 = 0.0
    t1 = 0.0
    for _ in range(MAX_STEPS):
        nact = int(act0) + int(act1)
        # w: the centre plus the segments off their circles, with their signs
        wx, wy, wz = c[0], c[1], c[2]
        if ke >= 1 and not act0:
            wx, wy, wz = wx + sg0 * Se[0, 0], wy + sg0 * Se[0, 1], wz + sg0 * Se[0, 2]
        if ke >= 2 and not act1:
            wx, wy, wz = wx + sg1 * Se[1, 0], wy + sg1 * Se[1, 1], wz + sg1 * Se[1, 2]
        if nact == 2:
            # The fixed point of both circles: multipliers from P grad + t0 s0 + t1 s1 = 0.
            g0 = _gradient_along(L, wx, wy, wz, u0, u1, u2, Se[0, 0], Se[0, 1], Se[0, 2])
            g1 = _gradient_along(L, wx, wy, wz, u0, u1, u2, Se[1, 0], Se[1, 1], Se[1, 2])
            a = Se[0, 0] * Se[0, 0] + Se[0, 1] * Se[0, 1] + Se[0, 2] * Se[0, 2]
            b = Se[0, 0] * Se[1, 0] + Se[0, 1] * Se[1, 1] + Se[0, 2] * Se[1, 2]
            d = Se[1, 0] * Se[1, 0] + Se[1, 1] * Se[1, 1] + Se[1, 2] * Se[1, 2]
            det = a * d - b * b
            t0 = -(d * g0 - b * g1) / det
            t1 = -(a * g1 - b * g0) / det
            e0 = abs(t0) - 1.0
            e1 = abs(t1) - 1.0
            if e0 <= 0.0 and e1 <= 0.0:
                done = True
                break
            walks += 1
            if e0 >= e1:
                act0 = False
                sg0 = 1.0 if t0 > 0.0 else -1.0
            else:
                act1 = False
                sg1 = 1.0 if t1 > 0.0 else -1.0
            continue
        val = _stratum_value(L, wx, wy, wz, u0, u1, u2)
        if nact == 1:
            j = 0 if act0 else 1
            sn = np.sqrt(Se[j, 0] * Se[j, 0] + Se[j, 1] * Se[j, 1] + Se[j, 2] * Se[j, 2])
            h0, h1, h2 = Se[j, 0] / sn, Se[j, 1] / sn, Se[j, 2] / sn
            # d = s_hat x u is the circle's tangent
            d0, d1, d2 = _unit(h1 * u2 - h2 * u1, h2 * u0 - h0 * u2, h0 * u1 - h1 * u0)
            gd = wx * d0 + wy * d1 + wz * d2
            hdd = -val
            qsum = 0.0
            for e in range(2):
                _, ya, _, q, _, _ = _ellipsoid_terms(L, e, u0, u1, u2, d0, d1, d2, d0, d1, d2)
                gd += ya
                hdd += q
                qsum += q
            flipped = not (exact_hessian and hdd > 0.0)
            if exact_hessian and not hdd > 0.0:
                hdd = abs(val) + qsum
            if not hdd > 0.0:
                return False, u0, u1, u2, ke, sgm
            a = -gd / hdd
            x0, x1, x2 = a * d0, a * d1, a * d2
        else:
            d0, d1, d2 = perpendicular_unit(u0, u1, u2)
            f0, f1, f2 = u1 * d2 - u2 * d1, u2 * d0 - u0 * d2, u0 * d1 - u1 * d0
            gd = wx * d0 + wy * d1 + wz * d2
            gf = wx * f0 + wy * f1 + wz * f2
            shift = -val if exact_hessian else abs(val)
            hdd = shift
            hff = shift
            hdf = 0.0
            for e in range(2):
                _, ya, yb, qdd, qdf, qff = _ellipsoid_terms(L, e, u0, u1, u2, d0, d1, d2, f0, f1, f2)
                gd += ya
                gf += yb
                hdd += qdd
                hdf += qdf
                hff += qff
            det = hdd * hff - hdf * hdf
            flipped = not (exact_hessian and hdd > 0.0 and det > 0.0)
            if exact_hessian and not (hdd > 0.0 and det > 0.0):
                hdd += abs(val) - shift
                hff += abs(val) - shift
                det = hdd * hff - hdf * hdf
            if not (hdd > 0.0 and det > 0.0):
                return False, u0, u1, u2, ke, sgm
            a = -(hff * gd - hdf * gf) / det
            b = -(hdd * gf - hdf * gd) / det
            x0, x1, x2 = a * d0 + b * f0, a * d1 + b * f1, a * d2 + b * f2
        step = np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        newton_step = step
        if step > MAX_STEP:
            x0, x1, x2 = x0 * (MAX_STEP / step), x1 * (MAX_STEP / step), x2 * (MAX_STEP / step)
            step = MAX_STEP
        # The first kink circle the step crosses (segments off their circles only).
        tau = 1.0
        hit = -1
        for j in range(ke):
            if (j == 0 and act0) or (j == 1 and act1):
                continue
            sgj = sg0 if j == 0 else sg1
            su = Se[j, 0] * u0 + Se[j, 1] * u1 + Se[j, 2] * u2
            sx = Se[j, 0] * x0 + Se[j, 1] * x1 + Se[j, 2] * x2
            if sgj * (su + sx) < 0.0 and sx != 0.0:
                tj = max(0.0, -su / sx)
                if tj < tau:
                    tau = tj
                    hit = j
        if hit >= 0:
            v0, v1, v2 = u0 + tau * x0, u1 + tau * x1, u2 + tau * x2
            sn2 = Se[hit, 0] * Se[hit, 0] + Se[hit, 1] * Se[hit, 1] + Se[hit, 2] * Se[hit, 2]
            sv = (Se[hit, 0] * v0 + Se[hit, 1] * v1 + Se[hit, 2] * v2) / sn2
            v0, v1, v2 = v0 - sv * Se[hit, 0], v1 - sv * Se[hit, 1], v2 - sv * Se[hit, 2]
            if nact == 1:
                # now on both circles: their intersection nearest u
                j = 0 if act0 else 1
                n0 = Se[0, 1] * Se[1, 2] - Se[0, 2] * Se[1, 1]
                n1 = Se[0, 2] * Se[1, 0] - Se[0, 0] * Se[1, 2]
                n2 = Se[0, 0] * Se[1, 1] - Se[0, 1] * Se[1, 0]
                nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
                if not nn > PARALLEL_SINE * np.sqrt(sn2) * np.sqrt(
                        Se[j, 0] * Se[j, 0] + Se[j, 1] * Se[j, 1] + Se[j, 2] * Se[j, 2]):
                    return False, u0, u1, u2, ke, sgm
                sgn = 1.0 if n0 * v0 + n1 * v1 + n2 * v2 >= 0.0 else -1.0
                v0, v1, v2 = sgn * n0 / nn, sgn * n1 / nn, sgn * n2 / nn
            else:
                v0, v1, v2 = _unit(v0, v1, v2)
            u0, u1, u2 = v0, v1, v2
            if hit == 0:
                act0 = True
            else:
                act1 = True
            walks += 1
            if walks > MAX_WALK:
                return False, u0, u1, u2, ke, sgm
            continue
        # Backtracking on the stratum's value (a full step may tie within rounding near the minimum).
        accepted = False
        halvings = 0
        for _ls in range(30):
            v0, v1, v2 = _unit(u0 + x0, u1 + x1, u2 + x2)
            if nact == 1:
                v0, v1, v2 = _onto_circle(Se, 0 if act0 else 1, v0, v1, v2)
            nv = _stratum_value(L, wx, wy, wz, v0, v1, v2)
            if nv <= val + 1e-3 * tol:
                accepted = True
                break
            x0, x1, x2 = 0.5 * x0, 0.5 * x1, 0.5 * x2
            step *= 0.5
            halvings += 1
        if not accepted:
            return False, u0, u1, u2, ke, sgm
        if flipped and exact_hessian and halvings == 0:
            # where H curves down the flipped model's step is too short (a walk along a flat valley
            # would take dozens of them): doubled while H keeps falling, within the stratum
            for _grow in range(MAX_GROW):
                if 2.0 * step > MAX_STEP:
                    break
                y0, y1, y2 = _unit(u0 + 2.0 * x0, u1 + 2.0 * x1, u2 + 2.0 * x2)
                if nact == 1:
                    y0, y1, y2 = _onto_circle(Se, 0 if act0 else 1, y0, y1, y2)
                inside = True
                for j in range(ke):
                    if not ((j == 0 and act0) or (j == 1 and act1)):
                        sgj = sg0 if j == 0 else sg1
                        inside = inside and sgj * (Se[j, 0] * y0 + Se[j, 1] * y1 + Se[j, 2] * y2) > 0.0
                ny = _stratum_value(L, wx, wy, wz, y0, y1, y2)
                if not (inside and ny < nv):
                    break
                v0, v1, v2, nv = y0, y1, y2, ny
                x0, x1, x2 = 2.0 * x0, 2.0 * x1, 2.0 * x2
                step *= 2.0
        u0, u1, u2 = v0, v1, v2
        if newton_step >= STEP_TOL:
            continue
        # Converged in the stratum: a circle whose multiplier leaves [-1, 1] is left.
        if nact == 0:
            done = True
            break
        j = 0 if act0 else 1
        sn2 = Se[j, 0] * Se[j, 0] + Se[j, 1] * Se[j, 1] + Se[j, 2] * Se[j, 2]
        tj = -_gradient_along(L, wx, wy, wz, u0, u1, u2, Se[j, 0], Se[j, 1], Se[j, 2]) / sn2
        if j == 0:
            t0 = tj
        else:
            t1 = tj
        if abs(tj) <= 1.0:
            done = True
            break
        walks += 1
        if walks > MAX_WALK:
            return False, u0, u1, u2, ke, sgm
        if j == 0:
            act0 = False
            sg0 = 1.0 if tj > 0.0 else -1.0
        else:
            act1 = False
            sg1 = 1.0 if tj > 0.0 else -1.0
    if not done:
        return False, u0, u1, u2, ke, sgm
    if act0:
        work[2, 0] = t0
    if act1:
        work[2, 1] = t1
    return True, u0, u1, u2, ke, sgm


@njit(cache=True, inline="always", error_model="numpy")
def _certificate(c, r, L, S, k, ke, sgm, u0, u1, u2, work):
    """The point ``x`` of ``M`` at the end of :func:`_walk`: returns ``(H(u), |x - H(u) u|, |x|)`` and
    writes the segments' multipliers to ``work[2, :k]``.

    A segment on its kink circle takes its multiplier clamped to [-1, 1], the others the sign of
    ``s_j . u``. ``point_a - point_b = x``, so the middle value says how far the witness points are from
    ``distance x normal``: the gap bounds the distance's error only, this asks for the direction too.
    """
    Se = work[0:2]
    x0, x1, x2 = c[0] + r * u0, c[1] + r * u1, c[2] + r * u2
    for e in range(2):
        p0, p1, p2 = _ellipsoid_point(L, e, u0, u1, u2)
        x0, x1, x2 = x0 + p0, x1 + p1, x2 + p2
    for j in range(ke):
        tw = work[2, j]
        if tw == tw:
            tj = min(1.0, max(-1.0, tw))
        else:
            tj = 1.0 if Se[j, 0] * u0 + Se[j, 1] * u1 + Se[j, 2] * u2 >= 0.0 else -1.0
        work[2, j] = tj
        x0, x1, x2 = x0 + tj * Se[j, 0], x1 + tj * Se[j, 1], x2 + tj * Se[j, 2]
    if ke < k:
        work[2, 1] = sgm * work[2, 0]
    h = _h(c, r, L, S, k, u0, u1, u2)
    r0, r1, r2 = x0 - h * u0, x1 - h * u1, x2 - h * u2
    return h, np.sqrt(r0 * r0 + r1 * r1 + r2 * r2), np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)


@njit(cache=True, inline="always", error_model="numpy")
def _h(c, r, L, S, k, u0, u1, u2):
    """``H(u)`` from scalars (:func:`h_value.support_value` without the array)."""
    h = c[0] * u0 + c[1] * u1 + c[2] * u2 + r
    for e in range(2):
        y0 = L[e, 0, 0] * u0 + L[e, 1, 0] * u1 + L[e, 2, 0] * u2
        y1 = L[e, 0, 1] * u0 + L[e, 1, 1] * u1 + L[e, 2, 1] * u2
        y2 = L[e, 0, 2] * u0 + L[e, 1, 2] * u1 + L[e, 2, 2] * u2
        h += np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    for j in range(k):
        h += abs(S[j, 0] * u0 + S[j, 1] * u1 + S[j, 2] * u2)
    return h


# The steps every row takes once (this, _best_start, penetrating_solve, _certificate, ball_in_folded_body)
# are inlined: passing their array arguments cost about 6% of a row. _walk and _best_inner_bound are not
# (inlining them as well more than doubled the compile time). An inlined function runs under its
# caller's error model, so only functions whose callers all use numpy's are marked.
@njit(cache=True, inline="always", error_model="numpy")
def pair_problem(cA, rA, RA, DA, sA, cB, rB, RB, DB, sB, i, c, L, S):
    """``H``'s data of row ``i`` of a packed two-ellipsoid batch (see :func:`separated_rows`): writes ``c``
    (3,), ``L`` (2, 3, 3) and ``S`` (2, 3); returns ``(r, k, scale)``, ``scale`` the size of the pair
    the certificate's tolerance is relative to (as in :func:`support.minimize_two_ellipsoids`)."""
    r = rA[i] + rB[i]
    for a in range(3):
        c[a] = cA[i, a] - cB[i, a]
        for b in range(3):
            L[0, a, b] = RA[i, a, b] * DA[i, b]
            L[1, a, b] = RB[i, a, b] * DB[i, b]
    scale = r + np.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
    for a in range(3):
        scale += DA[i, a] + DB[i, a]
    k = 0
    n = np.sqrt(sA[i, 0] * sA[i, 0] + sA[i, 1] * sA[i, 1] + sA[i, 2] * sA[i, 2])
    if n > 0.0:
        for a in range(3):
            S[k, a] = sA[i, a]
        k += 1
        scale += n
    n = np.sqrt(sB[i, 0] * sB[i, 0] + sB[i, 1] * sB[i, 1] + sB[i, 2] * sB[i, 2])
    if n > 0.0:
        for a in range(3):
            S[k, a] = -sB[i, a]
        k += 1
        scale += n
    return r, k, scale


#: Rows of the work space of :func:`separated_row`, and the row that holds the last direction on return.
WORK_ROWS = 16
DIRECTION_ROW = 3


@njit(cache=True, error_model="numpy")
def separated_row(cA, rA, RA, DA, sA, cB, rB, RB, DB, sB, i, tol, dist, pa, pb, normal, L, work):
    """Row ``i`` of a packed two-ellipsoid batch through :func:`certified_solve`; returns whether it
    certified (then ``dist[i]``, ``pa[i]``, ``pb[i]`` and ``normal[i]`` are written, else nothing).

    ``L`` (2, 3, 3) and ``work`` (``WORK_ROWS``, 3) are work space; on a refusal
    ``work[DIRECTION_ROW]`` holds the fast path's last direction (a start for the exhaustive search).
    (``L`` is its own array: as a reshaped view of ``work`` it cost up to 0.08 us a row.)
    The witness points are the bodies' support points in ``+-normal`` with each segment at its
    multiplier, so ``pa - pb`` is the certificate's point of ``M``.
    """
    c = work[0]
    S = work[1:3]
    u = work[DIRECTION_ROW]
    inner = work[4:16]
    r, k, scale = pair_problem(cA, rA, RA, DA, sA, cB, rB, RB, DB, sB, i, c, L, S)
    path, h = certified_solve(c, r, L, S, k, tol * scale, u, inner)
    if path == 0:
        return False
    u0, u1, u2 = u[0], u[1], u[2]
    xa0, xa1, xa2 = _ellipsoid_point(L, 0, u0, u1, u2)
    xb0, xb1, xb2 = _ellipsoid_point(L, 1, u0, u1, u2)
    # multipliers in the order S was built: A's segment first, then B's, each only if its length is
    # positive (the test of pair_problem: a subnormal half-vector has length 0 and is not a segment)
    has_a = sA[i, 0] * sA[i, 0] + sA[i, 1] * sA[i, 1] + sA[i, 2] * sA[i, 2] > 0.0
    ta = inner[2, 0] if has_a else 0.0
    tb = 0.0
    if sB[i, 0] * sB[i, 0] + sB[i, 1] * sB[i, 1] + sB[i, 2] * sB[i, 2] > 0.0:
        tb = inner[2, 1] if has_a else inner[2, 0]
    ra = rA[i]
    rb = rB[i]
    pa[i, 0] = cA[i, 0] + ra * u0 + xa0 + ta * sA[i, 0]
    pa[i, 1] = cA[i, 1] + ra * u1 + xa1 + ta * sA[i, 1]
    pa[i, 2] = cA[i, 2] + ra * u2 + xa2 + ta * sA[i, 2]
    pb[i, 0] = cB[i, 0] - rb * u0 - xb0 + tb * sB[i, 0]
    pb[i, 1] = cB[i, 1] - rb * u1 - xb1 + tb * sB[i, 1]
    pb[i, 2] = cB[i, 2] - rb * u2 - xb2 + tb * sB[i, 2]
    normal[i, 0], normal[i, 1], normal[i, 2] = u0, u1, u2
    dist[i] = -h
    return True


@njit(cache=True, error_model="numpy")
def separated_rows(cA, rA, RA, DA, sA, cB, rB, RB, DB, sB, tol, certified, gap, h):
    """:func:`separated_solve` over a packed batch of two-ellipsoid pairs (see :func:`pairs.pack`'s arrays),
    for counting the rows the fast path certifies.

    Parameters
    ----------
    cA, sA, cB, sB : arrays, shape (N, 3)
    rA, rB : arrays, shape (N,)
    RA, RB : arrays, shape (N, 3, 3)
    DA, DB : arrays, shape (N, 3)
    tol : float
        Relative tolerance of the certificate.
    certified : bool array, shape (N,)
    gap : array, shape (N,)
        The duality gap relative to the size of the pair (negative: the walk gave up).
    h : array, shape (N,)
        ``min H`` where certified (``-distance``), else the least ``H`` seen.
    """
    c = np.empty(3)
    L = np.empty((2, 3, 3))
    S = np.zeros((2, 3))
    u = np.empty(3)
    t = np.empty((3, 3))
    for i in range(certified.shape[0]):
        r, k, scale = pair_problem(cA, rA, RA, DA, sA, cB, rB, RB, DB, sB, i, c, L, S)
        ok, h[i], g = separated_solve(c, r, L, S, k, tol * scale, u, t)
        certified[i] = ok
        gap[i] = g / scale if g >= 0.0 else g


# --------------------------------------------------------------------------------------------
# Penetrating (and touching) pairs: a local minimum certified by an inner one-ellipsoid body.
# --------------------------------------------------------------------------------------------

#: Twists of the inner body about ``b`` tried (evenly spaced over a turn): the bound is exact to second
#: order only for some of them, and which depends on the pair.
TWISTS = 4
#: Golden-section steps refining the best twist of the grid, and the ratio.
TWIST_REFINE = 8
GOLDEN = 0.6180339887498949
#: Local solves (from the best start, then from the minimiser of a failed bound) before giving up.
MAX_DEEP_TRIES = 3
#: ``keep`` of :func:`inner_bound` for both segments kept exact, and of :func:`_inner_body` for every segment
#: off its kink circle entering by its linear minorant instead of being folded (see
#: :func:`ball_in_folded_body`).
BOTH_SEGMENTS = 2
LINEAR_SEGMENTS = -2
#: Which certificate :func:`penetrating_solve` found (``REFUSED_STATIONARY``: none, at a stationary point of
#: ``H`` whose witness is within the tolerance, where the inner bodies failed).
REFUSED = 0
ONE_BODY = 1
TWO_HALVES = 2
REFUSED_STATIONARY = 3
#: Two stationary points closer than this (chord) are one basin's minimum (no half-sphere certificate).
SAME_BASIN = 1e-6
#: :func:`_saddle`: the downward curvature (relative to the body's size) past which an inner body is not
#: solved, and the sine within which a kept segment counts as on its kink circle.
SADDLE_MARGIN = 1e-8
SADDLE_KINK = 1e-6


@njit(cache=True, inline="always", error_model="numpy")
def _touching_axes(L, u0, u1, u2):
    """``a = L_1^T u / |L_1^T u|`` and ``b = L_0^T u / |L_0^T u|``, the directions an inner body's ``Q``
    must map onto each other to touch ``M`` at ``u``: returns ``(a0, a1, a2, b0, b1, b2)``."""
    y0, y1, y2 = 0.0, 0.0, 0.0
    z0, z1, z2 = 0.0, 0.0, 0.0
    for m in range(3):
        ym = L[0, 0, m] * u0 + L[0, 1, m] * u1 + L[0, 2, m] * u2
        zm = L[1, 0, m] * u0 + L[1, 1, m] * u1 + L[1, 2, m] * u2
        if m == 0:
            y0, z0 = ym, zm
        elif m == 1:
            y1, z1 = ym, zm
        else:
            y2, z2 = ym, zm
    b0, b1, b2 = _unit(y0, y1, y2)
    a0, a1, a2 = _unit(z0, z1, z2)
    return a0, a1, a2, b0, b1, b2


@njit(cache=True, inline="always", error_model="numpy")
def _base_map(a0, a1, a2, b0, b1, b2, reflect, Q):
    """An orthogonal ``Q`` (3, 3) with ``Q a = b``, written to ``Q``: the Householder reflection of ``a - b``
    (``reflect``), else the rotation about ``a x b`` (through ``pi`` about an axis perpendicular to ``b``
    composed with the reflection when ``a`` and ``b`` are nearly opposite)."""
    cth = a0 * b0 + a1 * b1 + a2 * b2
    if not reflect and cth > -0.5:
        # Q = I + [v]_x + [v]_x^2 / (1 + a.b), v = a x b
        v0, v1, v2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        f = 1.0 / (1.0 + cth)
        vv = v0 * v0 + v1 * v1 + v2 * v2
        Q[0, 0] = 1.0 + (v0 * v0 - vv) * f
        Q[1, 1] = 1.0 + (v1 * v1 - vv) * f
        Q[2, 2] = 1.0 + (v2 * v2 - vv) * f
        Q[0, 1], Q[1, 0] = -v2 + v0 * v1 * f, v2 + v0 * v1 * f
        Q[0, 2], Q[2, 0] = v1 + v0 * v2 * f, -v1 + v0 * v2 * f
        Q[1, 2], Q[2, 1] = -v0 + v1 * v2 * f, v0 + v1 * v2 * f
        return
    # Q = I - 2 w w^T / |w|^2, w = a - b (the identity when a = b)
    w0, w1, w2 = a0 - b0, a1 - b1, a2 - b2
    ww = w0 * w0 + w1 * w1 + w2 * w2
    inv = 2.0 / ww if ww > 0.0 else 0.0
    for m in range(3):
        wm = w0 if m == 0 else (w1 if m == 1 else w2)
        Q[m, 0] = (1.0 if m == 0 else 0.0) - inv * wm * w0
        Q[m, 1] = (1.0 if m == 1 else 0.0) - inv * wm * w1
        Q[m, 2] = (1.0 if m == 2 else 0.0) - inv * wm * w2
    if reflect == (ww > 0.0):
        return
    # the other parity: compose with the reflection in the plane perpendicular to p, p perpendicular to b
    p0, p1, p2 = perpendicular_unit(b0, b1, b2)
    for n in range(3):
        pq = 2.0 * (p0 * Q[0, n] + p1 * Q[1, n] + p2 * Q[2, n])
        Q[0, n] -= pq * p0
        Q[1, n] -= pq * p1
        Q[2, n] -= pq * p2


@njit(cache=True, inline="always", error_model="numpy")
def _inner_body(c, L, S, k, u0, u1, u2, twist, reflect, keep, xi0, xi1, hx, hy, hz, work):
    """The inner body of :func:`inner_bound` (same arguments): writes ``L_G`` to ``work[0:3]`` (``work[3:9]``
    is work space) and returns the centre ``c'`` with the half-space and the linear minorants in it."""
    LG = work[0:3]
    V = work[3:6]
    A = work[6:9]
    a0, a1, a2, b0, b1, b2 = _touching_axes(L, u0, u1, u2)
    _base_map(a0, a1, a2, b0, b1, b2, reflect, A)
    # Q = R_b(twist) Q_0 = cos Q_0 + sin [b]_x Q_0 + (1 - cos) b (b^T Q_0), into V
    ct, st = np.cos(twist), np.sin(twist)
    for n in range(3):
        q0, q1, q2 = A[0, n], A[1, n], A[2, n]
        bq = (1.0 - ct) * (b0 * q0 + b1 * q1 + b2 * q2)
        V[0, n] = ct * q0 + st * (b1 * q2 - b2 * q1) + bq * b0
        V[1, n] = ct * q1 + st * (b2 * q0 - b0 * q2) + bq * b1
        V[2, n] = ct * q2 + st * (b0 * q1 - b1 * q0) + bq * b2
    for i in range(3):
        for m in range(3):
            LG[i, m] = L[0, i, m] + L[1, i, 0] * V[m, 0] + L[1, i, 1] * V[m, 1] + L[1, i, 2] * V[m, 2]
    cx, cy, cz = c[0] - hx, c[1] - hy, c[2] - hz
    for j in range(k):
        if j == keep or keep == BOTH_SEGMENTS:
            continue
        xj = xi0 if j == 0 else xi1
        if xj == xj:
            cx, cy, cz = cx + xj * S[j, 0], cy + xj * S[j, 1], cz + xj * S[j, 2]
            continue
        sg = 1.0 if S[j, 0] * u0 + S[j, 1] * u1 + S[j, 2] * u2 >= 0.0 else -1.0
        if keep == LINEAR_SEGMENTS:
            cx, cy, cz = cx + sg * S[j, 0], cy + sg * S[j, 1], cz + sg * S[j, 2]
            continue
        for i in range(3):
            LG[i, 0] += sg * S[j, i] * b0
            LG[i, 1] += sg * S[j, i] * b1
            LG[i, 2] += sg * S[j, i] * b2
    return cx, cy, cz


@njit(cache=True, inline="always", error_model="numpy")
def _saddle(cx, cy, cz, LG, S, k, keep, xi0, xi1, hx, hy, hz, u0, u1, u2):
    """Whether the inner body ``G`` of :func:`inner_bound` (centre ``c'``, ``L_G`` (3, 3), the segments
    ``keep`` exact, ``xi`` and the half-space ``h`` as there) curves down at ``u``, along a direction in which
    it is smooth there, by more than ``SADDLE_MARGIN`` of its size.

    ``u`` is stationary for ``G`` wherever it is for ``H``, so such a ``G`` has no local minimum at ``u``
    and dips below ``G(u) = H(u)`` beside it. Whether the dip reaches the tolerance is not proven here (it
    needs the third derivatives); measured, such bodies fail, so :func:`_best_inner_bound` does not
    solve them after its first body. Exactness does not rest on this test: a body it skips can only
    send a row to the exhaustive search.

    The Riemannian Hessian of the positively homogeneous ``F = G - r`` is the tangential Hessian of
    ``|L_G^T v|`` less ``F(u)`` (the linear terms have none, and the half-space term ``|h . v| - h . v`` is
    zero near ``u``); with a kept segment on or near its kink circle at ``u`` only the circle's own direction
    counts, with two there none (a corner: False)."""
    f = cx * u0 + cy * u1 + cz * u2 + abs(hx * u0 + hy * u1 + hz * u2)
    size = np.sqrt(cx * cx + cy * cy + cz * cz)
    for i in range(3):
        size += np.sqrt(LG[i, 0] * LG[i, 0] + LG[i, 1] * LG[i, 1] + LG[i, 2] * LG[i, 2])
    on = -1
    for j in range(k):
        if not (j == keep or keep == BOTH_SEGMENTS):
            continue
        sn = np.sqrt(S[j, 0] * S[j, 0] + S[j, 1] * S[j, 1] + S[j, 2] * S[j, 2])
        su = S[j, 0] * u0 + S[j, 1] * u1 + S[j, 2] * u2
        f += abs(su)
        size += sn
        xj = xi0 if j == 0 else xi1
        if xj == xj or abs(su) <= SADDLE_KINK * sn:
            if on >= 0:
                return False
            on = j
    if on >= 0:
        # the tangent of the kink circle s . v = 0 at u, alone (its curvature is then hdd below)
        d0, d1, d2 = _unit(u1 * S[on, 2] - u2 * S[on, 1], u2 * S[on, 0] - u0 * S[on, 2], u0 * S[on, 1] - u1 * S[on, 0])
    else:
        d0, d1, d2 = perpendicular_unit(u0, u1, u2)
    f0, f1, f2 = u1 * d2 - u2 * d1, u2 * d0 - u0 * d2, u0 * d1 - u1 * d0
    ny, _, _, qdd, qdf, qff = _ellipsoid_terms(LG.reshape((1, 3, 3)), 0, u0, u1, u2, d0, d1, d2, f0, f1, f2)
    if not ny > 0.0:
        return False
    f += ny
    size += ny
    hdd, hdf, hff = qdd - f, qdf, qff - f
    least = hdd if on >= 0 else 0.5 * (hdd + hff) - np.sqrt(0.25 * (hdd - hff) * (hdd - hff) + hdf * hdf)
    return least < -SADDLE_MARGIN * size


@njit(cache=True, error_model="numpy")
def inner_bound(c, r, L, S, k, u0, u1, u2, twist, reflect, keep, xi0, xi1, hx, hy, hz, target, skip_saddle,
                work):
    """A lower bound of ``min H`` that is tight at the direction ``u``, and the direction of its minimum.

    For any orthogonal ``Q`` and unit ``b``, ``|L_0^T v| + |L_1^T v| + |s . v| >= |(L_0 + L_1 Q^T + s b^T)^T v|``
    (the triangle inequality), and ``|s . v| >= xi s . v`` for ``|xi| <= 1``, so ``H >= G = c'.v + r +
    |L_G^T v| + |s_keep . v|``, the support function of one ellipsoid and one segment: its global minimum is
    exact (:mod:`one_ellipsoid`). ``Q`` maps ``a = L_1^T u / |L_1^T u|`` to ``b = L_0^T u / |L_0^T u|`` and
    each folded segment enters as ``sign(s_j . u) s_j b^T``, so every folded term points the same way at
    ``u`` and ``G(u) = H(u)``. A segment on its kink circle at ``u`` is not folded (that loses the bound at
    first order) but replaced by its linear minorant with the walk's multiplier, which keeps ``u``
    stationary for ``G``.

    Parameters
    ----------
    c, r, L, S, k
        As in :func:`separated_solve`.
    u0, u1, u2 : float
        The unit direction the bound is tight at.
    twist : float
        ``Q = R_b(twist) Q_0``, a rotation about ``b`` after the base map ``Q_0`` (rad). The bound is valid
        for every ``Q``; which one is tight to second order depends on the pair, so the caller tries several.
    reflect : bool
        ``Q_0`` the Householder reflection taking ``a`` to ``b``; else the rotation about ``a x b`` (two
        families of inner bodies: where one is too thin the other often is not).
    keep : int
        The segment kept exact (``-1``: none; ``BOTH_SEGMENTS``: both, with two segments;
        ``LINEAR_SEGMENTS``: none, and those off their kink circles by their linear minorants, not
        folded). Two exact segments (both, or one and the half-space term) go to
        :func:`one_ellipsoid.two_segment_minimum`.
    xi0, xi1 : float
        The multipliers of segments 0 and 1 on their kink circles at ``u`` (``nan``: off its circle).
    hx, hy, hz : float
        ``h = lam n``: bound ``H`` only on the half of the sphere ``n . v >= 0``, by
        ``G + lam (|n . v| - n . v)``, which is ``G`` there and, for ``lam`` above the Lipschitz constant
        of ``G``, has its minimum there (zero: the whole sphere). Not with ``BOTH_SEGMENTS``.
    target : float
        The value the caller needs: a body whose fast solve (uncertified) ends below it is not solved
        exactly.
    skip_saddle : bool
        Return ``(-inf, u)`` unsolved for a body that curves down at ``u`` (:func:`_saddle`).
    work : array, shape (9, 3)

    Returns
    -------
    lower : float
        ``min G`` (over the half of the sphere, with ``h``) less a bound of the eigen-decomposition's
        error (``-inf`` when degenerate): a proven lower bound of ``min H`` when it reaches ``target``;
        below it, possibly the value at the fast solve's end instead.
    g0, g1, g2 : float
        The direction of ``min G``.
    """
    LG = work[0:3]
    V = work[3:6]
    A = work[6:9]
    cx, cy, cz = _inner_body(c, L, S, k, u0, u1, u2, twist, reflect, keep, xi0, xi1, hx, hy, hz, work)
    if skip_saddle and _saddle(cx, cy, cz, LG, S, k, keep, xi0, xi1, hx, hy, hz, u0, u1, u2):
        return -np.inf, u0, u1, u2
    for i in range(3):
        for j in range(3):
            A[i, j] = LG[i, 0] * LG[j, 0] + LG[i, 1] * LG[j, 1] + LG[i, 2] * LG[j, 2]
    lam0, lam1, lam2, resid = eigh3(A, V, LG)
    dmin2 = min(lam0, lam1, lam2)
    if not dmin2 > 0.0:
        return -np.inf, u0, u1, u2
    d0, d1, d2 = np.sqrt(lam0), np.sqrt(lam1), np.sqrt(lam2)
    # local frame of the ellipsoid: c and the kept segment in the eigenvector basis
    wx, wy, wz = cx, cy, cz
    cx = V[0, 0] * wx + V[1, 0] * wy + V[2, 0] * wz
    cy = V[0, 1] * wx + V[1, 1] * wy + V[2, 1] * wz
    cz = V[0, 2] * wx + V[1, 2] * wy + V[2, 2] * wz
    # the segment slots: s (one-ellipsoid solver), and t too (two_segment_minimum) when two are exact
    half = hx != 0.0 or hy != 0.0 or hz != 0.0
    two = keep == BOTH_SEGMENTS or (half and 0 <= keep < k)
    kx, ky, kz = hx, hy, hz
    if keep == BOTH_SEGMENTS:
        kx, ky, kz = S[1, 0], S[1, 1], S[1, 2]
    elif 0 <= keep < k and not half:
        kx, ky, kz = S[keep, 0], S[keep, 1], S[keep, 2]
    sx = V[0, 0] * kx + V[1, 0] * ky + V[2, 0] * kz
    sy = V[0, 1] * kx + V[1, 1] * ky + V[2, 1] * kz
    sz = V[0, 2] * kx + V[1, 2] * ky + V[2, 2] * kz
    size = r + np.sqrt(cx * cx + cy * cy + cz * cz) + d0 + d1 + d2 + np.sqrt(sx * sx + sy * sy + sz * sz)
    if two:
        j = 0 if keep == BOTH_SEGMENTS else keep
        tx = V[0, 0] * S[j, 0] + V[1, 0] * S[j, 1] + V[2, 0] * S[j, 2]
        ty = V[0, 1] * S[j, 0] + V[1, 1] * S[j, 1] + V[2, 1] * S[j, 2]
        tz = V[0, 2] * S[j, 0] + V[1, 2] * S[j, 1] + V[2, 2] * S[j, 2]
        hv, v0, v1, v2 = two_segment_minimum(cx, cy, cz, r, d0, d1, d2, tx, ty, tz, sx, sy, sz)
        slack = 0.0
        size += np.sqrt(tx * tx + ty * ty + tz * tz)
    else:
        ok, hv, v0, v1, v2, _x1, _x2 = fast_solve(cx, cy, cz, r, d0, d1, d2, 0.0, sx, sy, sz)
        slack = GAP_TOL
        # an uncertified fast solve below the target has already ruled this body out (min G <= hv):
        # the exhaustive solve is only worth its cost where it could certify
        if not ok and hv >= target:
            hv, v0, v1, v2, _x1, _x2 = exhaustive_solve(cx, cy, cz, r, d0, d1, d2, 0.0, sx, sy, sz)
            slack = 0.0
    # | |L'^T v| - |L_G^T v| | <= |A' - A| / (|L'^T v| + |L_G^T v|) for the computed decomposition L'
    # and 16 ulps of size for the rounding of Q's orthogonality and of the sums
    lower = hv - slack * size - resid / np.sqrt(dmin2) - 16.0 * EPS * size
    g0 = V[0, 0] * v0 + V[0, 1] * v1 + V[0, 2] * v2
    g1 = V[1, 0] * v0 + V[1, 1] * v1 + V[1, 2] * v2
    g2 = V[2, 0] * v0 + V[2, 1] * v1 + V[2, 2] * v2
    return lower, g0, g1, g2


@njit(cache=True, inline="always", error_model="numpy")
def ball_in_folded_body(c, r, L, S, k, u0, u1, u2, twist, xi0, xi1, target, fold, work):
    """Whether an inner body of one ellipsoid tight at ``u`` proves ``min H >= target``: the S-lemma instead
    of the body's exact minimum, for a fraction of its cost.

    The body is that of :func:`inner_bound` with no segment kept exact and no half-space: the ellipsoids
    folded into ``L_G``, each segment off its kink circle at ``u`` folded in too (``fold``) or entering by
    its linear minorant ``sign(s_j . u) s_j . v`` (which keeps the folded ellipsoids' curvature at ``u``:
    folding a linear term into a norm dilutes it), and each segment on its kink circle by
    ``|s . v| >= xi s . v + (1 - |xi|) |s . v|`` with the rest as an extra axis of the ellipsoid,
    ``|L_G^T v| + beta |s . v| >= sqrt(|L_G^T v|^2 + beta^2 (s . v)^2)``, tight at ``u`` (``s . u = 0``), where
    it adds ``H``'s growth across the kink as curvature. So ``G`` is the support function of
    ``E + B(0, r)``, ``E = {c' + P^(1/2) x : |x| <= 1}``, ``P = L_G L_G^T + sum_j beta_j^2 s_j s_j^T``, and
    ``min G >= target`` iff the ball ``B(0, rho)``, ``rho = target - r``, lies in ``E``. For any ``mu > 0``
    with ``B = mu P - I`` positive definite, ``s = 1 - mu rho^2 - mu c'^T B^-1 c' >= 0`` proves it (the
    S-lemma; ``docs/kernels.md``), and ``mu = 1 / (|P^(1/2) u| rho)`` is the multiplier of a ball touching
    ``E`` at ``u``. ``c'^T B^-1 c'`` comes from the Cholesky factor ``R`` of ``B``: the computed value is
    exact for a matrix within ``delta = 32 eps (mu tr(P) + 1)`` of ``B`` (forming ``B``, the factorisation
    and the substitution), which moves it by at most ``delta |B^-1 c'|^2 / (1 - delta / lambda_min)``, with
    ``lambda_min >= 1 / |R^-1|_F^2`` from the computed inverse of the factor. ``rho`` carries the margin of
    :func:`inner_bound` for the rounding of ``Q`` (16 ulps of the body's size).

    Parameters
    ----------
    c, r, L, S, k, u0, u1, u2, twist, xi0, xi1, target
        As in :func:`inner_bound` (``reflect`` False).
    fold : bool
        Fold the segments off their kink circles into ``L_G`` (else their linear minorants).
    work : array, shape (9, 3)

    Returns
    -------
    bool
        True when proven; False is no verdict (the exact minimum may still reach ``target``).
    """
    LG = work[0:3]
    cx, cy, cz = _inner_body(c, L, S, k, u0, u1, u2, twist, False, -1 if fold else LINEAR_SEGMENTS, xi0, xi1,
                             0.0, 0.0, 0.0, work)
    p00 = LG[0, 0] * LG[0, 0] + LG[0, 1] * LG[0, 1] + LG[0, 2] * LG[0, 2]
    p11 = LG[1, 0] * LG[1, 0] + LG[1, 1] * LG[1, 1] + LG[1, 2] * LG[1, 2]
    p22 = LG[2, 0] * LG[2, 0] + LG[2, 1] * LG[2, 1] + LG[2, 2] * LG[2, 2]
    p01 = LG[0, 0] * LG[1, 0] + LG[0, 1] * LG[1, 1] + LG[0, 2] * LG[1, 2]
    p02 = LG[0, 0] * LG[2, 0] + LG[0, 1] * LG[2, 1] + LG[0, 2] * LG[2, 2]
    p12 = LG[1, 0] * LG[2, 0] + LG[1, 1] * LG[2, 1] + LG[1, 2] * LG[2, 2]
    for j in range(k):
        xj = xi0 if j == 0 else xi1
        if not xj == xj:
            continue
        beta = 1.0 - min(1.0, abs(xj))
        a0, a1, a2 = beta * S[j, 0], beta * S[j, 1], beta * S[j, 2]
        p00, p11, p22 = p00 + a0 * a0, p11 + a1 * a1, p22 + a2 * a2
        p01, p02, p12 = p01 + a0 * a1, p02 + a0 * a2, p12 + a1 * a2
    trace = p00 + p11 + p22
    size = r + np.sqrt(cx * cx + cy * cy + cz * cz) + np.sqrt(3.0 * trace)
    rho = target - r + 16.0 * EPS * size
    yy = p00 * u0 * u0 + p11 * u1 * u1 + p22 * u2 * u2 + 2.0 * (p01 * u0 * u1 + p02 * u0 * u2 + p12 * u1 * u2)
    mu = 1.0 / (np.sqrt(yy) * rho)  # any mu > 0 gives a valid test: its rounding does not matter
    if not (rho > 0.0 and mu > 0.0 and mu < np.inf):
        return False
    # B = mu P - I and its Cholesky factor (rows l0., l1., l2.)
    b00 = mu * p00 - 1.0
    b11 = mu * p11 - 1.0
    b22 = mu * p22 - 1.0
    b01 = mu * p01
    b02 = mu * p02
    b12 = mu * p12
    if not b00 > 0.0:
        return False
    l00 = np.sqrt(b00)
    l10, l20 = b01 / l00, b02 / l00
    p11 = b11 - l10 * l10
    if not p11 > 0.0:
        return False
    l11 = np.sqrt(p11)
    l21 = (b12 - l20 * l10) / l11
    p22 = b22 - l20 * l20 - l21 * l21
    if not p22 > 0.0:
        return False
    l22 = np.sqrt(p22)
    # the inverse X of the factor: |R^-1|_F <= |X|_F / (1 - 4 eps |R|_F |X|_F) bounds lambda_min below
    x00, x11, x22 = 1.0 / l00, 1.0 / l11, 1.0 / l22
    x10 = -l10 * x00 / l11
    x21 = -l21 * x11 / l22
    x20 = -(l20 * x00 + l21 * x10) / l22
    xf = np.sqrt(x00 * x00 + x11 * x11 + x22 * x22 + x10 * x10 + x21 * x21 + x20 * x20)
    rf = np.sqrt(l00 * l00 + l10 * l10 + l20 * l20 + l11 * l11 + l21 * l21 + l22 * l22)
    shrink = 1.0 - 4.0 * EPS * rf * xf
    if not shrink > 0.5:
        return False
    inv_f = xf / shrink
    delta = 32.0 * EPS * (mu * trace + 1.0)
    lam_lo = 1.0 / (inv_f * inv_f) - delta
    if not lam_lo > 2.0 * delta:
        return False
    # z = R^-1 c' (forward substitution) gives c'^T B^-1 c' = |z|^2 for the perturbed B; w = X^T z is
    # B^-1 c', whose length sets how far the perturbation can move it
    z0 = cx / l00
    z1 = (cy - l10 * z0) / l11
    z2 = (cz - l20 * z0 - l21 * z1) / l22
    q = z0 * z0 + z1 * z1 + z2 * z2
    w0 = x00 * z0 + x10 * z1 + x20 * z2
    w1 = x11 * z1 + x21 * z2
    w2 = x22 * z2
    wmax = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2) * (1.0 + 4.0 * EPS) + 16.0 * EPS * inv_f * inv_f * rf * np.sqrt(q)
    t1 = mu * rho * rho * (1.0 + 8.0 * EPS)
    t2 = mu * (q * (1.0 + 8.0 * EPS) + delta * wmax * wmax / (1.0 - delta / lam_lo))
    return 1.0 - t1 - t2 - 8.0 * EPS * (1.0 + t1 + t2) >= 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _best_start(c, r, L, S, k):
    """The least ``H`` over the cheap starts (the centre line, the ellipsoids' axes, the kink points):
    returns ``(H, u0, u1, u2)``."""
    best = np.inf
    s0, s1, s2 = 0.0, 0.0, 0.0
    cn = np.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
    if cn > 0.0:
        s0, s1, s2 = -c[0] / cn, -c[1] / cn, -c[2] / cn
        best = _h(c, r, L, S, k, s0, s1, s2)
    for e in range(2):
        for a in range(3):
            v0, v1, v2 = _unit(L[e, 0, a], L[e, 1, a], L[e, 2, a])
            for sg in (-1.0, 1.0):
                hv = _h(c, r, L, S, k, sg * v0, sg * v1, sg * v2)
                if hv < best:
                    best = hv
                    s0, s1, s2 = sg * v0, sg * v1, sg * v2
    if k == 2:
        n0 = S[0, 1] * S[1, 2] - S[0, 2] * S[1, 1]
        n1 = S[0, 2] * S[1, 0] - S[0, 0] * S[1, 2]
        n2 = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        if nn > 0.0:
            for sg in (-1.0, 1.0):
                hv = _h(c, r, L, S, k, sg * n0 / nn, sg * n1 / nn, sg * n2 / nn)
                if hv < best:
                    best = hv
                    s0, s1, s2 = sg * n0 / nn, sg * n1 / nn, sg * n2 / nn
    return best, s0, s1, s2


@njit(cache=True, inline="always", error_model="numpy")
def _direction(g0, g1, g2):
    """``(g != 0, g / |g|)``: where a failed inner body points the walk."""
    gn = np.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    if not gn > 0.0:
        return False, g0, g1, g2
    return True, g0 / gn, g1 / gn, g2 / gn


@njit(cache=True, inline="always", error_model="numpy")
def penetrating_solve(c, r, L, S, k, tol, best, s0, s1, s2, u_out, work):
    """Certified ``min H`` of any two-ellipsoid pair (penetrating, touching or separated), or a refusal.

    The best of the cheap starts (the centre line, the ellipsoids' axes, the kink points) is walked to
    a stationary point ``u`` of ``H`` (:func:`_walk`, exact Newton); it is accepted when the witness
    residual is below ``tol`` and :func:`inner_bound` proves ``min H >= H(u) - tol``. A failed bound
    whose own minimiser is lower restarts the walk there. Otherwise the walk from that minimiser finds
    a second basin's minimum ``v`` (or comes back to ``u``), and :func:`_two_halves` tries one inner body
    per half of the sphere, split between ``u`` and ``v``: a pair whose ``H`` has two basins of nearly
    equal depth needs that, since a body tight at ``u`` cannot also reach up to ``H`` near ``v``. For a
    pair without segments the twist grid of :func:`_twist_grid` at ``u`` comes last, after the two
    halves.

    Parameters
    ----------
    c, r, L, S, k, tol, u_out
        As in :func:`separated_solve`.
    best, s0, s1, s2 : float
        The best start and its value (:func:`_best_start`).
    work : array, shape (12, 3)
        Work space; ``work[2, :k]`` holds the segments' multipliers on return.

    Returns
    -------
    certificate : int
        ``ONE_BODY`` or ``TWO_HALVES`` (which certificate holds), ``REFUSED_STATIONARY`` when neither does
        at the stationary point ``u_out`` (value ``h``), ``REFUSED`` when the walk gave up or its witness
        was off.
    h : float
        ``min H`` (``-distance``) when certified, else the value at ``u_out``.

    On a refusal ``u_out`` holds the last stationary point the walk reached (else the best start): a
    good first candidate for the exhaustive search.
    """
    u_out[0], u_out[1], u_out[2] = s0, s1, s2
    if not best < np.inf:
        return REFUSED, best
    for _ in range(MAX_DEEP_TRIES):
        done, u0, u1, u2, h, witness, xi0, xi1 = stationary_point(c, r, L, S, k, tol, s0, s1, s2, work)
        if not done:
            u_out[0], u_out[1], u_out[2] = s0, s1, s2
            return REFUSED, _h(c, r, L, S, k, s0, s1, s2)
        u_out[0], u_out[1], u_out[2] = u0, u1, u2
        if not witness <= tol or h < -tol:
            return REFUSED, h  # h < 0: the bodies are apart after all, which the separated path certifies
        lower, g0, g1, g2 = _best_inner_bound(c, r, L, S, k, u0, u1, u2, xi0, xi1, h - tol, 0.0, 0.0, 0.0,
                                              work[3:12], np.bool_(False))
        if lower >= h - tol:
            return ONE_BODY, h
        moved, s0, s1, s2 = _direction(g0, g1, g2)
        if not moved:
            return REFUSED_STATIONARY, h
        if _h(c, r, L, S, k, s0, s1, s2) < h - tol:
            continue
        # H is not lower where the inner body is too thin: often a second basin of H is there, and
        # each basin's inner body holds on its own half of the sphere (not where u's half's bodies are
        # saddles at u; without segments the halves also try the twist grid, which may still hold)
        t0, t1 = work[2, 0], work[2, 1]  # u's multipliers, which the witness points read
        done, v0, v1, v2, hv, _witness, yi0, yi1 = stationary_point(c, r, L, S, k, tol, s0, s1, s2, work)
        if done and hv < h - tol:
            s0, s1, s2 = v0, v1, v2
            continue
        halves = done and (k == 0 or not _half_bodies_curve_down(c, L, S, k, u0, u1, u2, xi0, xi1, work[3:12]))
        certified = halves and _two_halves(c, r, L, S, k, u0, u1, u2, xi0, xi1, v0, v1, v2, yi0, yi1, h - tol,
                                           work[3:12])
        work[2, 0], work[2, 1] = t0, t1
        if certified:
            return TWO_HALVES, h
        if k > 0:
            return REFUSED_STATIONARY, h
        # a pair without segments: the twist grid at u last (it seldom certifies, and where H has a second
        # basin of nearly equal depth the two halves mostly do, at less cost than the grid's bodies)
        lower, g0, g1, g2 = _twist_grid(c, r, L, S, k, u0, u1, u2, -1, xi0, xi1, h - tol, 0.0, 0.0, 0.0,
                                        work[3:12], -np.inf, u0, u1, u2)
        if lower >= h - tol:
            return ONE_BODY, h
        moved, s0, s1, s2 = _direction(g0, g1, g2)
        if not (moved and _h(c, r, L, S, k, s0, s1, s2) < h - tol):
            return REFUSED_STATIONARY, h
    return REFUSED, _h(c, r, L, S, k, u_out[0], u_out[1], u_out[2])


@njit(cache=True, error_model="numpy")
def stationary_point(c, r, L, S, k, tol, s0, s1, s2, work):
    """:func:`_walk` (exact Newton) from ``s`` and :func:`_certificate` at its end: returns ``(done, u0,
    u1, u2, H(u), witness, xi0, xi1)``, ``xi_j`` the multiplier of segment ``j`` if it ends on its kink
    circle, else ``nan``; ``work[2, :k]`` holds the clamped multipliers on return."""
    done, u0, u1, u2, ke, sgm = _walk(c, r, L, S, k, tol, s0, s1, s2, np.bool_(True), work)
    if not done:
        return False, u0, u1, u2, np.inf, np.inf, np.nan, np.nan
    # segments on their kink circle at u (the walk's multiplier is not nan there)
    on0 = k >= 1 and work[2, 0] == work[2, 0]
    on1 = k == 2 and (work[2, 0] == work[2, 0] if ke < k else work[2, 1] == work[2, 1])
    h, witness, _xn = _certificate(c, r, L, S, k, ke, sgm, u0, u1, u2, work)
    xi0 = work[2, 0] if on0 else np.nan
    xi1 = work[2, 1] if on1 else np.nan
    return True, u0, u1, u2, h, witness, xi0, xi1


@njit(cache=True, error_model="numpy")
def _two_halves(c, r, L, S, k, u0, u1, u2, xi0, xi1, v0, v1, v2, yi0, yi1, target, work):
    """Whether ``H >= target`` on the whole sphere, from two inner bodies: the one tight at ``u`` on the
    half ``n . w >= 0`` and the one tight at ``v`` on the other, ``n = u - v`` (the bisecting plane of two
    basins' minima; :func:`inner_bound` with a half-space, ``lam`` twice a Lipschitz constant of ``H``)."""
    n0, n1, n2 = u0 - v0, u1 - v1, u2 - v2
    nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if not nn > SAME_BASIN:
        return False
    size = np.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]) + abs(r)
    for e in range(2):
        for m in range(3):
            size += np.sqrt(L[e, 0, m] * L[e, 0, m] + L[e, 1, m] * L[e, 1, m] + L[e, 2, m] * L[e, 2, m])
    for j in range(k):
        size += np.sqrt(S[j, 0] * S[j, 0] + S[j, 1] * S[j, 1] + S[j, 2] * S[j, 2])
    lam = 2.0 * size / nn
    hx, hy, hz = lam * n0, lam * n1, lam * n2
    lower, _g0, _g1, _g2 = _best_inner_bound(c, r, L, S, k, u0, u1, u2, xi0, xi1, target, hx, hy, hz, work,
                                             np.bool_(True))
    if not lower >= target:
        return False
    lower, _g0, _g1, _g2 = _best_inner_bound(c, r, L, S, k, v0, v1, v2, yi0, yi1, target, -hx, -hy, -hz, work,
                                             np.bool_(True))
    return lower >= target


@njit(cache=True, error_model="numpy")
def _aligned_twist(L, u0, u1, u2, reflect, Q):
    """The twist of :func:`inner_bound` that makes the inner body closest to ``M`` to second order at ``u``.

    With ``E = [e1 e2]`` an orthonormal basis of the plane perpendicular to ``b`` (``e2 = b x e1``), the
    Hessian deficit is smallest where ``tr(X^T Y)`` is largest, ``X = L_0 E`` and
    ``Y = L_1 Q^T E = M Rot(-twist)`` with ``M = L_1 Q_0^T E``: a two-dimensional Procrustes problem,
    ``twist = -atan2(C_01 - C_10, C_00 + C_11)`` for ``C = X^T M``. ``Q`` (3, 3) is work space.
    """
    a0, a1, a2, b0, b1, b2 = _touching_axes(L, u0, u1, u2)
    _base_map(a0, a1, a2, b0, b1, b2, reflect, Q)
    e0, e1, e2 = perpendicular_unit(b0, b1, b2)
    f0, f1, f2 = b1 * e2 - b2 * e1, b2 * e0 - b0 * e2, b0 * e1 - b1 * e0
    C00 = C01 = C10 = C11 = 0.0
    for col in range(2):
        v0, v1, v2 = (e0, e1, e2) if col == 0 else (f0, f1, f2)
        # Q_0^T v, then L_1 (Q_0^T v) and L_0 v
        q0 = Q[0, 0] * v0 + Q[1, 0] * v1 + Q[2, 0] * v2
        q1 = Q[0, 1] * v0 + Q[1, 1] * v1 + Q[2, 1] * v2
        q2 = Q[0, 2] * v0 + Q[1, 2] * v1 + Q[2, 2] * v2
        for i in range(3):
            mi = L[1, i, 0] * q0 + L[1, i, 1] * q1 + L[1, i, 2] * q2
            x0i = L[0, i, 0] * e0 + L[0, i, 1] * e1 + L[0, i, 2] * e2
            x1i = L[0, i, 0] * f0 + L[0, i, 1] * f1 + L[0, i, 2] * f2
            if col == 0:
                C00 += x0i * mi
                C10 += x1i * mi
            else:
                C01 += x0i * mi
                C11 += x1i * mi
    return -np.arctan2(C01 - C10, C00 + C11)


@njit(cache=True, inline="always", error_model="numpy")
def _nearest_kink(S, k, u0, u1, u2):
    """The segment whose kink circle is nearest ``u`` (in sine), the one the schedule keeps exact first;
    ``-1`` without segments."""
    if k < 2:
        return k - 1
    n0 = np.sqrt(S[0, 0] * S[0, 0] + S[0, 1] * S[0, 1] + S[0, 2] * S[0, 2])
    n1 = np.sqrt(S[1, 0] * S[1, 0] + S[1, 1] * S[1, 1] + S[1, 2] * S[1, 2])
    f0 = abs(S[0, 0] * u0 + S[0, 1] * u1 + S[0, 2] * u2) / n0
    f1 = abs(S[1, 0] * u0 + S[1, 1] * u1 + S[1, 2] * u2) / n1
    return 1 if f1 < f0 else 0


@njit(cache=True, error_model="numpy")
def _half_bodies_curve_down(c, L, S, k, u0, u1, u2, xi0, xi1, work):
    """Whether both inner bodies that :func:`_two_halves` tries on the half of ``u`` (the aligned rotation
    and reflection, the segment nearest its kink circle kept) are saddles at ``u`` (:func:`_saddle`; the
    half-space term is zero near ``u``, so it does not change that). Then that half fails, as measured
    for every such body, and for a pair with segments (whose halves try no twist grid) both halves are
    not worth their cost."""
    keep = _nearest_kink(S, k, u0, u1, u2)
    for reflect in (False, True):
        twist = _aligned_twist(L, u0, u1, u2, reflect, work[0:3])
        cx, cy, cz = _inner_body(c, L, S, k, u0, u1, u2, twist, reflect, keep, xi0, xi1, 0.0, 0.0, 0.0, work)
        if not _saddle(cx, cy, cz, work[0:3], S, k, keep, xi0, xi1, 0.0, 0.0, 0.0, u0, u1, u2):
            return False
    return True


@njit(cache=True, error_model="numpy")
def _best_inner_bound(c, r, L, S, k, u0, u1, u2, xi0, xi1, target, hx, hy, hz, work, grid):
    """The largest :func:`inner_bound` over the schedule, stopping as soon as one reaches ``target``: without
    a half-space, first the S-lemma tests of :func:`ball_in_folded_body` (the segments folded, then by
    their linear minorants); then the aligned rotation of :func:`_aligned_twist`, then the aligned
    reflection, each with the segment nearest its kink circle kept exact and, with two segments, then
    the other and then both (cheapest and most often certifying first); for a pair without segments,
    then a grid of twists and a golden-section refinement of its best (:func:`_twist_grid`) if ``grid``.
    With a half-space ``h`` (see :func:`inner_bound`), only the segment nearest its kink circle is kept,
    beside the half-space term.

    A failed body whose own minimiser ``g`` has ``H(g) < target`` ends the schedule at once: ``min H`` is
    below the target, so no body can reach it (the caller restarts its walk at ``g``).

    Returns ``(lower, g0, g1, g2)``: the bound and the direction of its inner body's minimum."""
    lower = -np.inf
    g0, g1, g2 = u0, u1, u2
    half = hx != 0.0 or hy != 0.0 or hz != 0.0
    first = _nearest_kink(S, k, u0, u1, u2)
    # the twists closest to M to second order (rotation, reflection) do not depend on the kept segment;
    # the reflection's only once the rotation's bounds have failed (they seldom do). With two segments
    # (and no half-space) each is tried with the segment nearest its kink circle kept, then the other,
    # then both: what a minimum where the kink circles cross needs, at the price of the full
    # enumeration (about 3.5x a one-segment body), and the other segment alone certifies about 40% of
    # the rows the first one does not
    aligned_rotation = _aligned_twist(L, u0, u1, u2, False, work[0:3])
    if not half and ball_in_folded_body(c, r, L, S, k, u0, u1, u2, aligned_rotation, xi0, xi1, target,
                                        np.bool_(True), work):
        return target, u0, u1, u2
    # the same with the segments' linear minorants: on the benchmark's penetrating pairs it certifies about
    # half of the rows the folded body does not, which would otherwise need the bodies below
    if not half and k > 0 and ball_in_folded_body(c, r, L, S, k, u0, u1, u2, aligned_rotation, xi0, xi1, target,
                                                  np.bool_(False), work):
        return target, u0, u1, u2
    aligned_reflection = np.nan
    kinds = 3 if k == 2 and not half else 1
    for m in range(2 * kinds):
        reflect = m >= kinds
        j = m - kinds if reflect else m
        kept = first if j == 0 else (1 - first if j == 1 else BOTH_SEGMENTS)
        if reflect and aligned_reflection != aligned_reflection:
            aligned_reflection = _aligned_twist(L, u0, u1, u2, True, work[0:3])
        twist = aligned_reflection if reflect else aligned_rotation
        lo, q0, q1, q2 = inner_bound(c, r, L, S, k, u0, u1, u2, twist, reflect, kept,
                                     xi0, xi1, hx, hy, hz, target, np.bool_(m > 0), work)
        if lo > lower:
            lower, g0, g1, g2 = lo, q0, q1, q2
            if lower >= target:
                return lower, g0, g1, g2
        if _h(c, r, L, S, k, q0, q1, q2) < target:
            return lo, q0, q1, q2
    if k == 0 and grid:
        # then a grid of twists and a golden-section refinement of its best (with a segment kept
        # exact the grid's bodies mostly need the exhaustive one-ellipsoid solve, and seldom certify:
        # on deep EC-EC pairs it cost a fifth of the time and certified no row)
        lower, g0, g1, g2 = _twist_grid(c, r, L, S, k, u0, u1, u2, first, xi0, xi1, target, hx, hy, hz, work,
                                        lower, g0, g1, g2)
    return lower, g0, g1, g2


@njit(cache=True, error_model="numpy")
def _twist_grid(c, r, L, S, k, u0, u1, u2, keep, xi0, xi1, target, hx, hy, hz, work, lower, g0, g1, g2):
    """The grid of :func:`_best_inner_bound`: ``TWISTS`` twists of both families, then golden-section
    steps between the best one's neighbours; returns the best ``(lower, g0, g1, g2)`` so far (stopping at
    ``target``, or at a grid body whose minimiser is below it, which it returns). Every body is solved,
    saddles too (:func:`_saddle`): the refinement needs their values to find the best twist."""
    step = 2.0 * np.pi / TWISTS
    top = -np.inf
    top_twist = 0.0
    top_reflect = True
    for t in range(TWISTS):
        for reflect in (True, False):
            lo, q0, q1, q2 = inner_bound(c, r, L, S, k, u0, u1, u2, t * step, reflect, keep,
                                         xi0, xi1, hx, hy, hz, target, np.bool_(False), work)
            if lo > top:
                top, top_twist, top_reflect = lo, t * step, reflect
            if lo > lower:
                lower, g0, g1, g2 = lo, q0, q1, q2
                if lower >= target:
                    return lower, g0, g1, g2
            if _h(c, r, L, S, k, q0, q1, q2) < target:
                return lo, q0, q1, q2
    # golden-section refinement of the best twist between its neighbours on the grid
    lo_t, hi_t = top_twist - step, top_twist + step
    x1 = hi_t - GOLDEN * (hi_t - lo_t)
    x2 = lo_t + GOLDEN * (hi_t - lo_t)
    f1, p0, p1, p2 = inner_bound(c, r, L, S, k, u0, u1, u2, x1, top_reflect, keep,
                                 xi0, xi1, hx, hy, hz, target, np.bool_(False), work)
    f2, r0, r1, r2 = inner_bound(c, r, L, S, k, u0, u1, u2, x2, top_reflect, keep,
                                 xi0, xi1, hx, hy, hz, target, np.bool_(False), work)
    for _ in range(TWIST_REFINE):
        if f1 > lower:
            lower, g0, g1, g2 = f1, p0, p1, p2
        if f2 > lower:
            lower, g0, g1, g2 = f2, r0, r1, r2
        if lower >= target:
            return lower, g0, g1, g2
        if f1 >= f2:
            hi_t, x2, f2, r0, r1, r2 = x2, x1, f1, p0, p1, p2
            x1 = hi_t - GOLDEN * (hi_t - lo_t)
            f1, p0, p1, p2 = inner_bound(c, r, L, S, k, u0, u1, u2, x1, top_reflect, keep,
                                         xi0, xi1, hx, hy, hz, target, np.bool_(False), work)
        else:
            lo_t, x1, f1, p0, p1, p2 = x1, x2, f2, r0, r1, r2
            x2 = lo_t + GOLDEN * (hi_t - lo_t)
            f2, r0, r1, r2 = inner_bound(c, r, L, S, k, u0, u1, u2, x2, top_reflect, keep,
                                         xi0, xi1, hx, hy, hz, target, np.bool_(False), work)
    return lower, g0, g1, g2


@njit(cache=True, error_model="numpy")
def certified_solve(c, r, L, S, k, tol, u_out, work):
    """``min H`` by the certified path the cheap starts point to: which one certified, and the value.

    A start with ``H(u) <= 0`` (the centre line, an axis, a kink point) proves that the bodies do not
    penetrate (``min H <= H(u)``): the separated path first, the penetrating one for a touching pair it
    refuses. Otherwise (always when they penetrate, and for a few separated pairs) the penetrating path
    first, from the best start, then the separated one, unless the penetrating path refused at a
    stationary point with ``H > 0``.

    Parameters
    ----------
    c, r, L, S, k, tol, u_out
        As in :func:`separated_solve`.
    work : array, shape (12, 3)

    Returns
    -------
    path : int
        1 the separated path, 2 the penetrating path (one inner body), 3 the penetrating path with two
        inner bodies, one per half of the sphere; 0 neither (the caller runs the exhaustive search).
    h : float
        ``min H`` when certified; else ``u_out`` holds the penetrating path's last direction and ``h`` its
        value (a start for the exhaustive search).
    """
    # the centre line alone settles most pairs: the other starts only when it does not
    cn = np.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
    deep = not (cn > 0.0 and _h(c, r, L, S, k, -c[0] / cn, -c[1] / cn, -c[2] / cn) <= 0.0)
    if deep:
        start, s0, s1, s2 = _best_start(c, r, L, S, k)
        deep = start > 0.0
    if not deep:
        ok, h, _gap = separated_solve(c, r, L, S, k, tol, u_out, work)
        if ok:
            return 1, h
        start, s0, s1, s2 = _best_start(c, r, L, S, k)
    certificate, h = penetrating_solve(c, r, L, S, k, tol, start, s0, s1, s2, u_out, work)
    if certificate == ONE_BODY or certificate == TWO_HALVES:
        return 2 if certificate == ONE_BODY else 3, h
    # a refusal at a stationary point with H > 0: the bodies penetrate unless a basin of H that no inner
    # body pointed the walk to is below 0, so the separated path (about 8 us on such rows) is not tried
    if deep and not (certificate == REFUSED_STATIONARY and h > 0.0):
        p0, p1, p2 = u_out[0], u_out[1], u_out[2]
        ok, hs, _gap = separated_solve(c, r, L, S, k, tol, u_out, work)
        if ok:
            return 1, hs
        u_out[0], u_out[1], u_out[2] = p0, p1, p2
    return 0, h


@njit(cache=True, error_model="numpy")
def fast_path_rows(cA, rA, RA, DA, sA, cB, rB, RB, DB, sB, tol, path):
    """Which certified path takes each row of a packed two-ellipsoid batch (for counting fallbacks).

    Parameters
    ----------
    cA, rA, RA, DA, sA, cB, rB, RB, DB, sB : arrays
        As in :func:`separated_rows`.
    tol : float
        Relative tolerance of the certificates.
    path : int array, shape (N,)
        Written per row: the path of :func:`certified_solve` (1 separated, 2 penetrating, 3 penetrating
        with two halves, 0 neither: the exhaustive search).
    """
    L = np.empty((2, 3, 3))
    work = np.empty((WORK_ROWS, 3))
    c = work[0]
    S = work[1:3]
    u = work[DIRECTION_ROW]
    inner = work[4:16]
    for i in range(path.shape[0]):
        r, k, scale = pair_problem(cA, rA, RA, DA, sA, cB, rB, RB, DB, sB, i, c, L, S)
        path[i], _h = certified_solve(c, r, L, S, k, tol * scale, u, inner)
