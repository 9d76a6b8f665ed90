"""The exact one-ellipsoid kernel over a batch, with its point-conic problems solved many at a time.

Every row equals :func:`one_ellipsoid.ec_round_pair` on it, bit for bit. The certified fast path
(:func:`one_ellipsoid.fast_solve`) is an active-set walk whose strata mostly need one point-ellipse
or point-ellipsoid problem each, and the certificate may need one more; a scalar solve is bound by
the latency of its divisions and square roots. Here each row of a block walks with the same steps
(the pieces of :mod:`one_ellipsoid`) until it needs a problem solved, lists it and waits; the list is
solved at once (:mod:`lockstep`), and each row resumes its walk where it stopped. Rows the fast path
does not certify run :func:`one_ellipsoid.exhaustive_solve`, as in the scalar kernel.

The walk's state lives in column scratch between the rounds (``S[column * BLOCK + row]``); the
inputs are read in place (transposed into the scratch they pushed it out of L1, which cost what
the lockstep solve saves). The loop of :func:`_advance` repeats the skeleton of
:func:`one_ellipsoid.fast_solve` because it stops and resumes at each problem; its steps are the
shared pieces.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from . import lockstep
from .one_ellipsoid import (
    MAX_WALK,
    STRATUM_CIRCLE,
    STRATUM_EQUATOR,
    STRATUM_KINK_POINT,
    _circle_frame,
    certificate_point,
    circle_direction,
    circle_problem,
    equator_multipliers,
    equator_point,
    exhaustive_solve,
    h_value,
    kink_point,
    local_pair,
    region_point,
    stratum,
    support_distance,
    walk_code,
    walk_next,
    walk_start,
    world_result,
)

#: Rows per block (at most one listed problem each).
BLOCK = lockstep.CAPACITY

# Row scratch columns: the semi-axes and radius ...
_A0, _A1, _A2, _RAD = 0, 1, 2, 3
# ... the local frame (local_pair) ...
_LCX, _LCY, _LCZ, _SX, _SY, _SZ, _H = 4, 5, 6, 7, 8, 9, 10
_MWX, _MWY, _MWZ, _SWX, _SWY, _SWZ = 11, 12, 13, 14, 15, 16
# ... the walk (fast_solve's variables) ...
_SXY2, _SS, _TOL, _ACT1, _ACT2, _SG1, _SG2 = 17, 18, 19, 20, 21, 22, 23
_GX, _GY, _GZ, _U0, _U1, _U2, _XI1, _XI2 = 24, 25, 26, 27, 28, 29, 30, 31
_SD_REGION, _REGION, _VISITED, _STEPS, _PENDING = 32, 33, 34, 35, 36
_FRAME = 37  # the kink circle's frame b0, b1: 37 .. 42
# ... and the result.
_HV, _X1, _X2, _OK = 43, 44, 45, 46
ROW_COLUMNS = 47

# What a row waits for.
_NOTHING, _POINT, _EQUATOR, _CIRCLE, _REGION_PROBLEM, _CERTIFICATE = 0, 1, 2, 3, 4, 5


@njit(cache=True, inline="always")
def _keep(S, j, act1, act2, sg1, sg2, gx, gy, gz, u0, u1, u2, xi1, xi2, sd_region, region, visited, steps,
          pending):
    """Store row ``j``'s walk."""
    S[_ACT1 * BLOCK + j] = 1.0 if act1 else 0.0
    S[_ACT2 * BLOCK + j] = 1.0 if act2 else 0.0
    S[_SG1 * BLOCK + j], S[_SG2 * BLOCK + j] = sg1, sg2
    S[_GX * BLOCK + j], S[_GY * BLOCK + j], S[_GZ * BLOCK + j] = gx, gy, gz
    S[_U0 * BLOCK + j], S[_U1 * BLOCK + j], S[_U2 * BLOCK + j] = u0, u1, u2
    S[_XI1 * BLOCK + j], S[_XI2 * BLOCK + j] = xi1, xi2
    S[_SD_REGION * BLOCK + j] = sd_region
    S[_REGION * BLOCK + j] = 1.0 if region else 0.0
    S[_VISITED * BLOCK + j] = visited
    S[_STEPS * BLOCK + j] = steps
    S[_PENDING * BLOCK + j] = pending


