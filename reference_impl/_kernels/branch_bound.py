"""Certified global minimum of the support function ``H`` over the sphere of directions.

``H(u) = c.u + r + sum_i |L_i^T u| + sum_j |s_j . u|`` (see :mod:`support`). With two ellipsoids the
regions of ``H`` have no secular equation and a local search from heuristic starts can end in a
local minimum when the bodies penetrate (``H`` is not convex on the sphere then). This module closes
that gap with a branch and bound over the sphere whose lower bound is tight to second order, so it
needs few cells:

* the sphere is covered by the six faces of a cube (gnomonic projection), each split into square
  cells; a cell lies inside the spherical cap around its centre ``u0`` through its farthest corner
  (caps are geodesically convex and a cell is the geodesic hull of its corners);
* each ellipsoid term has the linear minorant ``|L^T u| >= x0 . u`` with ``x0`` its support point in
  ``u0`` (Cauchy-Schwarz), exact at ``u0``; the segment terms are kept exact. On the cap the bound

      H(u) >= r + min over sign patterns sigma of  min { (w + sum_j sigma_j s_j) . u :
                                                           u in cap, sigma_j s_j . u >= 0 }

  with ``w = c + sum_i x0_i`` is a linear function on a spherical polygon bounded by the cap circle
  and up to two great circles; its minimum is at the unconstrained minimiser, on one boundary curve,
  or at a vertex, all in closed form (:func:`_linear_min_on_cap`);
* a cell is discarded when its bound cannot improve the best value found by more than ``tol``,
  otherwise split in four. The best direction is then within ``tol`` of the global minimum, and the
  caller polishes it with Newton steps in its basin.

Near a strict minimum the bound of a cell of radius ``rho`` is within ``O(rho^2)`` of the value at its
centre, so the surviving cells per level stay few and the depth is ``log2(1 / sqrt(tol))``.
Continuous families of minima (a ring on a body of revolution) are also bounded exactly at their
points, so they are discarded as soon as they are reached; a cell budget stops a pathological case
(the result is then the best value found, reported through the return flag).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .vec import cross3, dot3, norm3

#: Cube-face cells per side at the start (6 * 4 * 4 = 96 cells of angular radius < 0.4 rad).
START_CELLS = 4
#: Cells smaller than this angular radius are not split further (the polish takes over).
MIN_RADIUS = 1e-12
#: Cells examined before the search gives up certifying (a pathological, degenerate pair).
MAX_CELLS = 200_000
#: Slack of the cap and half-space feasibility tests (relative chord, absolute sine).
CHORD_SLACK = 1e-9
PLANE_SLACK = 1e-13


@njit(cache=True, inline="always")
def _in_region(u, u0, chord, S, k, signs):
    d0, d1, d2 = u[0] - u0[0], u[1] - u0[1], u[2] - u0[2]
    if np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) > chord * (1.0 + CHORD_SLACK) + 1e-15:
        return False
    for j in range(k):
        sn = norm3(S[j])
        if signs[j] * dot3(S[j], u) < -PLANE_SLACK * sn:
            return False
    return True


@njit(cache=True)
def _linear_min_on_cap(v, u0, rho, S, k, signs):
    """``min v.u`` over unit ``u`` in the cap of angular radius ``rho`` around ``u0`` and in the
    half-spaces ``signs[j] * S[j].u >= 0`` (``+inf`` if that region is empty).

    Parameters
    ----------
    v, u0 : array, shape (3,)
    rho : float
        Angular radius, ``0 < rho < pi / 2``.
    S : array, shape (2, 3)
        Normals of the half-spaces; the first ``k`` are used.
    signs : array, shape (2,)
    """
    chord = 2.0 * np.sin(0.5 * rho)
    cr = np.cos(rho)
    sr = np.sin(rho)
    best = np.inf
    u = np.empty(3)
    t = np.empty(3)
    nv = norm3(v)
    if nv == 0.0:
        return 0.0
    # 1. the unconstrained minimiser
    for i in range(3):
        u[i] = -v[i] / nv
    if _in_region(u, u0, chord, S, k, signs):
        return -nv
    # 2. the point of the cap circle nearest to -v
    vu = dot3(v, u0)
    for i in range(3):
        t[i] = -v[i] + vu * u0[i]
    tn = norm3(t)
    if tn <= 1e-300:
        # -v is +-u0: every point of the circle has the same value; any tangent will do
        t[0], t[1], t[2] = u0[1] - u0[2], u0[2] - u0[0], u0[0] - u0[1]
        t -= dot3(t, u0) * u0
        tn = norm3(t)
    for i in range(3):
        u[i] = cr * u0[i] + sr * t[i] / tn
    if _in_region(u, u0, chord, S, k, signs):
        best = min(best, dot3(v, u))
    e = np.empty(3)
    f = np.empty(3)
    for j in range(k):
        sn = norm3(S[j])
        sh = S[j] / sn
        # 3. the minimiser on the great circle s_j . u = 0, and its point nearest to u0
        vs = dot3(v, sh)
        for i in range(3):
            t[i] = v[i] - vs * sh[i]
        tn = norm3(t)
        if tn > 0.0:
            for i in range(3):
                u[i] = -t[i] / tn
            if _in_region(u, u0, chord, S, k, signs):
                best = min(best, dot3(v, u))
        us = dot3(u0, sh)
        for i in range(3):
            e[i] = u0[i] - us * sh[i]
        pn = norm3(e)
        if pn <= 0.0:
            continue
        e /= pn
        if _in_region(e, u0, chord, S, k, signs):
            best = min(best, dot3(v, e))
        # 4. the cap circle meets the great circle at angle +-gamma from e (spherical Pythagoras
        # cos(rho) = cos(beta) cos(gamma), written with half angles to keep small cells accurate)
        beta = np.arctan2(abs(us), pn)
        if beta > rho:
            continue
        s2 = np.sin(0.5 * (rho + beta)) * np.sin(0.5 * (rho - beta)) / np.cos(beta)
        gamma = 2.0 * np.arcsin(min(1.0, np.sqrt(max(s2, 0.0))))
        cross3(sh, e, f)
        cg, sg = np.cos(gamma), np.sin(gamma)
        for side in (-1.0, 1.0):
            for i in range(3):
                u[i] = cg * e[i] + side * sg * f[i]
            if _in_region(u, u0, chord, S, k, signs):
                best = min(best, dot3(v, u))
    if k == 2:
        # 5. the two great circles meet at +-(s_0 x s_1)
        cross3(S[0], S[1], t)
        tn = norm3(t)
        if tn > 0.0:
            for side in (-1.0, 1.0):
                for i in range(3):
                    u[i] = side * t[i] / tn
                if _in_region(u, u0, chord, S, k, signs):
                    best = min(best, dot3(v, u))
    return best


@njit(cache=True)
def cell_lower_bound(u0, rho, c, r, L, ne, S, k):
    """Lower bound of ``H`` over the cap of angular radius ``rho`` around the unit ``u0``.

    Parameters
    ----------
    u0 : array, shape (3,)
    rho : float
    c : array, shape (3,)
    r : float
    L : array, shape (2, 3, 3)
        ``L[i] = R_i diag(semi_axes_i)``; the first ``ne`` are used.
    ne : int
    S : array, shape (2, 3)
    k : int

    Returns
    -------
    float
    """
    w = c.copy()
    for e in range(ne):
        y0 = L[e, 0, 0] * u0[0] + L[e, 1, 0] * u0[1] + L[e, 2, 0] * u0[2]
        y1 = L[e, 0, 1] * u0[0] + L[e, 1, 1] * u0[1] + L[e, 2, 1] * u0[2]
        y2 = L[e, 0, 2] * u0[0] + L[e, 1, 2] * u0[1] + L[e, 2, 2] * u0[2]
        ny = np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
        for i in range(3):
            w[i] += (L[e, i, 0] * y0 + L[e, i, 1] * y1 + L[e, i, 2] * y2) / ny
    signs = np.ones(2)
    v = np.empty(3)
    lb = np.inf
    for mask in range(1 << k):
        for i in range(3):
            v[i] = w[i]
        for j in range(k):
            signs[j] = 1.0 if (mask >> j) & 1 == 0 else -1.0
            for i in range(3):
                v[i] += signs[j] * S[j, i]
        lb = min(lb, _linear_min_on_cap(v, u0, rho, S, k, signs))
    if lb == np.inf:
        # every candidate rejected by rounding (not expected): fall back to the crude bound
        lb = -norm3(w)
        for j in range(k):
            lb -= norm3(S[j])
    return r + lb


@njit(cache=True, inline="always")
def _face_point(face, s, t, out):
    axis = face // 2
    out[axis] = 1.0 - 2.0 * (face % 2)
    out[(axis + 1) % 3] = s
    out[(axis + 2) % 3] = t
    n = norm3(out)
    for i in range(3):
        out[i] /= n


@njit(cache=True)
def _cell_cap(face, s0, t0, size, centre):
    """Centre (written to ``centre``) and angular radius of the cap holding a cube-face cell."""
    _face_point(face, s0 + 0.5 * size, t0 + 0.5 * size, centre)
    corner = np.empty(3)
    chord = 0.0
    for cs in (0.0, 1.0):
        for ct in (0.0, 1.0):
            _face_point(face, s0 + cs * size, t0 + ct * size, corner)
            d0, d1, d2 = corner[0] - centre[0], corner[1] - centre[1], corner[2] - centre[2]
            chord = max(chord, np.sqrt(d0 * d0 + d1 * d1 + d2 * d2))
    return 2.0 * np.arcsin(min(1.0, 0.5 * chord)) * (1.0 + 1e-12) + 1e-16


@njit(cache=True)
def _value(u, c, r, L, ne, S, k):
    h = dot3(c, u) + r
    for e in range(ne):
        y0 = L[e, 0, 0] * u[0] + L[e, 1, 0] * u[1] + L[e, 2, 0] * u[2]
        y1 = L[e, 0, 1] * u[0] + L[e, 1, 1] * u[1] + L[e, 2, 1] * u[2]
        y2 = L[e, 0, 2] * u[0] + L[e, 1, 2] * u[1] + L[e, 2, 2] * u[2]
        h += np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    for j in range(k):
        h += abs(dot3(S[j], u))
    return h


@njit(cache=True)
def branch_and_bound(c, r, L, ne, S, k, best, ubest, tol):
    """Lower ``best`` to within ``tol`` of ``min_{|u| = 1} H(u)``; ``ubest`` follows.

    Parameters
    ----------
    c, r, L, ne, S, k
        As in :func:`cell_lower_bound`.
    best : float
        Best value known so far (``H(ubest)``; ``inf`` if none).
    ubest : array, shape (3,)
        Its direction, updated in place.
    tol : float
        Absolute tolerance of the certificate.

    Returns
    -------
    best : float
    certified : bool
        False if the cell budget ran out (the value is then the best found, not proven).
    """
    cap = 6 * START_CELLS * START_CELLS + 4 * 64
    faces = np.empty(cap, dtype=np.int64)
    s0s = np.empty(cap)
    t0s = np.empty(cap)
    sizes = np.empty(cap)
    top = 0
    step = 2.0 / START_CELLS
    for face in range(6):
        for a in range(START_CELLS):
            for b in range(START_CELLS):
                faces[top] = face
                s0s[top] = -1.0 + a * step
                t0s[top] = -1.0 + b * step
                sizes[top] = step
                top += 1
    centre = np.empty(3)
    examined = 0
    certified = True
    while top > 0:
        top -= 1
        face, s0, t0, size = faces[top], s0s[top], t0s[top], sizes[top]
        rho = _cell_cap(face, s0, t0, size, centre)
        h = _value(centre, c, r, L, ne, S, k)
        # A centre must beat the best by more than rounding: the caller's best is usually a polished
        # minimiser, which a centre of equal value (to the last bits) must not replace.
        if h < best - 1e-3 * tol:
            best = h
            for i in range(3):
                ubest[i] = centre[i]
        examined += 1
        if examined > MAX_CELLS:
            certified = False
            break
        if cell_lower_bound(centre, rho, c, r, L, ne, S, k) >= best - tol:
            continue
        if rho < MIN_RADIUS or top + 4 > cap:
            certified = certified and rho < MIN_RADIUS
            continue
        half = 0.5 * size
        for cs in (0.0, 1.0):
            for ct in (0.0, 1.0):
                faces[top] = face
                s0s[top] = s0 + cs * half
                t0s[top] = t0 + ct * half
                sizes[top] = half
                top += 1
    return best, certified
