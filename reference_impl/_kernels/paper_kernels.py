"""Kernels of the paper-faithful variant (Dube & Tapson, eqs 1-12); see :mod:`reference_impl.paper`."""

from __future__ import annotations

import numpy as np
from numba import njit

from .normal_feet import closest_point
from .segments import any_perpendicular
from .vec import cross3, dot3, norm3

#: Below this ``n.n / (l_p^2 l_q^2)`` the common normal of eqs (2)-(3) is undefined (parallel axes).
PARALLEL = 1e-12
#: Below this ``alpha * min(a, b)^2`` the turning point of eq (8) is undefined (limb along the axis).
ALPHA_ZERO = 1e-12


@njit(cache=True)
def _point_line_foot(p, q0, q1, foot):
    """Foot of the perpendicular from p on the line q0-q1; returns its parameter t (0..1 inside)."""
    d = q1 - q0
    dd = dot3(d, d)
    t = dot3(p - q0, d) / dd if dd > 0.0 else 0.0
    for i in range(3):
        foot[i] = q0[i] + t * d[i]
    return t


@njit(cache=True)
def paper_capsule_capsule(p0, p1, rp, q0, q1, rq, pa, pb, normal):
    """Capsule-capsule by eqs (1)-(4) plus the endpoint distances.

    Candidates: the common-normal point of eqs (1)-(3) with the point-line distance of eq (4),
    used when both feet fall inside their segments; each end point against the other axis (point to
    line, used when the foot falls inside the other segment); end point to end point. The smallest
    candidate minus both radii.
    """
    best = np.inf
    ca = np.empty(3)
    cb = np.empty(3)
    tmp = np.empty(3)
    dp = p1 - p0
    dq = q1 - q0
    lp2 = dot3(dp, dp)
    lq2 = dot3(dq, dq)
    n = np.empty(3)
    cross3(dp, dq, n)
    nn = dot3(n, n)
    if lp2 > 0.0 and lq2 > 0.0 and nn > PARALLEL * lp2 * lq2:
        w = np.empty(3)
        cross3(p0 - q0, dq, w)
        mu = dot3(w, n) / nn  # eq (2)
        pc = p0 - mu * dp  # eq (1)
        tq = _point_line_foot(pc, q0, q1, tmp)
        if -mu >= 0.0 and -mu <= 1.0 and tq >= 0.0 and tq <= 1.0:
            cross3(pc - q0, pc - q1, w)
            d = norm3(w) / np.sqrt(lq2)  # eq (4)
            if d < best:
                best = d
                ca[:] = pc
                cb[:] = tmp
    for which in range(4):
        if which == 0:
            p, a0, a1 = p0, q0, q1
        elif which == 1:
            p, a0, a1 = p1, q0, q1
        elif which == 2:
            p, a0, a1 = q0, p0, p1
        else:
            p, a0, a1 = q1, p0, p1
        t = _point_line_foot(p, a0, a1, tmp)
        if t >= 0.0 and t <= 1.0:
            d = norm3(p - tmp)
            if d < best:
                best = d
                if which < 2:  # an end point of P against Q's axis
                    ca[:] = p
                    cb[:] = tmp
                else:  # an end point of Q against P's axis
                    cb[:] = p
                    ca[:] = tmp
    for pe in (p0, p1):
        for qe in (q0, q1):
            d = norm3(pe - qe)
            if d < best:
                best = d
                ca[:] = pe
                cb[:] = qe
    if best > 1e-300:
        for i in range(3):
            normal[i] = (cb[i] - ca[i]) / best
    else:
        cross3(dp, dq, n)
        if norm3(n) > 0.0:
            for i in range(3):
                normal[i] = n[i] / norm3(n)
        else:
            any_perpendicular(dp if lp2 >= lq2 else dq, normal)
    for i in range(3):
        pa[i] = ca[i] + rp * normal[i]
        pb[i] = cb[i] - rq * normal[i]
    return best - rp - rq


@njit(cache=True)
def _to_local(center, R, p, out):
    for a in range(3):
        out[a] = R[0, a] * (p[0] - center[0]) + R[1, a] * (p[1] - center[1]) + R[2, a] * (p[2] - center[2])


@njit(cache=True)
def _to_world(center, R, q, out):
    for i in range(3):
        out[i] = center[i] + R[i, 0] * q[0] + R[i, 1] * q[1] + R[i, 2] * q[2]