@njit(cache=True, inline="always")
def _finish(S, j, ok, hv, u0, u1, u2, x1, x2):
    """Row ``j``'s fast-path result."""
    S[_OK * BLOCK + j] = 1.0 if ok else 0.0
    S[_HV * BLOCK + j], S[_X1 * BLOCK + j], S[_X2 * BLOCK + j] = hv, x1, x2
    S[_U0 * BLOCK + j], S[_U1 * BLOCK + j], S[_U2 * BLOCK + j] = u0, u1, u2
    S[_PENDING * BLOCK + j] = _NOTHING


@njit(cache=True, inline="always", error_model="numpy")
def _advance(S, j, Q, c, i):
    """Walk row ``j`` on: take the solution of its problem at list position ``i`` (none if ``i < 0``),
    go on until the next problem (listed at ``c``) or the end of the fast path. Returns the list's
    new length. The steps are those of :func:`one_ellipsoid.fast_solve`."""
    cx, cy, cz = S[_LCX * BLOCK + j], S[_LCY * BLOCK + j], S[_LCZ * BLOCK + j]
    sx, sy, sz, h = S[_SX * BLOCK + j], S[_SY * BLOCK + j], S[_SZ * BLOCK + j], S[_H * BLOCK + j]
    a0, a1, a2, r = S[_A0 * BLOCK + j], S[_A1 * BLOCK + j], S[_A2 * BLOCK + j], S[_RAD * BLOCK + j]
    pending = int(S[_PENDING * BLOCK + j])
    if pending == _POINT:
        _, u0, u1, u2 = lockstep.result(Q, i)
        _finish(S, j, True, h_value(u0, u1, u2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz), u0, u1, u2, 0.0, 0.0)
        return c
    sxy2, ss, tol = S[_SXY2 * BLOCK + j], S[_SS * BLOCK + j], S[_TOL * BLOCK + j]
    if pending == _CERTIFICATE:
        bound = lockstep.result(Q, i)[0]
        hv = S[_HV * BLOCK + j]
        _finish(S, j, hv - r + bound <= tol, hv, S[_U0 * BLOCK + j], S[_U1 * BLOCK + j], S[_U2 * BLOCK + j],
                S[_X1 * BLOCK + j], S[_X2 * BLOCK + j])
        return c
    act1, act2 = S[_ACT1 * BLOCK + j] != 0.0, S[_ACT2 * BLOCK + j] != 0.0
    sg1, sg2 = S[_SG1 * BLOCK + j], S[_SG2 * BLOCK + j]
    gx, gy, gz = S[_GX * BLOCK + j], S[_GY * BLOCK + j], S[_GZ * BLOCK + j]
    u0, u1, u2 = S[_U0 * BLOCK + j], S[_U1 * BLOCK + j], S[_U2 * BLOCK + j]
    xi1, xi2 = S[_XI1 * BLOCK + j], S[_XI2 * BLOCK + j]
    sd_region = S[_SD_REGION * BLOCK + j]
    region = S[_REGION * BLOCK + j] != 0.0
    visited = int(S[_VISITED * BLOCK + j])
    steps = int(S[_STEPS * BLOCK + j])
    F = _FRAME * BLOCK + j
    walking = True
    if pending != _NOTHING:
        # The second half of the step that listed the problem.
        sd, n0, n1, n2 = lockstep.result(Q, i)
        if pending == _EQUATOR:
            wx, wy, wz = equator_point(cx, cy, cz, act2, sg2, sx, sy, sz)
            u0, u1, u2 = n0, n1, 0.0
            xi1, xi2 = equator_multipliers(wz, act2, h, sz, sg2)
        elif pending == _CIRCLE:
            b0x, b0y, b0z = S[F], S[F + BLOCK], S[F + 2 * BLOCK]
            b1x, b1y, b1z = S[F + 3 * BLOCK], S[F + 4 * BLOCK], S[F + 5 * BLOCK]
            wx, wy, wz, _, _, _, _ = circle_problem(cx, cy, cz, sg1, h, gx, gy, gz, b0x, b0y, b0z, b1x, b1y, b1z)
            u0, u1, u2, xi2 = circle_direction(n0, n1, b0x, b0y, b0z, b1x, b1y, b1z, wx, wy, wz, sx, sy, sz, ss,
                                               a0, a1, a2)
            xi1 = sg1
        else:
            sd_region, u0, u1, u2 = sd, n0, n1, n2
            xi1, xi2 = sg1, sg2
            region = True
        gx, gy, gz = u0, u1, u2
        walking, act1, act2, sg1, sg2 = walk_next(u0, u1, u2, xi1, xi2, act1, act2, sg1, sg2, h, sx, sy, sz, ss, sxy2)
    while walking and steps < MAX_WALK:
        steps += 1
        state = walk_code(act1, act2, sg1, sg2)
        if (visited >> state) & 1:
            break
        visited |= 1 << state
        region = False
        where = stratum(act1, act2, sxy2)
        if where == STRATUM_KINK_POINT:
            u0, u1, u2, xi1, xi2 = kink_point(cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz, sxy2)
            gx, gy, gz = u0, u1, u2
            walking, act1, act2, sg1, sg2 = walk_next(u0, u1, u2, xi1, xi2, act1, act2, sg1, sg2, h, sx, sy, sz, ss,
                                                      sxy2)
            continue
        if where == STRATUM_EQUATOR:
            wx, wy, wz = equator_point(cx, cy, cz, act2, sg2, sx, sy, sz)
            lockstep.ellipse_problem(Q, c, a0, a1, -wx, -wy, gx, gy)
            pending = _EQUATOR
        elif where == STRATUM_CIRCLE:
            b0x, b0y, b0z, b1x, b1y, b1z, f0, f1 = _circle_frame(sx, sy, sz, a0, a1, a2)
            S[F], S[F + BLOCK], S[F + 2 * BLOCK] = b0x, b0y, b0z
            S[F + 3 * BLOCK], S[F + 4 * BLOCK], S[F + 5 * BLOCK] = b1x, b1y, b1z
            _, _, _, y0, y1, g0, g1 = circle_problem(cx, cy, cz, sg1, h, gx, gy, gz, b0x, b0y, b0z, b1x, b1y, b1z)
            lockstep.ellipse_problem(Q, c, f0, f1, y0, y1, g0, g1)
            pending = _CIRCLE
        else:
            yx, yy, yz = region_point(cx, cy, cz, sg1, sg2, h, sx, sy, sz)
            lockstep.ellipsoid_problem(Q, c, a0, a1, a2, yx, yy, yz, gx, gy, gz)
            pending = _REGION_PROBLEM
        _keep(S, j, act1, act2, sg1, sg2, gx, gy, gz, u0, u1, u2, xi1, xi2, sd_region, region, visited, steps, pending)
        return c + 1
    if walking:
        # cycled or out of steps: off the KKT point of any stratum (see one_ellipsoid.fast_solve)
        _finish(S, j, False, h_value(u0, u1, u2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz), u0, u1, u2, xi1, xi2)
        return c
    # The certificate.
    hv, x1, x2, yx, yy, yz = certificate_point(u0, u1, u2, xi1, xi2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz)
    if hv < 0.0:
        bound = support_distance(u0, u1, u2, a0, a1, a2, yx, yy, yz)
    elif region and x1 == xi1 and x2 == xi2:
        bound = sd_region
    else:
        lockstep.ellipsoid_problem(Q, c, a0, a1, a2, yx, yy, yz, u0, u1, u2)
        S[_HV * BLOCK + j], S[_X1 * BLOCK + j], S[_X2 * BLOCK + j] = hv, x1, x2
        S[_U0 * BLOCK + j], S[_U1 * BLOCK + j], S[_U2 * BLOCK + j] = u0, u1, u2
        S[_PENDING * BLOCK + j] = _CERTIFICATE
        return c + 1
    _finish(S, j, hv - r + bound <= tol, hv, u0, u1, u2, x1, x2)
    return c


