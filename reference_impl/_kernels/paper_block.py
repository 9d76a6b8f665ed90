"""The paper's elliptical-capsule kernel over a batch, in SIMD-vectorised blocks.

Every row equals :func:`paper_kernels.paper_ec_pair` on it, bit for bit: the same operations in the
same order, evaluated for a block of ``BLOCK`` rows at a time where the scalar kernel evaluates one.
Per block:

1. the rows are transposed into column scratch;
2. one vectorised loop computes the five candidates of :func:`paper_ec_pair` with their lower bounds
   and start normals (its branches written as selects);
3. solve rounds: each row's next candidate in the order of the bounds goes to a list, unless its
   bound exceeds the best so far; the list's point-conic problems are solved together
   (:mod:`lockstep`), and a scalar pass keeps the winner and lists the next candidate.

Flat scratch arrays with constant column offsets keep LLVM's dependence analysis simple enough to
vectorise (as in :func:`segments._capsule_block_common`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import lockstep
from .paper_kernels import ALPHA_ZERO, _lower_bound

#: Rows per block (at most one listed problem each).
BLOCK = lockstep.CAPACITY

# Row scratch columns (each BLOCK long): the inputs ...
_CX, _CY, _CZ = 0, 1, 2
_R00, _R01, _R02, _R10, _R11, _R12, _R20, _R21, _R22 = 3, 4, 5, 6, 7, 8, 9, 10, 11
_A0, _A1, _A2, _H = 12, 13, 14, 15
_P0X, _P0Y, _P0Z, _P1X, _P1Y, _P1Z, _RAD = 16, 17, 18, 19, 20, 21, 22
# ... candidate k's local point, bound and start normal at _CAND + 7 k + (0 .. 6) ...
_CAND = 23
_MARGIN = 58
# ... and the winner so far.
_BEST, _BEST_K = 59, 60
_KX, _KY, _KZ, _NBX, _NBY, _NBZ, _CBX, _CBY, _CBZ = 61, 62, 63, 64, 65, 66, 67, 68, 69
ROW_COLUMNS = 70



@njit(cache=True, error_model="numpy")
def _candidates(S):
    """The five candidates of :func:`paper_ec_pair` for every row of the block (vectorised)."""
    inf = np.inf
    for j in range(BLOCK):
        Cx, Cy, Cz = S[_CX * BLOCK + j], S[_CY * BLOCK + j], S[_CZ * BLOCK + j]
        R00, R01, R02 = S[_R00 * BLOCK + j], S[_R01 * BLOCK + j], S[_R02 * BLOCK + j]
        R10, R11, R12 = S[_R10 * BLOCK + j], S[_R11 * BLOCK + j], S[_R12 * BLOCK + j]
        R20, R21, R22 = S[_R20 * BLOCK + j], S[_R21 * BLOCK + j], S[_R22 * BLOCK + j]
        a0, a1, a2, h = S[_A0 * BLOCK + j], S[_A1 * BLOCK + j], S[_A2 * BLOCK + j], S[_H * BLOCK + j]
        dx, dy, dz = S[_P0X * BLOCK + j] - Cx, S[_P0Y * BLOCK + j] - Cy, S[_P0Z * BLOCK + j] - Cz
        l0x = R00 * dx + R10 * dy + R20 * dz
        l0y = R01 * dx + R11 * dy + R21 * dz
        l0z = R02 * dx + R12 * dy + R22 * dz
        dx, dy, dz = S[_P1X * BLOCK + j] - Cx, S[_P1Y * BLOCK + j] - Cy, S[_P1Z * BLOCK + j] - Cz
        l1x = R00 * dx + R10 * dy + R20 * dz
        l1y = R01 * dx + R11 * dy + R21 * dz
        l1z = R02 * dx + R12 * dy + R22 * dz
        scale = abs(l0x) + abs(l0y) + abs(l0z) + abs(l1x) + abs(l1y) + abs(l1z) + a0 + a1 + a2 + h
        S[_MARGIN * BLOCK + j] = 1e-12 * scale
        d3x, d3y, d3z = l1x - l0x, l1y - l0y, l1z - l0z
        length = np.sqrt(d3x * d3x + d3y * d3y + d3z * d3z)
        has_length = length > 0.0
        A2 = a0 * a0
        B2 = a1 * a1
        il = 1.0 / length
        iA2 = 1.0 / A2
        iB2 = 1.0 / B2
        iC2 = 1.0 / (a2 * a2)
        ux, uy, uz = d3x * il, d3y * il, d3z * il
        # Candidate 0: the turning point of eq (8) in the cylinder.
        alpha = ux * ux * iA2 + uy * uy * iB2
        beta = 2.0 * (l0x * ux * iA2 + l0y * uy * iB2)
        lam = -beta / (2.0 * alpha)
        k = lam * il
        cx, cy, cz = l0x + k * d3x, l0y + k * d3y, l0z + k * d3z
        ok = has_length & (alpha * min(A2, B2) > ALPHA_ZERO) & (lam >= 0.0) & (lam <= length) & (abs(cz) <= h)
        lb, g0, g1, g2 = _lower_bound(cx, cy, cz, a0, a1, a2, h, iA2, iB2, iC2)
        base = _CAND * BLOCK + j
        S[base], S[base + BLOCK], S[base + 2 * BLOCK] = cx, cy, cz
        S[base + 3 * BLOCK] = lb if ok else inf
        S[base + 4 * BLOCK], S[base + 5 * BLOCK], S[base + 6 * BLOCK] = g0, g1, g2
        # Candidates 1-2: the turning points against the caps at +h and -h (one for h = 0).
        alpha3 = alpha + uz * uz * iC2
        i2a3 = 0.5 / alpha3
        for cap in range(2):
            zc = h if cap == 0 else -h
            beta3 = beta + 2.0 * (l0z - zc) * uz * iC2
            lam = -beta3 * i2a3
            k = lam * il
            sx, sy, sz = l0x + k * d3x, l0y + k * d3y, l0z + k * d3z
            beyond = ((zc > 0.0) & (sz > h)) | ((zc < 0.0) & (sz < -h)) | (h == 0.0)
            ok = has_length & ((cap == 0) | (h > 0.0)) & (lam >= 0.0) & (lam <= length) & beyond
            lb, g0, g1, g2 = _lower_bound(sx, sy, sz, a0, a1, a2, h, iA2, iB2, iC2)
            base = (_CAND + 7 * (1 + cap)) * BLOCK + j
            S[base], S[base + BLOCK], S[base + 2 * BLOCK] = sx, sy, sz
            S[base + 3 * BLOCK] = lb if ok else inf
            S[base + 4 * BLOCK], S[base + 5 * BLOCK], S[base + 6 * BLOCK] = g0, g1, g2
        # Candidates 3-4: the end points.
        lb, g0, g1, g2 = _lower_bound(l0x, l0y, l0z, a0, a1, a2, h, iA2, iB2, iC2)
        base = (_CAND + 21) * BLOCK + j
        S[base], S[base + BLOCK], S[base + 2 * BLOCK] = l0x, l0y, l0z
        S[base + 3 * BLOCK] = lb
        S[base + 4 * BLOCK], S[base + 5 * BLOCK], S[base + 6 * BLOCK] = g0, g1, g2
        lb, g0, g1, g2 = _lower_bound(l1x, l1y, l1z, a0, a1, a2, h, iA2, iB2, iC2)
        base = (_CAND + 28) * BLOCK + j
        S[base], S[base + BLOCK], S[base + 2 * BLOCK] = l1x, l1y, l1z
        S[base + 3 * BLOCK] = lb if has_length else inf
        S[base + 4 * BLOCK], S[base + 5 * BLOCK], S[base + 6 * BLOCK] = g0, g1, g2


@njit(cache=True, inline="always", error_model="numpy")
def _push_next(S, j, lrow, lk, c):
    """Put row ``j``'s unsolved candidate of least bound on the list at ``c`` unless the bound
    exceeds the best so far (the stopping rule of :func:`paper_ec_pair`); returns the new length."""
    inf = np.inf
    k = 0
    lbk = S[(_CAND + 3) * BLOCK + j]
    for q in range(1, 5):
        v = S[(_CAND + 7 * q + 3) * BLOCK + j]
        if v < lbk:
            k, lbk = q, v
    if lbk == inf or lbk - S[_MARGIN * BLOCK + j] > S[_BEST * BLOCK + j]:
        return c
    S[(_CAND + 7 * k + 3) * BLOCK + j] = inf
    lrow[c] = j
    lk[c] = k
    return c + 1


@njit(cache=True, inline="always")
def _cylinder(S, j, k, h):
    """Whether candidate ``k`` of row ``j`` lies in the cylinder's z-range (a point-ellipse problem)."""
    z = S[(_CAND + 7 * k + 2) * BLOCK + j]
    return h > 0.0 and abs(z) <= h


