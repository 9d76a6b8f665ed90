"""Closest points between segments (and points), the exact core of every circular-capsule pair.

A capsule is a segment swept by a ball, so capsule-capsule, sphere-capsule and sphere-sphere signed
distances are ``dist(segment, segment) - r1 - r2`` exactly, penetration included. The segment-segment
closest points follow Ericson, *Real-Time Collision Detection*, section 5.1.9, including its branch
for (near-)parallel segments, where the witness is not unique and any pair of closest points is
returned. Everything here is allocation-free scalar code compiled by numba; the batch loops read
their inputs straight from the caller's arrays (a sphere is passed as a zero-length segment with
both end points at its centre).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..tolerance import tol

#: Below this ``sin^2`` of the angle between the axes the near-parallel formulation is used.
NEAR_PARALLEL = tol.near_parallel


@njit(cache=True, inline="always", error_model="numpy")
def _unit_clamp(x):
    return min(max(x, 0.0), 1.0)


@njit(cache=True, inline="always", error_model="numpy")
def segment_params(d1x, d1y, d1z, d2x, d2y, d2z, rx, ry, rz):
    """Parameters ``(s, t)`` in [0, 1] of the closest points ``p1 + s d1`` and ``p2 + t d2``.

    ``d1 = q1 - p1``, ``d2 = q2 - p2``, ``r = p1 - p2`` (Ericson 5.1.9). Written with selects instead
    of branches (the branches of Ericson's version are data-dependent and mispredict): the
    unconstrained ``s``, ``t`` for that ``s`` clamped, and ``s`` recomputed for the clamped ``t`` when
    ``t`` was clamped; zero-length segments reduce to point-segment or point-point. Axes within
    ``asin(sqrt(NEAR_PARALLEL))`` of parallel go to :func:`_near_parallel_params` instead.
    """
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    tiny = 1e-30 * max(max(a, e), 1e-300)
    a_ok = a > tiny
    e_ok = e > tiny
    inv_a = 1.0 / (a if a_ok else 1.0)
    inv_e = 1.0 / (e if e_ok else 1.0)
    denom = a * e - b * b
    # Parallel (denom ~ 0): any s works; Ericson picks s = 0 and lets t follow.
    skew = denom > 1e-14 * a * e
    s = _unit_clamp((b * f - c * e) / (denom if skew else 1.0))
    s = s if skew else 0.0
    tnom = b * s + f
    t = _unit_clamp(tnom * inv_e)
    s_again = _unit_clamp((b * t - c) * inv_a)
    s = s if (tnom >= 0.0 and tnom <= e) else s_again
    # Zero-length segments: point-segment (or point-point).
    s = s if e_ok else _unit_clamp(-c * inv_a)
    t = t if e_ok else 0.0
    t = t if a_ok else _unit_clamp(f * inv_e)
    s = s if a_ok else 0.0
    if a_ok and e_ok and denom <= NEAR_PARALLEL * a * e:
        return _near_parallel_params(d1x, d1y, d1z, d2x, d2y, d2z, rx, ry, rz, a, e, b, c, f)
    return s, t


@njit(cache=True, error_model="numpy")
def _near_parallel_params(d1x, d1y, d1z, d2x, d2y, d2z, rx, ry, rz, a, e, b, c, f):
    """Closest-point parameters of (nearly) parallel segments, accurate at any angle.

    Ericson's formulas divide by ``a e - b^2 = a e sin^2``, whose rounding error grows like
    eps / sin^2, and his parallel branch (any ``s``) misses the distance by up to length x sin. Here
    the interior critical point uses ``v``, the part of ``d2`` perpendicular to ``d1`` formed as a
    vector and orthogonalised twice, and the part ``r_perp`` of ``r`` perpendicular to ``d1``:
    ``t = r_perp.v / v.v``, ``s = (b t - c) / a``; along the common perpendicular the distance error
    stays ~eps. If that point
    is outside the unit square (or the segments are exactly parallel) the minimum of the convex
    squared distance is on an edge of the square: the least of the four end-point-to-segment
    distances.
    """
    k = b / a
    vx, vy, vz = d2x - k * d1x, d2y - k * d1y, d2z - k * d1z
    # Re-orthogonalise: the rounding left along d1 would be multiplied by r's large part along d1.
    k = (vx * d1x + vy * d1y + vz * d1z) / a
    vx, vy, vz = vx - k * d1x, vy - k * d1y, vz - k * d1z
    vv = vx * vx + vy * vy + vz * vz
    if vv > 0.0:
        k = c / a
        t = ((rx - k * d1x) * vx + (ry - k * d1y) * vy + (rz - k * d1z) * vz) / vv
        s = (b * t - c) / a
        if s >= 0.0 and s <= 1.0 and t >= 0.0 and t <= 1.0:
            return s, t
    best_s = 0.0
    best_t = 0.0
    best = np.inf
    for edge in range(4):
        if edge == 0:
            si, ti = 0.0, _unit_clamp(f / e)
        elif edge == 1:
            si, ti = 1.0, _unit_clamp((f + b) / e)
        elif edge == 2:
            si, ti = _unit_clamp(-c / a), 0.0
        else:
            si, ti = _unit_clamp((b - c) / a), 1.0
        wx = rx + si * d1x - ti * d2x
        wy = ry + si * d1y - ti * d2y
        wz = rz + si * d1z - ti * d2z
        dd = wx * wx + wy * wy + wz * wz
        if dd < best:
            best, best_s, best_t = dd, si, ti
    return best_s, best_t


@njit(cache=True)
def closest_segment_segment(p1, q1, p2, q2, out1, out2):
    """Closest points of segments p1-q1 and p2-q2.

    Parameters
    ----------
    p1, q1, p2, q2 : array, shape (3,)
        End points; zero-length segments are allowed.
    out1, out2 : array, shape (3,)
        Written with the closest point on the first and on the second segment.

    Returns
    -------
    dist : float
        Euclidean distance between the two points.
    """
    s, t = segment_params(q1[0] - p1[0], q1[1] - p1[1], q1[2] - p1[2], q2[0] - p2[0], q2[1] - p2[1],
                          q2[2] - p2[2], p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2])
    for i in range(3):
        out1[i] = p1[i] + s * (q1[i] - p1[i])
        out2[i] = p2[i] + t * (q2[i] - p2[i])
    dx = out2[0] - out1[0]
    dy = out2[1] - out1[1]
    dz = out2[2] - out1[2]
    return np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, inline="always")
def perpendicular_unit(vx, vy, vz):
    """A unit vector perpendicular to ``v`` (``(1, 0, 0)`` if ``v`` is zero)."""
    ax = abs(vx)
    ay = abs(vy)
    az = abs(vz)
    if ax <= ay and ax <= az:
        ox, oy, oz = 0.0, -vz, vy
    elif ay <= az:
        ox, oy, oz = -vz, 0.0, vx
    else:
        ox, oy, oz = -vy, vx, 0.0
    return unit3(ox, oy, oz)


@njit(cache=True, inline="always", error_model="numpy")
def unit3(x, y, z):
    """``v / |v|``, also for components whose squares would underflow (``(1, 0, 0)`` for zero)."""
    m = max(abs(x), abs(y), abs(z))
    if m == 0.0:
        return 1.0, 0.0, 0.0
    if m < 1e-150 or m > 1e150:
        x, y, z = x / m, y / m, z / m  # components in [-1, 1], no under/overflow when squared
    inv = 1.0 / np.sqrt(x * x + y * y + z * z)
    return x * inv, y * inv, z * inv


@njit(cache=True)
def any_perpendicular(v, out):
    """A unit vector perpendicular to ``v`` (any unit vector if ``v`` is zero)."""
    out[0], out[1], out[2] = perpendicular_unit(v[0], v[1], v[2])


#: Closest points nearer than this (relative to the shapes' size) carry no usable direction.
CONTACT_RELATIVE = tol.contact
#: Below this relative distance the direction of the closest points is cleaned (see _contact_normal).
CLEAN_RELATIVE = tol.clean_contact


@njit(cache=True, inline="always", error_model="numpy")
def _unit_if_vanishing(x, y, z, squared_length):
    """``(v / |v|, 1)`` for a nonzero ``v`` shorter than ``1e-150``, else ``(v, squared_length)`` unchanged."""
    if max(abs(x), abs(y), abs(z)) < 1e-150 and (x != 0.0 or y != 0.0 or z != 0.0):
        x, y, z = unit3(x, y, z)
        return x, y, z, 1.0
    return x, y, z, squared_length


@njit(cache=True, inline="always", error_model="numpy")
def _common_perpendicular(d1x, d1y, d1z, d2x, d2y, d2z, l1, l2, first):
    """Unit vector perpendicular to both axes, made exactly perpendicular to the ``first`` one
    (else the second) by projecting it out of ``d1 x d2``; perpendicular to that axis alone if the
    axes are parallel.

    ``d1 x d2`` has a direction error of ~eps / sin(angle) for nearly parallel axes, but after the
    projection the error lies in the plane perpendicular to that axis, where it tilts the other axis
    (of which only a sin(angle) part sticks out of the plane) by ~eps: accurate at any angle.
    An axis shorter than ``1e-150`` (whose squared length ``l`` may have underflowed) is made unit first:
    its cross product with the other would fall among the subnormals, which carry too few bits for a
    direction.
    """
    d1x, d1y, d1z, l1 = _unit_if_vanishing(d1x, d1y, d1z, l1)
    d2x, d2y, d2z, l2 = _unit_if_vanishing(d2x, d2y, d2z, l2)
    wx = d1y * d2z - d1z * d2y
    wy = d1z * d2x - d1x * d2z
    wz = d1x * d2y - d1y * d2x
    if first:
        ax, ay, az, la = d1x, d1y, d1z, l1
    else:
        ax, ay, az, la = d2x, d2y, d2z, l2
    if la > 0.0:
        k = (wx * ax + wy * ay + wz * az) / la
        wx, wy, wz = wx - k * ax, wy - k * ay, wz - k * az
    if wx != 0.0 or wy != 0.0 or wz != 0.0:
        return unit3(wx, wy, wz)
    if la > 0.0:
        return perpendicular_unit(ax, ay, az)
    if first:
        return perpendicular_unit(d2x, d2y, d2z)
    return perpendicular_unit(d1x, d1y, d1z)


@njit(cache=True, inline="always", error_model="numpy")
def _contact_normal(cx, cy, cz, dist, d1x, d1y, d1z, d2x, d2y, d2z, scale, s, t):
    """Unit normal from the first closest point to the second (``c`` = their difference).

    Beyond ``CLEAN_RELATIVE`` of the size, ``c / |c|``. Nearer, rounding noise in ``c`` matters,
    and ``c`` is exactly perpendicular to an axis whose closest point is interior (``0 < s < 1``):
    with both interior the normal is the common perpendicular of the axes, oriented along ``c``; with
    one interior the noise along that axis is projected out of ``c``. When the axes (nearly) touch,
    ``c`` carries no direction and the separating translation is perpendicular to both axes (exactly
    to the interior one), oriented along ``c`` where ``c`` is not zero.
    """
    if dist > CLEAN_RELATIVE * scale and dist > 1e-150:
        # The common case: the direction of c is accurate to ~eps * scale / dist < 1e-11.
        inv = 1.0 / dist
        return cx * inv, cy * inv, cz * inv
    l1 = d1x * d1x + d1y * d1y + d1z * d1z
    l2 = d2x * d2x + d2y * d2y + d2z * d2z
    s_in = s > 0.0 and s < 1.0 and l1 > 0.0
    t_in = t > 0.0 and t < 1.0 and l2 > 0.0
    first = l1 >= l2
    if s_in and t_in:
        nx, ny, nz = _common_perpendicular(d1x, d1y, d1z, d2x, d2y, d2z, l1, l2, first)
        if nx * cx + ny * cy + nz * cz < 0.0:
            return -nx, -ny, -nz
        return nx, ny, nz
    if t_in:
        a = (cx * d2x + cy * d2y + cz * d2z) / l2
        cx, cy, cz = cx - a * d2x, cy - a * d2y, cz - a * d2z
        dist = np.sqrt(cx * cx + cy * cy + cz * cz)
        first = False
    elif s_in:
        a = (cx * d1x + cy * d1y + cz * d1z) / l1
        cx, cy, cz = cx - a * d1x, cy - a * d1y, cz - a * d1z
        dist = np.sqrt(cx * cx + cy * cy + cz * cz)
        first = True
    if dist > CONTACT_RELATIVE * scale:
        return unit3(cx, cy, cz)
    nx, ny, nz = _common_perpendicular(d1x, d1y, d1z, d2x, d2y, d2z, l1, l2, first)
    if nx * cx + ny * cy + nz * cz < 0.0:
        return -nx, -ny, -nz
    return nx, ny, nz


@njit(cache=True, inline="always", error_model="numpy")
def capsule_pair(p1x, p1y, p1z, q1x, q1y, q1z, r1, p2x, p2y, p2z, q2x, q2y, q2z, r2):
    """Capsule-capsule signed distance on scalars (no arrays cross the call, so no refcounting).

    Returns
    -------
    tuple
        ``(distance, nx, ny, nz, pax, pay, paz, pbx, pby, pbz)``: the unit normal from the first
        capsule to the second and the witness points on each surface.
    """
    d1x, d1y, d1z = q1x - p1x, q1y - p1y, q1z - p1z
    d2x, d2y, d2z = q2x - p2x, q2y - p2y, q2z - p2z
    s, t = segment_params(d1x, d1y, d1z, d2x, d2y, d2z, p1x - p2x, p1y - p2y, p1z - p2z)
    c1x, c1y, c1z = p1x + s * d1x, p1y + s * d1y, p1z + s * d1z
    c2x, c2y, c2z = p2x + t * d2x, p2y + t * d2y, p2z + t * d2z
    cx, cy, cz = c2x - c1x, c2y - c1y, c2z - c1z
    dist = np.sqrt(cx * cx + cy * cy + cz * cz)
    scale = abs(d1x) + abs(d1y) + abs(d1z) + abs(d2x) + abs(d2y) + abs(d2z) + r1 + r2
    nx, ny, nz = _contact_normal(cx, cy, cz, dist, d1x, d1y, d1z, d2x, d2y, d2z, scale, s, t)
    return (dist - r1 - r2, nx, ny, nz, c1x + r1 * nx, c1y + r1 * ny, c1z + r1 * nz,
            c2x - r2 * nx, c2y - r2 * ny, c2z - r2 * nz)


@njit(cache=True)
def capsule_capsule(a1, b1, r1, a2, b2, r2, pa, pb, normal):
    """Signed distance between two capsules (spheres are zero-length capsules).

    Parameters
    ----------
    a1, b1 : array, shape (3,)
        First segment.
    r1 : float
    a2, b2 : array, shape (3,)
        Second segment.
    r2 : float
    pa, pb, normal : array, shape (3,)
        Output witness points and unit normal from the first shape to the second.

    Returns
    -------
    distance : float
    """
    d, nx, ny, nz, pax, pay, paz, pbx, pby, pbz = capsule_pair(
        a1[0], a1[1], a1[2], b1[0], b1[1], b1[2], r1, a2[0], a2[1], a2[2], b2[0], b2[1], b2[2], r2)
    normal[0], normal[1], normal[2] = nx, ny, nz
    pa[0], pa[1], pa[2] = pax, pay, paz
    pb[0], pb[1], pb[2] = pbx, pby, pbz
    return d


#: Rows per block of the batch kernel (its scratch: 14 + 11 columns of this many doubles, in L1).
BLOCK = 256


@njit(cache=True, error_model="numpy")
def _capsule_block_common(inp, out):
    """The common case of :func:`capsule_pair` on one block of ``BLOCK`` rows, SIMD-vectorised.

    ``inp`` holds the block column by column (``inp[k * BLOCK + j]``: p1 xyz, q1 xyz, r1, p2 xyz,
    q2 xyz, r2); ``out`` gets distance, normal, witness a, witness b and a flag column (10) that is 1
    where the row needs :func:`capsule_pair` itself (near-parallel axes, or closest points too
    close for ``c / |c|`` to be the normal). Unflagged rows are bit for bit those of
    :func:`capsule_pair`: the same operations in the same order, with the branches it takes in
    the common case. Flat scratch arrays with constant column offsets and a constant trip count
    let LLVM prove the columns disjoint (2-D or separate arrays need more runtime alias checks
    than it allows, and it then leaves the loop scalar).
    """
    for j in range(BLOCK):
        p1x, p1y, p1z = inp[j], inp[BLOCK + j], inp[2 * BLOCK + j]
        d1x, d1y, d1z = inp[3 * BLOCK + j] - p1x, inp[4 * BLOCK + j] - p1y, inp[5 * BLOCK + j] - p1z
        r1 = inp[6 * BLOCK + j]
        p2x, p2y, p2z = inp[7 * BLOCK + j], inp[8 * BLOCK + j], inp[9 * BLOCK + j]
        d2x, d2y, d2z = inp[10 * BLOCK + j] - p2x, inp[11 * BLOCK + j] - p2y, inp[12 * BLOCK + j] - p2z
        r2 = inp[13 * BLOCK + j]
        rx, ry, rz = p1x - p2x, p1y - p2y, p1z - p2z
        # segment_params without its near-parallel call (bitwise & instead of short-circuit and).
        a = d1x * d1x + d1y * d1y + d1z * d1z
        e = d2x * d2x + d2y * d2y + d2z * d2z
        f = d2x * rx + d2y * ry + d2z * rz
        c = d1x * rx + d1y * ry + d1z * rz
        b = d1x * d2x + d1y * d2y + d1z * d2z
        tiny = 1e-30 * max(max(a, e), 1e-300)
        a_ok = a > tiny
        e_ok = e > tiny
        inv_a = 1.0 / (a if a_ok else 1.0)
        inv_e = 1.0 / (e if e_ok else 1.0)
        denom = a * e - b * b
        skew = denom > 1e-14 * a * e
        s = _unit_clamp((b * f - c * e) / (denom if skew else 1.0))
        s = s if skew else 0.0
        tnom = b * s + f
        t = _unit_clamp(tnom * inv_e)
        s_again = _unit_clamp((b * t - c) * inv_a)
        s = s if ((tnom >= 0.0) & (tnom <= e)) else s_again
        s = s if e_ok else _unit_clamp(-c * inv_a)
        t = t if e_ok else 0.0
        t = t if a_ok else _unit_clamp(f * inv_e)
        s = s if a_ok else 0.0
        slow = a_ok & e_ok & (denom <= NEAR_PARALLEL * a * e)
        c1x, c1y, c1z = p1x + s * d1x, p1y + s * d1y, p1z + s * d1z
        c2x, c2y, c2z = p2x + t * d2x, p2y + t * d2y, p2z + t * d2z
        cx, cy, cz = c2x - c1x, c2y - c1y, c2z - c1z
        dist = np.sqrt(cx * cx + cy * cy + cz * cz)
        scale = abs(d1x) + abs(d1y) + abs(d1z) + abs(d2x) + abs(d2y) + abs(d2z) + r1 + r2
        # _contact_normal's common case; NaN fails both comparisons and is flagged too.
        common = (dist > CLEAN_RELATIVE * scale) & (dist > 1e-150)
        inv = 1.0 / (dist if common else 1.0)
        nx, ny, nz = cx * inv, cy * inv, cz * inv
        out[j] = dist - r1 - r2
        out[BLOCK + j] = nx
        out[2 * BLOCK + j] = ny
        out[3 * BLOCK + j] = nz
        out[4 * BLOCK + j] = c1x + r1 * nx
        out[5 * BLOCK + j] = c1y + r1 * ny
        out[6 * BLOCK + j] = c1z + r1 * nz
        out[7 * BLOCK + j] = c2x - r2 * nx
        out[8 * BLOCK + j] = c2y - r2 * ny
        out[9 * BLOCK + j] = c2z - r2 * nz
        out[10 * BLOCK + j] = 1.0 if (slow | (not common)) else 0.0


@njit(cache=True, error_model="numpy")
def _capsule_block(a1, b1, r1, a2, b2, r2, dist, pa, pb, normal, start, inp, out):
    """Rows ``start .. start + BLOCK`` (fewer at the end) of :func:`capsule_capsule_batch`."""
    m = min(BLOCK, dist.shape[0] - start)
    for j in range(m):
        i = start + j
        inp[j], inp[BLOCK + j], inp[2 * BLOCK + j] = a1[i, 0], a1[i, 1], a1[i, 2]
        inp[3 * BLOCK + j], inp[4 * BLOCK + j], inp[5 * BLOCK + j] = b1[i, 0], b1[i, 1], b1[i, 2]
        inp[6 * BLOCK + j] = r1[i]
        inp[7 * BLOCK + j], inp[8 * BLOCK + j], inp[9 * BLOCK + j] = a2[i, 0], a2[i, 1], a2[i, 2]
        inp[10 * BLOCK + j], inp[11 * BLOCK + j], inp[12 * BLOCK + j] = b2[i, 0], b2[i, 1], b2[i, 2]
        inp[13 * BLOCK + j] = r2[i]
    _capsule_block_common(inp, out)  # rows m.. of a last short block hold stale, finite, unused values
    for j in range(m):
        i = start + j
        if out[10 * BLOCK + j] != 0.0:
            d, nx, ny, nz, pax, pay, paz, pbx, pby, pbz = capsule_pair(
                a1[i, 0], a1[i, 1], a1[i, 2], b1[i, 0], b1[i, 1], b1[i, 2], r1[i],
                a2[i, 0], a2[i, 1], a2[i, 2], b2[i, 0], b2[i, 1], b2[i, 2], r2[i])
        else:
            d, nx, ny, nz = out[j], out[BLOCK + j], out[2 * BLOCK + j], out[3 * BLOCK + j]
            pax, pay, paz = out[4 * BLOCK + j], out[5 * BLOCK + j], out[6 * BLOCK + j]
            pbx, pby, pbz = out[7 * BLOCK + j], out[8 * BLOCK + j], out[9 * BLOCK + j]
        dist[i] = d
        normal[i, 0], normal[i, 1], normal[i, 2] = nx, ny, nz
        pa[i, 0], pa[i, 1], pa[i, 2] = pax, pay, paz
        pb[i, 0], pb[i, 1], pb[i, 2] = pbx, pby, pbz


@njit(cache=True, error_model="numpy")
def capsule_capsule_batch(a1, b1, r1, a2, b2, r2, dist, pa, pb, normal):
    """:func:`capsule_capsule` over N rows (arrays with leading N; a sphere has ``a = b``).

    Blocks of ``BLOCK`` rows are transposed into column scratch, solved by the vectorised common
    case and written back; the few flagged rows are recomputed by :func:`capsule_pair`, so every
    row equals :func:`capsule_capsule` on it.
    """
    inp = np.zeros(14 * BLOCK)
    out = np.empty(11 * BLOCK)
    for start in range(0, dist.shape[0], BLOCK):
        _capsule_block(a1, b1, r1, a2, b2, r2, dist, pa, pb, normal, start, inp, out)


@njit(cache=True, parallel=True, error_model="numpy")
def capsule_capsule_batch_parallel(a1, b1, r1, a2, b2, r2, dist, pa, pb, normal):
    """:func:`capsule_capsule_batch` over all cores (``prange`` over blocks, scratch per block)."""
    n_blocks = (dist.shape[0] + BLOCK - 1) // BLOCK
    for k in prange(n_blocks):
        inp = np.zeros(14 * BLOCK)
        out = np.empty(11 * BLOCK)
        _capsule_block(a1, b1, r1, a2, b2, r2, dist, pa, pb, normal, k * BLOCK, inp, out)


@njit(cache=True, inline="always", error_model="numpy")
def point_capsule_pair(cx, cy, cz, r1, p2x, p2y, p2z, q2x, q2y, q2z, r2):
    """Sphere (centre ``c``, radius ``r1``) against capsule ``p2``-``q2``: ``(distance, nx, ny, nz,
    pbx, pby, pbz)`` with the normal from the sphere to the capsule and the capsule's witness point."""
    d2x, d2y, d2z = q2x - p2x, q2y - p2y, q2z - p2z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * (cx - p2x) + d2y * (cy - p2y) + d2z * (cz - p2z)
    e_ok = e > 0.0
    t = _unit_clamp(f / (e if e_ok else 1.0))
    t = t if e_ok else 0.0
    c2x, c2y, c2z = p2x + t * d2x, p2y + t * d2y, p2z + t * d2z
    vx, vy, vz = c2x - cx, c2y - cy, c2z - cz
    dist = np.sqrt(vx * vx + vy * vy + vz * vz)
    scale = abs(d2x) + abs(d2y) + abs(d2z) + r1 + r2
    nx, ny, nz = _contact_normal(vx, vy, vz, dist, 0.0, 0.0, 0.0, d2x, d2y, d2z, scale, 0.0, t)
    return dist - r1 - r2, nx, ny, nz, c2x - r2 * nx, c2y - r2 * ny, c2z - r2 * nz


@njit(cache=True, error_model="numpy")
def sphere_capsule_batch(c1, r1, a2, b2, r2, flip, dist, p_sphere, p_capsule, normal):
    """Sphere against capsule over N rows; ``flip``: the capsule is A (normal from capsule to sphere)."""
    sg = -1.0 if flip else 1.0
    for i in range(dist.shape[0]):
        d, nx, ny, nz, pbx, pby, pbz = point_capsule_pair(
            c1[i, 0], c1[i, 1], c1[i, 2], r1[i], a2[i, 0], a2[i, 1], a2[i, 2], b2[i, 0], b2[i, 1], b2[i, 2], r2[i])
        dist[i] = d
        normal[i, 0], normal[i, 1], normal[i, 2] = sg * nx, sg * ny, sg * nz
        p_sphere[i, 0] = c1[i, 0] + r1[i] * nx
        p_sphere[i, 1] = c1[i, 1] + r1[i] * ny
        p_sphere[i, 2] = c1[i, 2] + r1[i] * nz
        p_capsule[i, 0], p_capsule[i, 1], p_capsule[i, 2] = pbx, pby, pbz


@njit(cache=True, parallel=True, error_model="numpy")
def sphere_capsule_batch_parallel(c1, r1, a2, b2, r2, flip, dist, p_sphere, p_capsule, normal):
    """Parallel :func:`sphere_capsule_batch` (``prange``)."""
    sg = -1.0 if flip else 1.0
    for i in prange(dist.shape[0]):
        d, nx, ny, nz, pbx, pby, pbz = point_capsule_pair(
            c1[i, 0], c1[i, 1], c1[i, 2], r1[i], a2[i, 0], a2[i, 1], a2[i, 2], b2[i, 0], b2[i, 1], b2[i, 2], r2[i])
        dist[i] = d
        normal[i, 0], normal[i, 1], normal[i, 2] = sg * nx, sg * ny, sg * nz
        p_sphere[i, 0] = c1[i, 0] + r1[i] * nx
        p_sphere[i, 1] = c1[i, 1] + r1[i] * ny
        p_sphere[i, 2] = c1[i, 2] + r1[i] * nz
        p_capsule[i, 0], p_capsule[i, 1], p_capsule[i, 2] = pbx, pby, pbz


@njit(cache=True, inline="always")
def sphere_pair(c1x, c1y, c1z, r1, c2x, c2y, c2z, r2):
    """Sphere-sphere on scalars: ``(distance, nx, ny, nz)``; the normal is (1, 0, 0) for equal centres."""
    cx, cy, cz = c2x - c1x, c2y - c1y, c2z - c1z
    dist = np.sqrt(cx * cx + cy * cy + cz * cz)
    if dist > 1e-150:
        inv = 1.0 / dist
        return dist - r1 - r2, cx * inv, cy * inv, cz * inv
    nx, ny, nz = unit3(cx, cy, cz)
    return dist - r1 - r2, nx, ny, nz


@njit(cache=True)
def sphere_sphere_batch(c1, r1, c2, r2, dist, pa, pb, normal):
    """Sphere-sphere signed distance over N rows: ``|c2 - c1| - r1 - r2``."""
    for i in range(dist.shape[0]):
        d, nx, ny, nz = sphere_pair(c1[i, 0], c1[i, 1], c1[i, 2], r1[i], c2[i, 0], c2[i, 1], c2[i, 2], r2[i])
        dist[i] = d
        normal[i, 0], normal[i, 1], normal[i, 2] = nx, ny, nz
        pa[i, 0], pa[i, 1], pa[i, 2] = c1[i, 0] + r1[i] * nx, c1[i, 1] + r1[i] * ny, c1[i, 2] + r1[i] * nz
        pb[i, 0], pb[i, 1], pb[i, 2] = c2[i, 0] - r2[i] * nx, c2[i, 1] - r2[i] * ny, c2[i, 2] - r2[i] * nz


@njit(cache=True, parallel=True)
def sphere_sphere_batch_parallel(c1, r1, c2, r2, dist, pa, pb, normal):
    """:func:`sphere_sphere_batch` over all cores (``prange``)."""
    for i in prange(dist.shape[0]):
        d, nx, ny, nz = sphere_pair(c1[i, 0], c1[i, 1], c1[i, 2], r1[i], c2[i, 0], c2[i, 1], c2[i, 2], r2[i])
        dist[i] = d
        normal[i, 0], normal[i, 1], normal[i, 2] = nx, ny, nz
        pa[i, 0], pa[i, 1], pa[i, 2] = c1[i, 0] + r1[i] * nx, c1[i, 1] + r1[i] * ny, c1[i, 2] + r1[i] * nz
        pb[i, 0], pb[i, 1], pb[i, 2] = c2[i, 0] - r2[i] * nx, c2[i, 1] - r2[i] * ny, c2[i, 2] - r2[i] * nz