@njit(cache=True, inline="always", error_model="numpy")
def _begin(C, R, D, hh, P0, P1, r, i, S, j, Q, c):
    """Start row ``j`` (input row ``i``): its local frame and the walk up to its first problem
    (listed at ``c``). Returns the list's new length."""
    a0, a1, a2 = D[i, 0], D[i, 1], D[i, 2]
    S[_A0 * BLOCK + j], S[_A1 * BLOCK + j], S[_A2 * BLOCK + j], S[_RAD * BLOCK + j] = a0, a1, a2, r[i]
    cx, cy, cz, sx, sy, sz, h, mwx, mwy, mwz, swx, swy, swz = local_pair(
        C[i, 0], C[i, 1], C[i, 2], R[i, 0, 0], R[i, 0, 1], R[i, 0, 2], R[i, 1, 0], R[i, 1, 1], R[i, 1, 2],
        R[i, 2, 0], R[i, 2, 1], R[i, 2, 2], a0, a1, a2, hh[i], P0[i, 0], P0[i, 1], P0[i, 2], P1[i, 0], P1[i, 1], P1[i, 2])
    S[_LCX * BLOCK + j], S[_LCY * BLOCK + j], S[_LCZ * BLOCK + j] = cx, cy, cz
    S[_SX * BLOCK + j], S[_SY * BLOCK + j], S[_SZ * BLOCK + j], S[_H * BLOCK + j] = sx, sy, sz, h
    S[_MWX * BLOCK + j], S[_MWY * BLOCK + j], S[_MWZ * BLOCK + j] = mwx, mwy, mwz
    S[_SWX * BLOCK + j], S[_SWY * BLOCK + j], S[_SWZ * BLOCK + j] = swx, swy, swz
    rr = r[i]
    if not (h > 0.0) and not ((sx * sx + sy * sy + sz * sz) > 0.0):
        # Point against ellipsoid (fast_solve's first case).
        lockstep.ellipsoid_problem(Q, c, a0, a1, a2, -cx, -cy, -cz, 0.0, 0.0, 0.0)
        S[_PENDING * BLOCK + j] = _POINT
        return c + 1
    sxy2, ss, tol, act1, act2, sg1, sg2, gx, gy, gz = walk_start(cx, cy, cz, rr, a0, a1, a2, h, sx, sy, sz)
    S[_SXY2 * BLOCK + j], S[_SS * BLOCK + j], S[_TOL * BLOCK + j] = sxy2, ss, tol
    _keep(S, j, act1, act2, sg1, sg2, gx, gy, gz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, 0, 0, _NOTHING)
    return _advance(S, j, Q, c, -1)