@njit(cache=True, error_model="numpy")
def _gather(S, Q, lrow, lk, c):
    """The listed candidates' point-conic problems (local frame, cap centre subtracted)."""
    for i in range(c):
        j, k = lrow[i], lk[i]
        base = (_CAND + 7 * k) * BLOCK + j
        a0, a1, a2, h = S[_A0 * BLOCK + j], S[_A1 * BLOCK + j], S[_A2 * BLOCK + j], S[_H * BLOCK + j]
        x, y, z = S[base], S[base + BLOCK], S[base + 2 * BLOCK]
        g0, g1, g2 = S[base + 4 * BLOCK], S[base + 5 * BLOCK], S[base + 6 * BLOCK]
        if _cylinder(S, j, k, h):
            lockstep.ellipse_problem(Q, i, a0, a1, x, y, g0, g1)
        else:
            lockstep.ellipsoid_problem(Q, i, a0, a1, a2, x, y, z - (h if z > 0.0 else -h), g0, g1, g2)


@njit(cache=True, error_model="numpy")
def _update(S, Q, lrow, lk, c):
    """Keep each solved candidate that beats its row's best; list the rows' next candidates."""
    nxt = 0
    for i in range(c):
        j, k = lrow[i], lk[i]
        base = (_CAND + 7 * k) * BLOCK + j
        px, py, pz = S[base], S[base + BLOCK], S[base + 2 * BLOCK]
        h = S[_H * BLOCK + j]
        d, n0, n1, n2 = lockstep.result(Q, i)
        # the surface point as paper_kernels._surface_candidate forms it
        qx, qy = px - d * n0, py - d * n1
        if _cylinder(S, j, k, h):
            qz = pz
        else:
            zc = h if pz > 0.0 else -h
            qz = (pz - zc) - d * n2 + zc
        best = S[_BEST * BLOCK + j]
        if d < best or (d == best and k < S[_BEST_K * BLOCK + j]):
            S[_BEST * BLOCK + j] = d
            S[_BEST_K * BLOCK + j] = k
            S[_KX * BLOCK + j], S[_KY * BLOCK + j], S[_KZ * BLOCK + j] = qx, qy, qz
            S[_NBX * BLOCK + j], S[_NBY * BLOCK + j], S[_NBZ * BLOCK + j] = n0, n1, n2
            S[_CBX * BLOCK + j], S[_CBY * BLOCK + j], S[_CBZ * BLOCK + j] = px, py, pz
        nxt = _push_next(S, j, lrow, lk, nxt)  # nxt <= i: item i is read already
    return nxt


