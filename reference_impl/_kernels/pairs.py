"""Pair dispatch and witness points for the exact kernels.

Every primitive is packed as ``center (+) ellipsoid? (+) segment? (+) ball``:

=================  ======  ===========  =====================  ======
shape              center  ellipsoid    segment half-vector    ball
=================  ======  ===========  =====================  ======
sphere             c       -            0                      r
capsule            (a+b)/2 -            (b-a)/2                r
ellipsoid          c       R, semi-axes 0                      0
elliptical capsule c       R, semi-axes half_length * R[:, 2]  0
=================  ======  ===========  =====================  ======

Pairs without an ellipsoid reduce to segment-segment closest points (:mod:`segments`); the rest go
through the support-function engine (:mod:`support`). Witness points are the support points of A in
``u*`` and of B in ``-u*``; where ``u*`` is perpendicular to a segment (a flat face of the support)
the position along the segment is solved so that ``point_a - point_b`` equals the closest point of
the Minkowski difference, which makes ``|point_b - point_a| = |distance|`` hold exactly.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .segments import capsule_capsule
from .support import minimize_one_ellipsoid, minimize_two_ellipsoids
from .vec import clamp, dot3, norm3

#: A segment counts as perpendicular to the optimal direction below this relative cosine.
FACE_COSINE = 1e-7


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
def pair_signed_distance(cA, rA, eA, RA, DA, sA, cB, rB, eB, RB, DB, sB, pa, pb, normal):
    """Exact signed distance of two packed primitives.

    Parameters
    ----------
    cA, sA : array, shape (3,)
        Centre and segment half-vector (zero for none) of A.
    rA : float
        Ball radius of A (0 for none).
    eA : bool
        Whether A has an ellipsoid part, with rotation ``RA`` (3, 3) and semi-axes ``DA`` (3,).
    cB, rB, eB, RB, DB, sB
        The same for B.
    pa, pb, normal : array, shape (3,)
        Output witness points and normal.

    Returns
    -------
    distance : float
    """
    lenA = norm3(sA)
    lenB = norm3(sB)
    if not eA and not eB:
        return capsule_capsule(cA - sA, cA + sA, rA, cB - sB, cB + sB, rB, pa, pb, normal)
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
    if eA and eB:
        R2 = np.empty((2, 3, 3))
        D2 = np.empty((2, 3))
        R2[0] = RA
        R2[1] = RB
        D2[0] = DA
        D2[1] = DB
        h = minimize_two_ellipsoids(c, r, R2, D2, S, k, u)
    elif eA:
        h = minimize_one_ellipsoid(c, r, RA, DA, S, k, u)
    else:
        h = minimize_one_ellipsoid(c, r, RB, DB, S, k, u)
    # Support points with the segment terms left out where u is perpendicular to the segment.
    neg = -u
    for i in range(3):
        pa[i] = cA[i] + rA * u[i]
        pb[i] = cB[i] - rB * u[i]
    tmp = np.empty(3)
    if eA:
        _ellipsoid_support(cA, RA, DA, u, tmp)
        for i in range(3):
            pa[i] += tmp[i] - cA[i]
    if eB:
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


@njit(cache=True, parallel=False)
def batch_signed_distance(cA, rA, eA, RA, DA, sA, cB, rB, eB, RB, DB, sB, dist, pa, pb, normal):
    """Loop of :func:`pair_signed_distance` over a batch of N pairs (arrays with leading N)."""
    n = cA.shape[0]
    for i in prange(n):
        dist[i] = pair_signed_distance(
            cA[i], rA[i], eA[i], RA[i], DA[i], sA[i], cB[i], rB[i], eB[i], RB[i], DB[i], sB[i], pa[i], pb[i], normal[i]
        )