@njit(cache=True, error_model="numpy")
def _block(C, R, D, h, P0, P1, r, sg, dist, pa, pb, normal, start, S, Q, lrow):
    """Rows ``start .. start + BLOCK`` (fewer at the end) of :func:`ec_round_batch`."""
    m = min(BLOCK, dist.shape[0] - start)
    c = np.intp(0)  # not a literal 0: numba would compile the callees once more, for Literal[int](0)
    for j in range(m):
        before = c
        c = _begin(C, R, D, h, P0, P1, r, start + j, S, j, Q, c)
        if c > before:
            lrow[before] = j
    while c > 0:
        lockstep.solve(Q, c)
        nxt = 0
        for k in range(c):
            j = lrow[k]
            before = nxt
            nxt = _advance(S, j, Q, nxt, k)  # nxt <= k: problem k is read before one is listed at nxt
            if nxt > before:
                lrow[before] = j
        c = nxt
    for j in range(m):
        i = start + j
        a0, a1, a2, rr = D[i, 0], D[i, 1], D[i, 2], r[i]
        hh = S[_H * BLOCK + j]
        if S[_OK * BLOCK + j] != 0.0:
            hv, x1, x2 = S[_HV * BLOCK + j], S[_X1 * BLOCK + j], S[_X2 * BLOCK + j]
            u0, u1, u2 = S[_U0 * BLOCK + j], S[_U1 * BLOCK + j], S[_U2 * BLOCK + j]
        else:
            hv, u0, u1, u2, x1, x2 = exhaustive_solve(
                S[_LCX * BLOCK + j], S[_LCY * BLOCK + j], S[_LCZ * BLOCK + j], rr, a0, a1, a2, hh,
                S[_SX * BLOCK + j], S[_SY * BLOCK + j], S[_SZ * BLOCK + j])
        d, nx, ny, nz, pax, pay, paz, pbx, pby, pbz = world_result(
            C[i, 0], C[i, 1], C[i, 2], R[i, 0, 0], R[i, 0, 1], R[i, 0, 2], R[i, 1, 0], R[i, 1, 1], R[i, 1, 2],
            R[i, 2, 0], R[i, 2, 1], R[i, 2, 2], a0, a1, a2, hh, S[_MWX * BLOCK + j], S[_MWY * BLOCK + j], S[_MWZ * BLOCK + j],
            S[_SWX * BLOCK + j], S[_SWY * BLOCK + j], S[_SWZ * BLOCK + j], rr, hv, u0, u1, u2, x1, x2)
        dist[i] = d
        normal[i, 0], normal[i, 1], normal[i, 2] = sg * nx, sg * ny, sg * nz
        pa[i, 0], pa[i, 1], pa[i, 2] = pax, pay, paz
        pb[i, 0], pb[i, 1], pb[i, 2] = pbx, pby, pbz