@njit(cache=True, error_model="numpy")
def _block(center, R, D, h, p0, p1, r, dist, pa, pb, normal, start, S, Q, lrow, lk):
    """Rows ``start .. start + BLOCK`` (fewer at the end) of :func:`paper_ec_capsule_batch`."""
    m = min(BLOCK, dist.shape[0] - start)
    for j in range(m):
        i = start + j
        S[_CX * BLOCK + j], S[_CY * BLOCK + j], S[_CZ * BLOCK + j] = center[i, 0], center[i, 1], center[i, 2]
        for u in range(3):
            for v in range(3):
                S[(_R00 + 3 * u + v) * BLOCK + j] = R[i, u, v]
        S[_A0 * BLOCK + j], S[_A1 * BLOCK + j], S[_A2 * BLOCK + j] = D[i, 0], D[i, 1], D[i, 2]
        S[_H * BLOCK + j] = h[i]
        S[_P0X * BLOCK + j], S[_P0Y * BLOCK + j], S[_P0Z * BLOCK + j] = p0[i, 0], p0[i, 1], p0[i, 2]
        S[_P1X * BLOCK + j], S[_P1Y * BLOCK + j], S[_P1Z * BLOCK + j] = p1[i, 0], p1[i, 1], p1[i, 2]
        S[_RAD * BLOCK + j] = r[i]
    _candidates(S)  # rows m.. of a last short block hold stale values, computed and unused
    c = np.intp(0)  # not a literal 0: numba would compile the callees once more, for Literal[int](0)
    for j in range(m):
        S[_BEST * BLOCK + j] = np.inf
        S[_BEST_K * BLOCK + j] = 5.0
        for col in range(_KX, ROW_COLUMNS):
            S[col * BLOCK + j] = 0.0
        c = _push_next(S, j, lrow, lk, c)
    while c > 0:
        _gather(S, Q, lrow, lk, c)
        lockstep.solve(Q, c)
        c = _update(S, Q, lrow, lk, c)
    for j in range(m):
        i = start + j
        R00, R01, R02 = S[_R00 * BLOCK + j], S[_R01 * BLOCK + j], S[_R02 * BLOCK + j]
        R10, R11, R12 = S[_R10 * BLOCK + j], S[_R11 * BLOCK + j], S[_R12 * BLOCK + j]
        R20, R21, R22 = S[_R20 * BLOCK + j], S[_R21 * BLOCK + j], S[_R22 * BLOCK + j]
        Cx, Cy, Cz = S[_CX * BLOCK + j], S[_CY * BLOCK + j], S[_CZ * BLOCK + j]
        kx, ky, kz = S[_KX * BLOCK + j], S[_KY * BLOCK + j], S[_KZ * BLOCK + j]
        nbx, nby, nbz = S[_NBX * BLOCK + j], S[_NBY * BLOCK + j], S[_NBZ * BLOCK + j]
        cbx, cby, cbz = S[_CBX * BLOCK + j], S[_CBY * BLOCK + j], S[_CBZ * BLOCK + j]
        rad = S[_RAD * BLOCK + j]
        nx = R00 * nbx + R01 * nby + R02 * nbz
        ny = R10 * nbx + R11 * nby + R12 * nbz
        nz = R20 * nbx + R21 * nby + R22 * nbz
        dist[i] = S[_BEST * BLOCK + j] - rad
        normal[i, 0], normal[i, 1], normal[i, 2] = nx, ny, nz
        pa[i, 0] = Cx + R00 * kx + R01 * ky + R02 * kz
        pa[i, 1] = Cy + R10 * kx + R11 * ky + R12 * kz
        pa[i, 2] = Cz + R20 * kx + R21 * ky + R22 * kz
        cwx = Cx + R00 * cbx + R01 * cby + R02 * cbz
        cwy = Cy + R10 * cbx + R11 * cby + R12 * cbz
        cwz = Cz + R20 * cbx + R21 * cby + R22 * cbz
        pb[i, 0], pb[i, 1], pb[i, 2] = cwx - rad * nx, cwy - rad * ny, cwz - rad * nz


@njit(cache=True, error_model="numpy")
def paper_ec_capsule_batch(center, R, D, h, p0, p1, r, dist, pa, pb, normal):
    """:func:`paper_kernels.paper_ec_pair` over N pairs (arrays with leading N), in blocks.

    Parameters
    ----------
    center : array, shape (N, 3)
    R : array, shape (N, 3, 3)
    D : array, shape (N, 3)
        The elliptical capsules (A): centre, rotation (local to world), semi-axes.
    h : array, shape (N,)
        Half-lengths (0 for an ellipsoid).
    p0, p1 : array, shape (N, 3)
    r : array, shape (N,)
        The capsules (B): end points (equal for a sphere) and radii.
    dist : array, shape (N,)
    pa, pb, normal : array, shape (N, 3)
        Outputs: signed distance, witness on A, witness on B, unit normal from A to B.
    """
    S = np.zeros(ROW_COLUMNS * BLOCK)
    Q = lockstep.new_scratch()
    lrow = np.zeros(BLOCK, np.int64)
    lk = np.zeros(BLOCK, np.int64)
    for start in range(0, dist.shape[0], BLOCK):
        _block(center, R, D, h, p0, p1, r, dist, pa, pb, normal, start, S, Q, lrow, lk)
