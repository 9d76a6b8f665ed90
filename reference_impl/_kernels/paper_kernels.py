"""Kernels of the paper-faithful variant (Dube & Tapson, eqs 1-12); see :mod:`reference_impl.paper`.

Scalar code without allocation (no arrays cross a call). The elliptical-capsule kernel has up to
five candidates in the paper's order (turning point in the cylinder, turning points against the two
cap ellipsoids, the two end points) and keeps the first smallest. It solves them in the order of a
cheap lower bound and stops at the first bound above the best so far: a candidate whose bound
``u.q - h_E(u)`` (a lower bound of the signed distance from ``q`` for every unit ``u``, nearly tight
for the normal of the conic's level set through ``q``) already exceeds the best so far cannot win
and is not solved, which leaves the result unchanged.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..tolerance import tol
from .conics import closest2, closest3
from .segments import perpendicular_unit

#: Below this ``n.n / (l_p^2 l_q^2)`` the common normal of eqs (2)-(3) is undefined (parallel axes).
PARALLEL = tol.paper_parallel
#: Below this ``alpha * min(a, b)^2`` the turning point of eq (8) is undefined (limb along the axis).
ALPHA_ZERO = tol.paper_alpha


@njit(cache=True, inline="always", error_model="numpy")
def _foot(px, py, pz, ax, ay, az, bx, by, bz):
    """Foot of the perpendicular from p on the line a-b: ``(t, fx, fy, fz)`` (t in [0, 1] inside)."""
    dx, dy, dz = bx - ax, by - ay, bz - az
    dd = dx * dx + dy * dy + dz * dz
    t = ((px - ax) * dx + (py - ay) * dy + (pz - az) * dz) / dd if dd > 0.0 else 0.0
    return t, ax + t * dx, ay + t * dy, az + t * dz


@njit(cache=True, inline="always", error_model="numpy")
def paper_capsule_pair(p0x, p0y, p0z, p1x, p1y, p1z, rp, q0x, q0y, q0z, q1x, q1y, q1z, rq):
    """Capsule-capsule by eqs (1)-(4) plus the endpoint distances, on scalars.

    Candidates: the common-normal point of eqs (1)-(3) with the point-line distance of eq (4),
    used when both feet fall inside their segments; each end point against the other axis (point to
    line, used when the foot falls inside the other segment); end point to end point. The smallest
    candidate minus both radii.

    Returns ``(distance, nx, ny, nz, pax, pay, paz, pbx, pby, pbz)``.
    """
    best = np.inf
    ax = ay = az = bx = by = bz = 0.0
    dpx, dpy, dpz = p1x - p0x, p1y - p0y, p1z - p0z
    dqx, dqy, dqz = q1x - q0x, q1y - q0y, q1z - q0z
    lp2 = dpx * dpx + dpy * dpy + dpz * dpz
    lq2 = dqx * dqx + dqy * dqy + dqz * dqz
    nx = dpy * dqz - dpz * dqy
    ny = dpz * dqx - dpx * dqz
    nz = dpx * dqy - dpy * dqx
    nn = nx * nx + ny * ny + nz * nz
    if lp2 > 0.0 and lq2 > 0.0 and nn > PARALLEL * lp2 * lq2:
        rx, ry, rz = p0x - q0x, p0y - q0y, p0z - q0z
        wx = ry * dqz - rz * dqy
        wy = rz * dqx - rx * dqz
        wz = rx * dqy - ry * dqx
        mu = (wx * nx + wy * ny + wz * nz) / nn  # eq (2)
        pcx, pcy, pcz = p0x - mu * dpx, p0y - mu * dpy, p0z - mu * dpz  # eq (1)
        tq, fx, fy, fz = _foot(pcx, pcy, pcz, q0x, q0y, q0z, q1x, q1y, q1z)
        if -mu >= 0.0 and -mu <= 1.0 and tq >= 0.0 and tq <= 1.0:
            ux, uy, uz = pcx - q0x, pcy - q0y, pcz - q0z
            vx, vy, vz = pcx - q1x, pcy - q1y, pcz - q1z
            cx = uy * vz - uz * vy
            cy = uz * vx - ux * vz
            cz = ux * vy - uy * vx
            d = np.sqrt(cx * cx + cy * cy + cz * cz) / np.sqrt(lq2)  # eq (4)
            if d < best:
                best = d
                ax, ay, az = pcx, pcy, pcz
                bx, by, bz = fx, fy, fz
    # End points against the other axis: P's ends against Q, then Q's ends against P.
    for which in range(4):
        if which == 0:
            px, py, pz = p0x, p0y, p0z
        elif which == 1:
            px, py, pz = p1x, p1y, p1z
        elif which == 2:
            px, py, pz = q0x, q0y, q0z
        else:
            px, py, pz = q1x, q1y, q1z
        if which < 2:
            t, fx, fy, fz = _foot(px, py, pz, q0x, q0y, q0z, q1x, q1y, q1z)
        else:
            t, fx, fy, fz = _foot(px, py, pz, p0x, p0y, p0z, p1x, p1y, p1z)
        if t >= 0.0 and t <= 1.0:
            d = np.sqrt((px - fx) ** 2 + (py - fy) ** 2 + (pz - fz) ** 2)
            if d < best:
                best = d
                if which < 2:  # an end point of P against Q's axis
                    ax, ay, az = px, py, pz
                    bx, by, bz = fx, fy, fz
                else:  # an end point of Q against P's axis
                    bx, by, bz = px, py, pz
                    ax, ay, az = fx, fy, fz
    for which in range(4):
        ex, ey, ez = (p0x, p0y, p0z) if which < 2 else (p1x, p1y, p1z)
        gx, gy, gz = (q0x, q0y, q0z) if which % 2 == 0 else (q1x, q1y, q1z)
        d = np.sqrt((ex - gx) ** 2 + (ey - gy) ** 2 + (ez - gz) ** 2)
        if d < best:
            best = d
            ax, ay, az = ex, ey, ez
            bx, by, bz = gx, gy, gz
    if best > 1e-300:
        ox, oy, oz = (bx - ax) / best, (by - ay) / best, (bz - az) / best
    else:
        cn = np.sqrt(nx * nx + ny * ny + nz * nz)
        if cn > 0.0:
            ox, oy, oz = nx / cn, ny / cn, nz / cn
        elif lp2 >= lq2:
            ox, oy, oz = perpendicular_unit(dpx, dpy, dpz)
        else:
            ox, oy, oz = perpendicular_unit(dqx, dqy, dqz)
    return (best - rp - rq, ox, oy, oz, ax + rp * ox, ay + rp * oy, az + rp * oz,
            bx - rq * ox, by - rq * oy, bz - rq * oz)


@njit(cache=True, inline="always", error_model="numpy")
def _lower_bound(qx, qy, qz, a0, a1, a2, h, iA2, iB2, iC2):
    """A lower bound of :func:`_surface_candidate` at the local point ``q`` and its direction.

    ``sd(q, E) = max over unit u of (u.q - h_E(u))``, so any ``u`` gives one; the normal of the
    level set of the conic through ``q`` (``u ~ q / e^2``) makes it tight to second order. ``iA2``,
    ``iB2``, ``iC2`` are ``1 / a^2``. Returns ``(bound, u0, u1, u2)``; ``u`` (zero if undefined) also
    starts the point-conic iteration. Written without branches: the blocked batch
    (:mod:`paper_block`) runs it vectorised.
    """
    cyl = (h > 0.0) & (abs(qz) <= h)
    zc = h if qz > 0.0 else -h
    yz = 0.0 if cyl else qz - zc
    ux, uy, uz = qx * iA2, qy * iB2, yz * iC2
    un = np.sqrt(ux * ux + uy * uy + uz * uz)
    ok = un > 0.0
    iun = 1.0 / (un if ok else 1.0)
    bound = (ux * qx + uy * qy + uz * yz - np.sqrt((a0 * ux) ** 2 + (a1 * uy) ** 2 + (a2 * uz) ** 2)) * iun
    degenerate = -min(a0, a1) if cyl else -min(a0, a1, a2)
    return (bound if ok else degenerate), ux * iun, uy * iun, uz * iun


@njit(cache=True, inline="always", error_model="numpy")
def _surface_candidate(qx, qy, qz, a0, a1, a2, h, g0, g1, g2):
    """Signed distance from a local point to the elliptical capsule by the paper's endpoint rules.

    Within the cylinder's z-range: point-ellipse distance in the cross-section (eqs 9-12 for a point).
    Beyond it: point-ellipsoid distance to the cap ellipsoid at z = +-h (for h = 0, the ellipsoid).

    Returns ``(d, kx, ky, kz, nx, ny, nz)``: the distance, the surface point and its outward unit
    normal (local frame).
    """
    if h > 0.0 and abs(qz) <= h:
        d, n0, n1 = closest2(a0, a1, qx, qy, g0, g1)
        return d, qx - d * n0, qy - d * n1, qz, n0, n1, 0.0
    zc = h if qz > 0.0 else -h
    yz = qz - zc
    d, n0, n1, n2 = closest3(a0, a1, a2, qx, qy, yz, g0, g1, g2)
    return d, qx - d * n0, qy - d * n1, yz - d * n2 + zc, n0, n1, n2


@njit(cache=True, inline="always", error_model="numpy")
def paper_ec_pair(Cx, Cy, Cz, R00, R01, R02, R10, R11, R12, R20, R21, R22, a0, a1, a2, h,
                  p0x, p0y, p0z, p1x, p1y, p1z, r):
    """Elliptical capsule (A) against a circular capsule (B) by eqs (5)-(12) and the endpoint rules.

    Returns ``(distance, nx, ny, nz, pax, pay, paz, pbx, pby, pbz)``: ``pa`` on A, ``pb`` on B, the
    normal from A to B.
    """
    # The capsule's end points in the elliptical capsule's frame.
    dx, dy, dz = p0x - Cx, p0y - Cy, p0z - Cz
    l0x = R00 * dx + R10 * dy + R20 * dz
    l0y = R01 * dx + R11 * dy + R21 * dz
    l0z = R02 * dx + R12 * dy + R22 * dz
    dx, dy, dz = p1x - Cx, p1y - Cy, p1z - Cz
    l1x = R00 * dx + R10 * dy + R20 * dz
    l1y = R01 * dx + R11 * dy + R21 * dz
    l1z = R02 * dx + R12 * dy + R22 * dz
    scale = abs(l0x) + abs(l0y) + abs(l0z) + abs(l1x) + abs(l1y) + abs(l1z) + a0 + a1 + a2 + h
    margin = 1e-12 * scale
    inf = np.inf
    # The candidate points in the paper's order: 0 the turning point in the cylinder, 1-2 the turning
    # points against the caps at +h and -h, 3-4 the end points; an invalid one keeps lb = inf.
    c0x = c0y = c0z = c1x = c1y = c1z = c2x = c2y = c2z = 0.0
    lb0 = lb1 = lb2 = inf
    g00 = g01 = g02 = g10 = g11 = g12 = g20 = g21 = g22 = 0.0
    d3x, d3y, d3z = l1x - l0x, l1y - l0y, l1z - l0z
    length = np.sqrt(d3x * d3x + d3y * d3y + d3z * d3z)
    A2 = a0 * a0
    B2 = a1 * a1
    # (reciprocals once: the expressions are the paper's, evaluated with multiplications)
    iA2 = 1.0 / A2
    iB2 = 1.0 / B2
    iC2 = 1.0 / (a2 * a2)
    if length > 0.0:
        il = 1.0 / length
        ux, uy, uz = d3x * il, d3y * il, d3z * il  # eqs (5)-(6): 3-D unit direction, x and y parts
        # Candidate 0: the turning point of eq (8) on the axis projected into the cross-section.
        alpha = ux * ux * iA2 + uy * uy * iB2
        beta = 2.0 * (l0x * ux * iA2 + l0y * uy * iB2)
        if alpha * min(A2, B2) > ALPHA_ZERO:
            lam = -beta / (2.0 * alpha)  # eq (8)
            if lam >= 0.0 and lam <= length:
                k = lam * il
                c0x = l0x + k * d3x
                c0y = l0y + k * d3y
                c0z = l0z + k * d3z
                if abs(c0z) <= h:
                    lb0, g00, g01, g02 = _lower_bound(c0x, c0y, c0z, a0, a1, a2, h, iA2, iB2, iC2)
        # Candidates 1-2: the same construction against each cap ellipsoid ("the equations can be
        # adjusted"), in 3-D; for h = 0 both caps are the ellipsoid itself (one candidate).
        alpha3 = alpha + uz * uz * iC2
        i2a3 = 0.5 / alpha3
        for cap in range(2 if h > 0.0 else 1):
            zc = h if cap == 0 else -h
            beta3 = beta + 2.0 * (l0z - zc) * uz * iC2
            lam = -beta3 * i2a3
            if lam >= 0.0 and lam <= length:
                k = lam * il
                sx = l0x + k * d3x
                sy = l0y + k * d3y
                sz = l0z + k * d3z
                if (zc > 0.0 and sz > h) or (zc < 0.0 and sz < -h) or (h == 0.0):
                    if cap == 0:
                        c1x, c1y, c1z = sx, sy, sz
                        lb1, g10, g11, g12 = _lower_bound(sx, sy, sz, a0, a1, a2, h, iA2, iB2, iC2)
                    else:
                        c2x, c2y, c2z = sx, sy, sz
                        lb2, g20, g21, g22 = _lower_bound(sx, sy, sz, a0, a1, a2, h, iA2, iB2, iC2)
    # Candidates 3-4: the end points (point-ellipse in the z-range, point-ellipsoid on the caps).
    lb3, g30, g31, g32 = _lower_bound(l0x, l0y, l0z, a0, a1, a2, h, iA2, iB2, iC2)
    lb4, g40, g41, g42 = _lower_bound(l1x, l1y, l1z, a0, a1, a2, h, iA2, iB2, iC2)
    if not (length > 0.0):
        lb4 = inf  # a sphere's ends coincide
    # Solve in order of the lower bounds, stop when the next bound exceeds the best; ties go to the
    # earlier candidate in the paper's order, so the result is that of the sequential scan.
    best = inf
    best_k = 5
    kx = ky = kz = nbx = nby = nbz = cbx = cby = cbz = 0.0
    g0 = g1 = g2 = 0.0
    for _ in range(5):
        k = 0
        lbk = lb0
        if lb1 < lbk:
            k, lbk = 1, lb1
        if lb2 < lbk:
            k, lbk = 2, lb2
        if lb3 < lbk:
            k, lbk = 3, lb3
        if lb4 < lbk:
            k, lbk = 4, lb4
        if lbk == inf or lbk - margin > best:
            break
        if k == 0:
            px, py, pz = c0x, c0y, c0z
            lb0 = inf
            g0, g1, g2 = g00, g01, g02
        elif k == 1:
            px, py, pz = c1x, c1y, c1z
            lb1 = inf
            g0, g1, g2 = g10, g11, g12
        elif k == 2:
            px, py, pz = c2x, c2y, c2z
            lb2 = inf
            g0, g1, g2 = g20, g21, g22
        elif k == 3:
            px, py, pz = l0x, l0y, l0z
            lb3 = inf
            g0, g1, g2 = g30, g31, g32
        else:
            px, py, pz = l1x, l1y, l1z
            lb4 = inf
            g0, g1, g2 = g40, g41, g42
        d, qx, qy, qz, n0, n1, n2 = _surface_candidate(px, py, pz, a0, a1, a2, h, g0, g1, g2)  # eqs (9)-(12)
        if d < best or (d == best and k < best_k):
            best = d
            best_k = k
            kx, ky, kz, nbx, nby, nbz, cbx, cby, cbz = qx, qy, qz, n0, n1, n2, px, py, pz
    nx = R00 * nbx + R01 * nby + R02 * nbz
    ny = R10 * nbx + R11 * nby + R12 * nbz
    nz = R20 * nbx + R21 * nby + R22 * nbz
    pax = Cx + R00 * kx + R01 * ky + R02 * kz
    pay = Cy + R10 * kx + R11 * ky + R12 * kz
    paz = Cz + R20 * kx + R21 * ky + R22 * kz
    cwx = Cx + R00 * cbx + R01 * cby + R02 * cbz
    cwy = Cy + R10 * cbx + R11 * cby + R12 * cbz
    cwz = Cz + R20 * cbx + R21 * cby + R22 * cbz
    return best - r, nx, ny, nz, pax, pay, paz, cwx - r * nx, cwy - r * ny, cwz - r * nz


@njit(cache=True, error_model="numpy")
def paper_capsule_capsule(p0, p1, rp, q0, q1, rq, pa, pb, normal):
    """:func:`paper_capsule_pair` on (3,) arrays; writes ``pa``, ``pb``, ``normal``, returns the distance."""
    d, nx, ny, nz, pax, pay, paz, pbx, pby, pbz = paper_capsule_pair(
        p0[0], p0[1], p0[2], p1[0], p1[1], p1[2], rp, q0[0], q0[1], q0[2], q1[0], q1[1], q1[2], rq)
    normal[0], normal[1], normal[2] = nx, ny, nz
    pa[0], pa[1], pa[2] = pax, pay, paz
    pb[0], pb[1], pb[2] = pbx, pby, pbz
    return d


@njit(cache=True, error_model="numpy")
def paper_ec_capsule(center, R, D, h, p0, p1, r, pa, pb, normal):
    """:func:`paper_ec_pair` on arrays; writes ``pa`` (on A), ``pb`` (on B), ``normal``, returns the distance."""
    d, nx, ny, nz, pax, pay, paz, pbx, pby, pbz = paper_ec_pair(
        center[0], center[1], center[2], R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2], R[2, 0], R[2, 1],
        R[2, 2], D[0], D[1], D[2], h, p0[0], p0[1], p0[2], p1[0], p1[1], p1[2], r)
    normal[0], normal[1], normal[2] = nx, ny, nz
    pa[0], pa[1], pa[2] = pax, pay, paz
    pb[0], pb[1], pb[2] = pbx, pby, pbz
    return d


@njit(cache=True, error_model="numpy")
def paper_capsule_batch(a0, a1, ra, b0, b1, rb, dist, pa, pb, normal):
    """:func:`paper_capsule_pair` over N pairs (arrays with leading N)."""
    for i in range(dist.shape[0]):
        d, nx, ny, nz, pax, pay, paz, pbx, pby, pbz = paper_capsule_pair(
            a0[i, 0], a0[i, 1], a0[i, 2], a1[i, 0], a1[i, 1], a1[i, 2], ra[i],
            b0[i, 0], b0[i, 1], b0[i, 2], b1[i, 0], b1[i, 1], b1[i, 2], rb[i])
        dist[i] = d
        normal[i, 0], normal[i, 1], normal[i, 2] = nx, ny, nz
        pa[i, 0], pa[i, 1], pa[i, 2] = pax, pay, paz
        pb[i, 0], pb[i, 1], pb[i, 2] = pbx, pby, pbz


@njit(cache=True, error_model="numpy")
def paper_ec_capsule_rows(center, R, D, h, p0, p1, r, dist, pa, pb, normal):
    """:func:`paper_ec_pair` over N pairs (arrays with leading N), row by row: the reference the
    blocked batch (:func:`paper_block.paper_ec_capsule_batch`) is tested against."""
    for i in range(dist.shape[0]):
        d, nx, ny, nz, pax, pay, paz, pbx, pby, pbz = paper_ec_pair(
            center[i, 0], center[i, 1], center[i, 2], R[i, 0, 0], R[i, 0, 1], R[i, 0, 2], R[i, 1, 0], R[i, 1, 1],
            R[i, 1, 2], R[i, 2, 0], R[i, 2, 1], R[i, 2, 2], D[i, 0], D[i, 1], D[i, 2], h[i],
            p0[i, 0], p0[i, 1], p0[i, 2], p1[i, 0], p1[i, 1], p1[i, 2], r[i])
        dist[i] = d
        normal[i, 0], normal[i, 1], normal[i, 2] = nx, ny, nz
        pa[i, 0], pa[i, 1], pa[i, 2] = pax, pay, paz
        pb[i, 0], pb[i, 1], pb[i, 2] = pbx, pby, pbz
