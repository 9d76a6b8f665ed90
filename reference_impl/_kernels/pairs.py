"""Pair dispatch and witness points for the exact kernels.

Every primitive is packed as ``center (+) ellipsoid? (+) segment? (+) ball`` (sphere: ball;
capsule: segment and ball; ellipsoid: ellipsoid; elliptical capsule: ellipsoid and segment, see
``docs/kernels.md``). Rows without an ellipsoid go to :mod:`segments`, with one to
:mod:`one_ellipsoid`, with two to :mod:`two_ellipsoid` and, if it does not certify, to
:mod:`support`. Witness points are the support points of A in ``u*`` and of B in ``-u*``, a segment
perpendicular to ``u*`` placed so that ``point_b - point_a = distance * normal`` holds exactly.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..tolerance import tol
from .one_ellipsoid import ec_round_pair
from .segments import capsule_pair
from .support import CERTIFICATE_TOL, minimize_two_ellipsoids, search_two_ellipsoids
from .two_ellipsoid import DIRECTION_ROW, WORK_ROWS, separated_row
from .vec import clamp, dot3, norm3

#: A segment counts as perpendicular to the optimal direction below this relative cosine.
FACE_COSINE = tol.kink


@njit(cache=True)
def _ellipsoid_support(center, R, D, u, out):
    """Support point of an ellipsoid in direction ``u``: ``c + R D^2 R^T u / |D R^T u|``."""
    y = np.empty(3)
    for a in range(3):
        y[a] = D[a] * (R[0, a] * u[0] + R[1, a] * u[1] + R[2, a] * u[2])
    ny = norm3(y)
    for i in range(3):
        out[i] = center[i] + (R[i, 0] * D[0] * y[0] + R[i, 1] * D[1] * y[1] + R[i, 2] * D[2] * y[2]) / ny


@njit(cache=True)
def _solve_face(rho, v, nv, t):
    """Least-squares ``rho ~ sum t_j v_j`` with ``t_j`` in [-1, 1] for ``nv`` = 1 or 2 vectors."""
    if nv == 1:
        vv = dot3(v[0], v[0])
        t[0] = clamp(dot3(rho, v[0]) / vv, -1.0, 1.0) if vv > 0.0 else 0.0
        return
    a = dot3(v[0], v[0])
    b = dot3(v[0], v[1])
    d = dot3(v[1], v[1])
    e = dot3(v[0], rho)
    f = dot3(v[1], rho)
    det = a * d - b * b
    best_err = np.inf
    if det > 1e-14 * a * d:
        t0 = (d * e - b * f) / det
        t1 = (a * f - b * e) / det
        if abs(t0) <= 1.0 and abs(t1) <= 1.0:
            t[0], t[1] = t0, t1
            return
    # Box-constrained: the optimum lies on an edge of the square.
    for fix in range(2):
        for sgn in (-1.0, 1.0):
            if fix == 0:
                t0 = sgn
                t1 = clamp((f - b * t0) / d, -1.0, 1.0) if d > 0.0 else 0.0
            else:
                t1 = sgn
                t0 = clamp((e - b * t1) / a, -1.0, 1.0) if a > 0.0 else 0.0
            err = 0.0
            for i in range(3):
                ri = rho[i] - t0 * v[0, i] - t1 * v[1, i]
                err += ri * ri
            if err < best_err:
                best_err = err
                t[0], t[1] = t0, t1


@njit(cache=True)
def two_ellipsoid_pair(cA, rA, RA, DA, sA, cB, rB, RB, DB, sB, pa, pb, normal, fast, start):
    """Exact signed distance of two packed primitives that both have an ellipsoid part
    (:func:`support.minimize_two_ellipsoids`).

    Parameters
    ----------
    cA, sA : array, shape (3,)
        Centre and segment half-vector (zero for none) of A, metres.
    rA : float
        Ball radius of A (0 for none).
    RA, DA : array, shape (3, 3) and (3,)
        Rotation and semi-axes of A's ellipsoid.
    cB, rB, RB, DB, sB
        The same for B.
    pa, pb, normal : array, shape (3,)
        Output witness points and normal.
    fast : bool
        Try the certified fast paths first; else straight to the exhaustive search (for a caller whose
        fast paths have already refused the pair).
    start : array, shape (3,)
        A direction the exhaustive search considers first (where the caller's fast path ended); zero
        for none.

    Returns
    -------
    distance : float
    """
    lenA = norm3(sA)
    lenB = norm3(sB)
    c = cA - cB
    r = rA + rB
    S = np.zeros((2, 3))
    k = 0
    if lenA > 0.0:
        S[k] = sA
        k += 1
    if lenB > 0.0:
        S[k] = -sB
        k += 1
    u = np.empty(3)
    R2 = np.empty((2, 3, 3))
    D2 = np.empty((2, 3))
    R2[0] = RA
    R2[1] = RB
    D2[0] = DA
    D2[1] = DB
    if fast:
        h = minimize_two_ellipsoids(c, r, R2, D2, S, k, u)
    else:
        h = search_two_ellipsoids(c, r, R2, D2, S, k, u, start)
    # Support points with the segment terms left out where u is perpendicular to the segment.
    neg = -u
    for i in range(3):
        pa[i] = cA[i] + rA * u[i]
        pb[i] = cB[i] - rB * u[i]
    tmp = np.empty(3)
    _ellipsoid_support(cA, RA, DA, u, tmp)
    for i in range(3):
        pa[i] += tmp[i] - cA[i]
    _ellipsoid_support(cB, RB, DB, neg, tmp)
    for i in range(3):
        pb[i] += tmp[i] - cB[i]
    V = np.empty((2, 3))
    owner = np.empty(2, dtype=np.int64)
    nv = 0
    if lenA > 0.0:
        cosA = dot3(sA, u) / lenA
        if abs(cosA) > FACE_COSINE:
            sg = 1.0 if cosA > 0.0 else -1.0
            for i in range(3):
                pa[i] += sg * sA[i]
        else:
            V[nv] = sA
            owner[nv] = 0
            nv += 1
    if lenB > 0.0:
        cosB = dot3(sB, neg) / lenB
        if abs(cosB) > FACE_COSINE:
            sg = 1.0 if cosB > 0.0 else -1.0
            for i in range(3):
                pb[i] += sg * sB[i]
        else:
            V[nv] = -sB
            owner[nv] = 1
            nv += 1
    if nv > 0:
        rho = np.empty(3)
        for i in range(3):
            rho[i] = h * u[i] - (pa[i] - pb[i])
        t = np.zeros(2)
        _solve_face(rho, V, nv, t)
        for q in range(nv):
            if owner[q] == 0:
                for i in range(3):
                    pa[i] += t[q] * sA[i]
            else:
                for i in range(3):
                    pb[i] += t[q] * sB[i]
    for i in range(3):
        normal[i] = u[i]
    return -h


@njit(cache=True, inline="always")
def _is_ball(D, i):
    """Whether the ellipsoid of semi-axes ``D[i]`` is a ball (``|L^T u| = rho |u|`` exactly), which the
    kernels of round shapes take exactly and fast."""
    return D[i, 0] == D[i, 1] and D[i, 1] == D[i, 2]


@njit(cache=True, inline="always")
def _ball(e, D, i):
    """``(elliptic, radius)`` of row ``i``'s ellipsoid part: a spherical ellipsoid (:func:`_is_ball`) is a
    ball."""
    if e[i] and _is_ball(D, i):
        return False, D[i, 0]
    return e[i], 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _two_ellipsoid_row(cA, rA, RA, DA, sA, cB, rB, RB, DB, sB, dist, pa, pb, normal, i, L, work):
    """Row ``i`` of a packed batch whose two volumes both have an ellipsoid part: the certified fast
    paths (:func:`two_ellipsoid.separated_row`), else the exhaustive search from where they ended
    (``L``, ``work``: its work space)."""
    if not separated_row(cA, rA, RA, DA, sA, cB, rB, RB, DB, sB, i, CERTIFICATE_TOL, dist, pa, pb, normal, L,
                         work):
        dist[i] = two_ellipsoid_pair(cA[i], rA[i], RA[i], DA[i], sA[i], cB[i], rB[i], RB[i], DB[i], sB[i],
                                     pa[i], pb[i], normal[i], np.bool_(False), work[DIRECTION_ROW])


# Not inlined into the batch loops: inlined there, the two-ellipsoid rows ran 0.3-0.5 us slower
# (a third of a separated pair's time); the call costs the other pair types a few ns.
@njit(cache=True, error_model="numpy")
def _row(cA, rA, eA, RA, DA, sA, cB, rB, eB, RB, DB, sB, dist, pa, pb, normal, i, L, work):
    """Row ``i`` of a packed batch, dispatched to the kernel of its pair type (``L``, shape (2, 3, 3), and
    ``work``, shape (``two_ellipsoid.WORK_ROWS``, 3): work space of the two-ellipsoid rows). A spherical
    ellipsoid counts as a ball: with an elliptical capsule's segment, a capsule."""
    ea, balla = _ball(eA, DA, i)
    eb, ballb = _ball(eB, DB, i)
    if not ea and not eb:
        d, nx, ny, nz, pax, pay, paz, pbx, pby, pbz = capsule_pair(
            cA[i, 0] - sA[i, 0], cA[i, 1] - sA[i, 1], cA[i, 2] - sA[i, 2],
            cA[i, 0] + sA[i, 0], cA[i, 1] + sA[i, 1], cA[i, 2] + sA[i, 2], rA[i] + balla,
            cB[i, 0] - sB[i, 0], cB[i, 1] - sB[i, 1], cB[i, 2] - sB[i, 2],
            cB[i, 0] + sB[i, 0], cB[i, 1] + sB[i, 1], cB[i, 2] + sB[i, 2], rB[i] + ballb)
        sg = 1.0
        ea = True
    elif ea != eb:
        # One ellipsoid: the elliptical capsule's half-length is the length of its half-vector.
        if ea:
            cE, RE, DE, sE, cR, rR, sR = cA, RA, DA, sA, cB, rB[i] + ballb, sB
        else:
            cE, RE, DE, sE, cR, rR, sR = cB, RB, DB, sB, cA, rA[i] + balla, sA
        hh = np.sqrt(sE[i, 0] ** 2 + sE[i, 1] ** 2 + sE[i, 2] ** 2)
        d, nx, ny, nz, pax, pay, paz, pbx, pby, pbz = ec_round_pair(
            cE[i, 0], cE[i, 1], cE[i, 2], RE[i, 0, 0], RE[i, 0, 1], RE[i, 0, 2], RE[i, 1, 0], RE[i, 1, 1],
            RE[i, 1, 2], RE[i, 2, 0], RE[i, 2, 1], RE[i, 2, 2], DE[i, 0], DE[i, 1], DE[i, 2], hh,
            cR[i, 0] - sR[i, 0], cR[i, 1] - sR[i, 1], cR[i, 2] - sR[i, 2],
            cR[i, 0] + sR[i, 0], cR[i, 1] + sR[i, 1], cR[i, 2] + sR[i, 2], rR)
        sg = 1.0 if ea else -1.0
    else:
        _two_ellipsoid_row(cA, rA, RA, DA, sA, cB, rB, RB, DB, sB, dist, pa, pb, normal, i, L, work)
        return
    dist[i] = d
    normal[i, 0], normal[i, 1], normal[i, 2] = sg * nx, sg * ny, sg * nz
    if ea:
        pa[i, 0], pa[i, 1], pa[i, 2] = pax, pay, paz
        pb[i, 0], pb[i, 1], pb[i, 2] = pbx, pby, pbz
    else:
        pb[i, 0], pb[i, 1], pb[i, 2] = pax, pay, paz
        pa[i, 0], pa[i, 1], pa[i, 2] = pbx, pby, pbz


@njit(cache=True, error_model="numpy")
def batch_signed_distance(cA, rA, eA, RA, DA, sA, cB, rB, eB, RB, DB, sB, dist, pa, pb, normal):
    """Exact signed distance over a packed batch of N pairs of any (mixed) types.

    Rows without an ellipsoid go to the segment kernel, rows with one to :mod:`one_ellipsoid`,
    rows with two to the certified fast path of :mod:`two_ellipsoid` (separated pairs) or else to the
    support-function search of :mod:`support`.
    """
    L = np.empty((2, 3, 3))
    work = np.empty((WORK_ROWS, 3))
    for i in range(dist.shape[0]):
        _row(cA, rA, eA, RA, DA, sA, cB, rB, eB, RB, DB, sB, dist, pa, pb, normal, i, L, work)


@njit(cache=True, parallel=True, error_model="numpy")
def batch_signed_distance_parallel(cA, rA, eA, RA, DA, sA, cB, rB, eB, RB, DB, sB, dist, pa, pb, normal):
    """:func:`batch_signed_distance` over all cores (``prange``)."""
    for i in prange(dist.shape[0]):
        _row(cA, rA, eA, RA, DA, sA, cB, rB, eB, RB, DB, sB, dist, pa, pb, normal, i, np.empty((2, 3, 3)),
             np.empty((WORK_ROWS, 3)))


@njit(cache=True, error_model="numpy")
def elliptic_batch(cA, RA, DA, hA, cB, RB, DB, hB, dist, pa, pb, normal):
    """:func:`batch_signed_distance` over pairs of ellipsoids or elliptical capsules given by the shapes'
    own arrays, without packing them first (the public batch call's two-ellipsoid case).

    Parameters
    ----------
    cA, cB : arrays, shape (N, 3)
        Centres.
    RA, RB : arrays, shape (N, 3, 3)
        Rotations (an elliptical capsule's segment lies along ``R[:, :, 2]``).
    DA, DB : arrays, shape (N, 3)
        Semi-axes.
    hA, hB : arrays, shape (N,)
        Half-lengths of the segments (0: an ellipsoid).
    dist, pa, pb, normal : arrays, shape (N,) and (N, 3)
        Written per row.
    """
    L = np.empty((2, 3, 3))
    work = np.empty((WORK_ROWS, 3))
    # one packed row per side, refilled for each pair: the row kernels read the packed layout
    pcA, psA, pcB, psB = np.empty((1, 3)), np.empty((1, 3)), np.empty((1, 3)), np.empty((1, 3))
    pRA, pRB = np.empty((1, 3, 3)), np.empty((1, 3, 3))
    pDA, pDB = np.empty((1, 3)), np.empty((1, 3))
    ball = np.zeros(1)
    elliptic = np.ones(1, dtype=np.bool_)
    d1, pa1, pb1, n1 = np.empty(1), np.empty((1, 3)), np.empty((1, 3)), np.empty((1, 3))
    for i in range(dist.shape[0]):
        for a in range(3):
            pcA[0, a], pcB[0, a] = cA[i, a], cB[i, a]
            pDA[0, a], pDB[0, a] = DA[i, a], DB[i, a]
            for b in range(3):
                pRA[0, a, b], pRB[0, a, b] = RA[i, a, b], RB[i, a, b]
            # as pack(): the half-vector h R[:, 2], exactly zero for an ellipsoid
            psA[0, a] = hA[i] * RA[i, a, 2] if hA[i] != 0.0 else 0.0
            psB[0, a] = hB[i] * RB[i, a, 2] if hB[i] != 0.0 else 0.0
        # straight to the two-ellipsoid row unless a volume is a ball: the dispatch of _row cost 0.08-0.14 us
        # a row, about a tenth of a separated pair
        if _is_ball(pDA, 0) or _is_ball(pDB, 0):
            _row(pcA, ball, elliptic, pRA, pDA, psA, pcB, ball, elliptic, pRB, pDB, psB, d1, pa1, pb1, n1, 0, L, work)
        else:
            _two_ellipsoid_row(pcA, ball, pRA, pDA, psA, pcB, ball, pRB, pDB, psB, d1, pa1, pb1, n1, 0, L, work)
        dist[i] = d1[0]
        for a in range(3):
            pa[i, a], pb[i, a], normal[i, a] = pa1[0, a], pb1[0, a], n1[0, a]


# --------------------------------------------------------------------------------------------
# Mixed pairs of packed volumes by index: all pairs of a posture in one call.
# --------------------------------------------------------------------------------------------

#: Columns of a packed volume row (see :func:`pairs_indexed`).
COL_CENTER = 0
COL_RADIUS = 3
COL_ELLIPSOID = 4
COL_ROTATION = 5
COL_SEMI_AXES = 14
COL_HALF_VECTOR = 17
COL_HALF_LENGTH = 20
N_COLUMNS = 21


@njit(cache=True, inline="always")
def _volume_ball(V, i):
    """:func:`_ball` of packed volume ``i``."""
    a = COL_SEMI_AXES
    if V[i, COL_ELLIPSOID] != 0.0 and V[i, a] == V[i, a + 1] and V[i, a + 1] == V[i, a + 2]:
        return False, V[i, a]
    return V[i, COL_ELLIPSOID] != 0.0, 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _indexed_row(V, i, j):
    """Signed distance of packed volumes ``i`` (A) and ``j`` (B), scalar results
    ``(d, nx, ny, nz, pax, pay, paz, pbx, pby, pbz)``; two-ellipsoid pairs return ``d = nan`` for the
    caller to handle (a spherical ellipsoid counts as a ball, as in :func:`_row`)."""
    ei, balli = _volume_ball(V, i)
    ej, ballj = _volume_ball(V, j)
    if not ei and not ej:
        return capsule_pair(
            V[i, 0] - V[i, 17], V[i, 1] - V[i, 18], V[i, 2] - V[i, 19],
            V[i, 0] + V[i, 17], V[i, 1] + V[i, 18], V[i, 2] + V[i, 19], V[i, 3] + balli,
            V[j, 0] - V[j, 17], V[j, 1] - V[j, 18], V[j, 2] - V[j, 19],
            V[j, 0] + V[j, 17], V[j, 1] + V[j, 18], V[j, 2] + V[j, 19], V[j, 3] + ballj)
    if ei != ej:
        e, o, ball = (i, j, ballj) if ei else (j, i, balli)
        d, nx, ny, nz, pex, pey, pez, pox, poy, poz = ec_round_pair(
            V[e, 0], V[e, 1], V[e, 2], V[e, 5], V[e, 6], V[e, 7], V[e, 8], V[e, 9], V[e, 10], V[e, 11],
            V[e, 12], V[e, 13], V[e, 14], V[e, 15], V[e, 16], V[e, 20],
            V[o, 0] - V[o, 17], V[o, 1] - V[o, 18], V[o, 2] - V[o, 19],
            V[o, 0] + V[o, 17], V[o, 1] + V[o, 18], V[o, 2] + V[o, 19], V[o, 3] + ball)
        if ei:
            return d, nx, ny, nz, pex, pey, pez, pox, poy, poz
        return d, -nx, -ny, -nz, pox, poy, poz, pex, pey, pez
    return np.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@njit(cache=True, error_model="numpy")
def pairs_indexed(V, ia, ib, out):
    """Signed distances of the volume pairs ``(ia[k], ib[k])`` of the packed volumes ``V``.

    Parameters
    ----------
    V : array, shape (n_volumes, N_COLUMNS)
        Per volume: centre (3), ball radius, has-ellipsoid flag (0/1), rotation (9, row-major),
        semi-axes (3), segment half-vector (3), half-length of an elliptical capsule.
    ia, ib : int arrays, shape (P,)
    out : array, shape (P, 10)
        Written per pair with the distance, the normal (A to B), ``point_a`` and ``point_b``.

    Returns
    -------
    int
        -1 on success, else the first ``k`` whose indices are out of range (nothing written there).
    """
    n = V.shape[0]
    no_start = np.zeros(3)
    for k in range(ia.shape[0]):
        i = ia[k]
        j = ib[k]
        if i < 0 or i >= n or j < 0 or j >= n:
            return k
        d, nx, ny, nz, pax, pay, paz, pbx, pby, pbz = _indexed_row(V, i, j)
        if d != d:
            # Two ellipsoids: the support-function search (array interface).
            pa = out[k, 4:7]
            pb = out[k, 7:10]
            nr = out[k, 1:4]
            out[k, 0] = two_ellipsoid_pair(
                V[i, 0:3], V[i, 3], V[i, 5:14].reshape((3, 3)), V[i, 14:17], V[i, 17:20],
                V[j, 0:3], V[j, 3], V[j, 5:14].reshape((3, 3)), V[j, 14:17], V[j, 17:20], pa, pb, nr, np.bool_(True),
                no_start)
            continue
        out[k, 0] = d
        out[k, 1], out[k, 2], out[k, 3] = nx, ny, nz
        out[k, 4], out[k, 5], out[k, 6] = pax, pay, paz
        out[k, 7], out[k, 8], out[k, 9] = pbx, pby, pbz
    return -1