@njit(cache=True, error_model="numpy")
def ec_round_batch(C, R, D, h, P0, P1, r, flip, dist, pa, pb, normal):
    """:func:`one_ellipsoid.ec_round_pair` over N rows, in blocks.

    Parameters
    ----------
    C : array, shape (N, 3)
    R : array, shape (N, 3, 3)
    D : array, shape (N, 3)
    h : array, shape (N,)
        The elliptical capsules (an ellipsoid has ``h = 0``): centre, rotation, semi-axes, half-length.
    P0, P1 : array, shape (N, 3)
    r : array, shape (N,)
        The capsules (a sphere has ``P0 = P1``).
    flip : bool
        Negate the written normal (for pairs whose first shape is the capsule).
    dist : array, shape (N,)
    pa, pb, normal : array, shape (N, 3)
        Outputs: distance, the elliptical capsule's witness, the capsule's, the normal.
    """
    sg = -1.0 if flip else 1.0
    S = np.zeros(ROW_COLUMNS * BLOCK)
    Q = lockstep.new_scratch()
    lrow = np.zeros(BLOCK, np.int64)
    for start in range(0, dist.shape[0], BLOCK):
        _block(C, R, D, h, P0, P1, r, sg, dist, pa, pb, normal, start, S, Q, lrow)


@njit(cache=True, parallel=True, error_model="numpy")
def ec_round_batch_parallel(C, R, D, h, P0, P1, r, flip, dist, pa, pb, normal):
    """:func:`ec_round_batch` over all cores (``prange`` over blocks, scratch per block)."""
    sg = -1.0 if flip else 1.0
    n_blocks = (dist.shape[0] + BLOCK - 1) // BLOCK
    for k in prange(n_blocks):
        S = np.zeros(ROW_COLUMNS * BLOCK)
        Q = lockstep.new_scratch()
        lrow = np.zeros(BLOCK, np.int64)
        _block(C, R, D, h, P0, P1, r, sg, dist, pa, pb, normal, k * BLOCK, S, Q, lrow)