@njit(cache=True)
def _surface_candidate(ql, D, h, k_local, n_local):
    """Signed distance from a local point to the elliptical capsule by the paper's endpoint rules.

    Within the cylinder's z-range: point-ellipse distance in the cross-section (eqs 9-12 for a point).
    Beyond it: point-ellipsoid distance to the cap ellipsoid at z = +-h (for h = 0, the ellipsoid).
    Writes the surface point and its outward normal (local frame).
    """
    if h > 0.0 and abs(ql[2]) <= h:
        e2 = D[:2].copy()
        y2 = ql[:2].copy()
        x2 = np.empty(2)
        d = closest_point(e2, y2, x2)
        k_local[0], k_local[1], k_local[2] = x2[0], x2[1], ql[2]
        n_local[0], n_local[1], n_local[2] = x2[0] / (D[0] * D[0]), x2[1] / (D[1] * D[1]), 0.0
    else:
        zc = h if ql[2] > 0.0 else -h
        y3 = np.array([ql[0], ql[1], ql[2] - zc])
        x3 = np.empty(3)
        d = closest_point(D, y3, x3)
        k_local[0], k_local[1], k_local[2] = x3[0], x3[1], x3[2] + zc
        for a in range(3):
            n_local[a] = x3[a] / (D[a] * D[a])
    nn = norm3(n_local)
    for a in range(3):
        n_local[a] /= nn
    return d


@njit(cache=True)
def paper_ec_capsule(center, R, D, h, p0, p1, r, pa, pb, normal):
    """Elliptical capsule (A) against a circular capsule (B) by eqs (5)-(12) and the endpoint rules.

    Returns the signed distance; ``pa`` on A, ``pb`` on B, ``normal`` from A to B.
    """
    l0 = np.empty(3)
    l1 = np.empty(3)
    _to_local(center, R, p0, l0)
    _to_local(center, R, p1, l1)
    best = np.inf
    kb = np.empty(3)
    nb = np.empty(3)
    cb = np.empty(3)
    k = np.empty(3)
    nl = np.empty(3)
    # Candidate 1: the turning point of eq (8) on the axis projected into the cross-section.
    d3 = l1 - l0
    length = norm3(d3)
    a2 = D[0] * D[0]
    b2 = D[1] * D[1]
    if length > 0.0:
        ux, uy = d3[0] / length, d3[1] / length  # eqs (5)-(6): 3-D unit direction, x and y parts
        alpha = ux * ux / a2 + uy * uy / b2
        beta = 2.0 * (l0[0] * ux / a2 + l0[1] * uy / b2)
        if alpha * min(a2, b2) > ALPHA_ZERO:
            lam = -beta / (2.0 * alpha)  # eq (8)
            if lam >= 0.0 and lam <= length:
                s = l0 + lam * d3 / length
                if abs(s[2]) <= h:
                    d = _surface_candidate(s, D, h, k, nl)  # eqs (9)-(12)
                    if d < best:
                        best = d
                        kb[:] = k
                        nb[:] = nl
                        cb[:] = s
        # Same construction against each cap ellipsoid ("the equations can be adjusted"), in 3-D.
        for zc in (h, -h):
            c3 = D[2] * D[2]
            alpha3 = ux * ux / a2 + uy * uy / b2 + (d3[2] / length) ** 2 / c3
            beta3 = 2.0 * (l0[0] * ux / a2 + l0[1] * uy / b2 + (l0[2] - zc) * (d3[2] / length) / c3)
            lam = -beta3 / (2.0 * alpha3)
            if lam >= 0.0 and lam <= length:
                s = l0 + lam * d3 / length
                if (zc > 0.0 and s[2] > h) or (zc < 0.0 and s[2] < -h) or (h == 0.0):
                    d = _surface_candidate(s, D, h, k, nl)
                    if d < best:
                        best = d
                        kb[:] = k
                        nb[:] = nl
                        cb[:] = s
    # Candidates 2: the end points (point-ellipse in the z-range, point-ellipsoid on the caps).
    for p in (l0, l1):
        d = _surface_candidate(p, D, h, k, nl)
        if d < best:
            best = d
            kb[:] = k
            nb[:] = nl
            cb[:] = p
    kw = np.empty(3)
    cw = np.empty(3)
    _to_world(center, R, kb, kw)
    _to_world(center, R, cb, cw)
    for i in range(3):
        normal[i] = R[i, 0] * nb[0] + R[i, 1] * nb[1] + R[i, 2] * nb[2]
        pa[i] = kw[i]
        pb[i] = cw[i] - r * normal[i]
    return best - r


@njit(cache=True)
def paper_capsule_batch(a0, a1, ra, b0, b1, rb, dist, pa, pb, normal):
    """Loop of :func:`paper_capsule_capsule` over N pairs (arrays with leading N)."""
    for i in range(dist.shape[0]):
        dist[i] = paper_capsule_capsule(a0[i], a1[i], ra[i], b0[i], b1[i], rb[i], pa[i], pb[i], normal[i])


@njit(cache=True)
def paper_ec_capsule_batch(center, R, D, h, p0, p1, r, dist, pa, pb, normal):
    """Loop of :func:`paper_ec_capsule` over N pairs (arrays with leading N)."""
    for i in range(dist.shape[0]):
        dist[i] = paper_ec_capsule(center[i], R[i], D[i], h[i], p0[i], p1[i], r[i], pa[i], pb[i], normal[i])
