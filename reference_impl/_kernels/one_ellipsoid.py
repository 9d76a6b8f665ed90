"""Exact signed distance of an ellipsoid or elliptical capsule against a sphere or a capsule.

In the ellipsoid's local frame ``H(u) = c.u + r + |D u| + h |u_z| + |s.u|`` and ``sd = -min H``.
Fast path: the stratum suggested by the axes' closest points is solved in closed form plus one
root of a secular equation, an active-set walk moves between strata, and the result is accepted on
a duality-gap certificate (``tol.certificate_one`` x size). Otherwise every local minimum of every
stratum is enumerated (:func:`exhaustive_solve`): exact and global, no starting guess. The
derivation is in ``docs/kernels.md``. All code is scalar (no allocation, no arrays across calls).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..tolerance import tol
from .conics import TINY, closest2, closest3, hard_point2, hard_point3, second_min2, second_min3
from .segments import perpendicular_unit, segment_params

#: Duality gap accepted by the certificate, relative to the size of the pair.
GAP_TOL = tol.certificate_one
#: Active-set steps before the fast path gives up.
MAX_WALK = 8
#: A segment counts as perpendicular to the optimal direction below this relative cosine.
FACE_COSINE = tol.kink
#: Machine epsilon.
EPS = 2.220446049250313e-16
#: Segments shorter than this fraction of the largest semi-axis count as points.
TINY_SEGMENT = tol.tiny_segment


@njit(cache=True, inline="always", error_model="numpy")
def h_value(u0, u1, u2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz):
    """``H(u)`` in the local frame."""
    e = np.sqrt((a0 * u0) ** 2 + (a1 * u1) ** 2 + (a2 * u2) ** 2)
    return cx * u0 + cy * u1 + cz * u2 + r + e + h * abs(u2) + abs(sx * u0 + sy * u1 + sz * u2)


@njit(cache=True, inline="always", error_model="numpy")
def _support_point(u0, u1, u2, a0, a1, a2):
    """``x(u) = D^2 u / |D u|``, the ellipsoid's support point in direction ``u``."""
    b0, b1, b2 = a0 * a0 * u0, a1 * a1 * u1, a2 * a2 * u2
    inv = 1.0 / np.sqrt((a0 * u0) ** 2 + (a1 * u1) ** 2 + (a2 * u2) ** 2)
    return b0 * inv, b1 * inv, b2 * inv


@njit(cache=True, inline="always", error_model="numpy")
def _circle_frame(sx, sy, sz, a0, a1, a2):
    """Principal frame of the ellipse that the ellipsoid projects to on the plane perpendicular to ``s``.

    Returns ``(b0, b1, f0, f1)`` flattened: unit vectors ``b0``, ``b1`` perpendicular to ``s`` with
    ``|D (alpha b0 + beta b1)|^2 = f0^2 alpha^2 + f1^2 beta^2``.
    """
    sn = np.sqrt(sx * sx + sy * sy + sz * sz)
    hx, hy, hz = sx / sn, sy / sn, sz / sn
    e1x, e1y, e1z = perpendicular_unit(hx, hy, hz)
    e2x, e2y, e2z = hy * e1z - hz * e1y, hz * e1x - hx * e1z, hx * e1y - hy * e1x
    A0, A1, A2 = a0 * a0, a1 * a1, a2 * a2
    q11 = A0 * e1x * e1x + A1 * e1y * e1y + A2 * e1z * e1z
    q12 = A0 * e1x * e2x + A1 * e1y * e2y + A2 * e1z * e2z
    q22 = A0 * e2x * e2x + A1 * e2y * e2y + A2 * e2z * e2z
    tr = 0.5 * (q11 + q22)
    diff = 0.5 * (q11 - q22)
    rad = np.sqrt(diff * diff + q12 * q12)
    lam0 = tr + rad
    lam1 = max(tr - rad, 0.0)
    if rad == 0.0:
        c, s = 1.0, 0.0
    elif diff >= 0.0:
        x, y = diff + rad, q12
        nrm = np.sqrt(x * x + y * y)
        c, s = x / nrm, y / nrm
    else:
        x, y = q12, rad - diff
        nrm = np.sqrt(x * x + y * y)
        c, s = x / nrm, y / nrm
    b0x, b0y, b0z = c * e1x + s * e2x, c * e1y + s * e2y, c * e1z + s * e2z
    b1x, b1y, b1z = -s * e1x + c * e2x, -s * e1y + c * e2y, -s * e1z + c * e2z
    return b0x, b0y, b0z, b1x, b1y, b1z, np.sqrt(lam0), np.sqrt(lam1)


@njit(cache=True, error_model="numpy")
def _kink_multipliers(u0, u1, cx, cy, cz, a0, a1, a2, h, sx, sy, sz):
    """Multipliers ``(xi_1, xi_2)`` at a kink point ``u = (u0, u1, 0)`` (both circles active)."""
    gx, gy, gz = _support_point(u0, u1, 0.0, a0, a1, a2)
    gx += cx
    gy += cy
    gz += cz
    sxy = np.sqrt(sx * sx + sy * sy)
    xi2 = -(gx * sx + gy * sy) / (sxy * sxy)
    xi1 = -(gz + xi2 * sz) / h
    return xi1, xi2


#: The strata of the active-set walk: both kink circles' intersection point, the equator (the
#: elliptical capsule's kink), the capsule's kink circle, an open region.
STRATUM_KINK_POINT, STRATUM_EQUATOR, STRATUM_CIRCLE, STRATUM_REGION = 0, 1, 2, 3


@njit(cache=True, inline="always", error_model="numpy")
def walk_start(cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz):
    """Set-up of the walk (``h > 0`` or ``s != 0``): the stratum suggested by the closest points of
    the two axes and the start direction.

    Returns ``(sxy2, ss, tol, act1, act2, sg1, sg2, gx, gy, gz)``.
    """
    k1 = h > 0.0
    ss = sx * sx + sy * sy + sz * sz
    k2 = ss > 0.0
    sxy2 = sx * sx + sy * sy
    scale = abs(cx) + abs(cy) + abs(cz) + r + max(a0, a1, a2) + h + abs(sx) + abs(sy) + abs(sz)
    tol = GAP_TOL * scale
    mx, my, mz = -cx, -cy, -cz
    pa, pb = segment_params(0.0, 0.0, 2.0 * h, 2.0 * sx, 2.0 * sy, 2.0 * sz,
                            -(mx - sx), -(my - sy), -h - (mz - sz))
    zeta = 2.0 * pa - 1.0
    tau = 2.0 * pb - 1.0
    act1 = k1 and zeta > -1.0 and zeta < 1.0
    act2 = k2 and tau > -1.0 and tau < 1.0
    sg1 = 1.0 if zeta >= 0.0 else -1.0
    sg2 = 1.0 if -tau >= 0.0 else -1.0
    if not k1:
        sg1 = 0.0
    if not k2:
        sg2 = 0.0
    gx = mx + tau * sx
    gy = my + tau * sy
    gz = mz + tau * sz - zeta * h
    gn = np.sqrt(gx * gx + gy * gy + gz * gz)
    if gn > 0.0:
        gx, gy, gz = gx / gn, gy / gn, gz / gn
    else:
        gx, gy, gz = 0.0, 0.0, 0.0
    return sxy2, ss, tol, act1, act2, sg1, sg2, gx, gy, gz


@njit(cache=True, inline="always")
def walk_code(act1, act2, sg1, sg2):
    """The walk's state as a bit number (each state is visited once)."""
    return (1 if act1 else 0) + (2 if act2 else 0) + (4 if sg1 > 0.0 else 0) + (8 if sg2 > 0.0 else 0)


@njit(cache=True, inline="always")
def stratum(act1, act2, sxy2):
    """The stratum of the active kinks (``STRATUM_*``)."""
    if act1 and act2 and sxy2 > 0.0:
        return STRATUM_KINK_POINT
    if act1:
        return STRATUM_EQUATOR
    if act2:
        return STRATUM_CIRCLE
    return STRATUM_REGION


@njit(cache=True, inline="always", error_model="numpy")
def kink_point(cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz, sxy2):
    """The better of the two intersections of the kink circles: ``(u0, u1, u2, xi1, xi2)``."""
    inv = 1.0 / np.sqrt(sxy2)
    p0, p1 = -sy * inv, sx * inv
    hp = h_value(p0, p1, 0.0, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz)
    hm = h_value(-p0, -p1, 0.0, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz)
    if hm < hp:
        p0, p1 = -p0, -p1
    xi1, xi2 = _kink_multipliers(p0, p1, cx, cy, cz, a0, a1, a2, h, sx, sy, sz)
    return p0, p1, 0.0, xi1, xi2


@njit(cache=True, inline="always", error_model="numpy")
def equator_point(cx, cy, cz, act2, sg2, sx, sy, sz):
    """``w``: the equator's problem is ``closest2(a0, a1, -w_x, -w_y, g_x, g_y)``.

    (Both circles when ``s`` is along the axis: then ``s.u = 0`` there too.)
    """
    wx, wy, wz = cx, cy, cz
    if (sx * sx + sy * sy + sz * sz) > 0.0 and not act2:
        wx, wy, wz = wx + sg2 * sx, wy + sg2 * sy, wz + sg2 * sz
    return wx, wy, wz


@njit(cache=True, inline="always", error_model="numpy")
def equator_multipliers(wz, act2, h, sz, sg2):
    """``(xi1, xi2)`` on the equator."""
    if act2:
        # Parallel axes: one combined multiplier for h and |s_z|.
        xc = -wz / (h + abs(sz))
        return xc, (xc if sz >= 0.0 else -xc)
    return -wz / h, sg2


@njit(cache=True, inline="always", error_model="numpy")
def circle_problem(cx, cy, cz, sg1, h, gx, gy, gz, b0x, b0y, b0z, b1x, b1y, b1z):
    """``(w_x, w_y, w_z, y0, y1, g0, g1)``: the kink circle's problem is ``closest2(f0, f1, y0, y1, g0, g1)``
    in the frame of :func:`_circle_frame`."""
    wx, wy, wz = cx, cy, cz + sg1 * h
    return (wx, wy, wz, -(wx * b0x + wy * b0y + wz * b0z), -(wx * b1x + wy * b1y + wz * b1z),
            gx * b0x + gy * b0y + gz * b0z, gx * b1x + gy * b1y + gz * b1z)


@njit(cache=True, inline="always", error_model="numpy")
def circle_direction(n0, n1, b0x, b0y, b0z, b1x, b1y, b1z, wx, wy, wz, sx, sy, sz, ss, a0, a1, a2):
    """The direction and ``xi2`` from the kink circle's solution ``(n0, n1)``: ``(u0, u1, u2, xi2)``."""
    u0 = n0 * b0x + n1 * b1x
    u1 = n0 * b0y + n1 * b1y
    u2 = n0 * b0z + n1 * b1z
    qx, qy, qz = _support_point(u0, u1, u2, a0, a1, a2)
    xi2 = -((wx + qx) * sx + (wy + qy) * sy + (wz + qz) * sz) / ss
    return u0, u1, u2, xi2


@njit(cache=True, inline="always", error_model="numpy")
def region_point(cx, cy, cz, sg1, sg2, h, sx, sy, sz):
    """``y_sigma``: the open region's problem is ``closest3(a0, a1, a2, y, g)``."""
    return -(cx + sg2 * sx), -(cy + sg2 * sy), -(cz + sg1 * h + sg2 * sz)


@njit(cache=True, inline="always", error_model="numpy")
def walk_next(u0, u1, u2, xi1, xi2, act1, act2, sg1, sg2, h, sx, sy, sz, ss, sxy2):
    """KKT at the stratum's solution: signs of the inactive kinks, multipliers of the active ones.

    Returns ``(go_on, act1, act2, sg1, sg2)``: whether to walk to the returned stratum.
    """
    k1 = h > 0.0
    k2 = ss > 0.0
    tz = u2
    ts = (sx * u0 + sy * u1 + sz * u2) / np.sqrt(ss) if k2 else 0.0
    if k1 and not act1 and sg1 * tz < -4e-16:
        if k2 and not act2 and sg2 * ts < sg1 * tz:
            act2 = True
        else:
            act1 = True
        return True, act1, act2, sg1, sg2
    if k2 and not act2 and sg2 * ts < -4e-16:
        return True, act1, True, sg1, sg2
    v1 = abs(xi1) - 1.0 if act1 else 0.0
    v2 = abs(xi2) - 1.0 if act2 else 0.0
    if v1 > 4e-16 or v2 > 4e-16:
        if act1 and act2 and sxy2 == 0.0:
            act1 = False
            act2 = False
            sg1 = 1.0 if xi1 > 0.0 else -1.0
            sg2 = 1.0 if xi2 > 0.0 else -1.0
        elif v1 >= v2:
            act1 = False
            sg1 = 1.0 if xi1 > 0.0 else -1.0
        else:
            act2 = False
            sg2 = 1.0 if xi2 > 0.0 else -1.0
        return True, act1, act2, sg1, sg2
    return False, act1, act2, sg1, sg2


@njit(cache=True, inline="always", error_model="numpy")
def certificate_point(u0, u1, u2, xi1, xi2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz):
    """``(H(u), x1, x2, y)``: the multipliers clipped to [-1, 1] and the point ``y_xi`` of the bound."""
    hv = h_value(u0, u1, u2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz)
    x1 = min(max(xi1, -1.0), 1.0) if h > 0.0 else 0.0
    x2 = min(max(xi2, -1.0), 1.0) if (sx * sx + sy * sy + sz * sz) > 0.0 else 0.0
    return hv, x1, x2, -(cx + x2 * sx), -(cy + x2 * sy), -(cz + x1 * h + x2 * sz)


@njit(cache=True, inline="always", error_model="numpy")
def support_distance(u0, u1, u2, a0, a1, a2, yx, yy, yz):
    """``|x(u) - y|``, which bounds ``sd(y, E)`` when ``H(u) < 0``."""
    qx, qy, qz = _support_point(u0, u1, u2, a0, a1, a2)
    return np.sqrt((qx - yx) ** 2 + (qy - yy) ** 2 + (qz - yz) ** 2)


@njit(cache=True, error_model="numpy")
def fast_solve(cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz):
    """Certified local solution of ``min H`` (see the module docstring).

    The blocked batch (:mod:`one_ellipsoid_block`) walks the same steps with its point-conic
    problems solved many at a time.

    Returns
    -------
    tuple
        ``(ok, H, u0, u1, u2, xi1, xi2)``; ``ok`` is False when the duality gap is not certified or
        the walk did not settle (then the caller runs :func:`exhaustive_solve`); ``H`` is the value at
        the last direction either way, an upper bound of ``min H``.
    """
    if not (h > 0.0) and not ((sx * sx + sy * sy + sz * sz) > 0.0):
        # Point against ellipsoid: the closest point is exact (largest root of the secular equation).
        sd, u0, u1, u2 = closest3(a0, a1, a2, -cx, -cy, -cz, 0.0, 0.0, 0.0)
        return True, h_value(u0, u1, u2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz), u0, u1, u2, 0.0, 0.0
    sxy2, ss, tol, act1, act2, sg1, sg2, gx, gy, gz = walk_start(cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz)
    u0 = u1 = u2 = 0.0
    xi1 = xi2 = 0.0
    sd_region = 0.0
    region = False
    visited = 0
    go_on = True
    for _ in range(MAX_WALK):
        state = walk_code(act1, act2, sg1, sg2)
        if (visited >> state) & 1:
            break
        visited |= 1 << state
        region = False
        where = stratum(act1, act2, sxy2)
        if where == STRATUM_KINK_POINT:
            u0, u1, u2, xi1, xi2 = kink_point(cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz, sxy2)
        elif where == STRATUM_EQUATOR:
            wx, wy, wz = equator_point(cx, cy, cz, act2, sg2, sx, sy, sz)
            _, n0, n1 = closest2(a0, a1, -wx, -wy, gx, gy)
            u0, u1, u2 = n0, n1, 0.0
            xi1, xi2 = equator_multipliers(wz, act2, h, sz, sg2)
        elif where == STRATUM_CIRCLE:
            b0x, b0y, b0z, b1x, b1y, b1z, f0, f1 = _circle_frame(sx, sy, sz, a0, a1, a2)
            wx, wy, wz, y0, y1, g0, g1 = circle_problem(cx, cy, cz, sg1, h, gx, gy, gz, b0x, b0y, b0z, b1x, b1y, b1z)
            _, n0, n1 = closest2(f0, f1, y0, y1, g0, g1)
            u0, u1, u2, xi2 = circle_direction(n0, n1, b0x, b0y, b0z, b1x, b1y, b1z, wx, wy, wz, sx, sy, sz, ss,
                                               a0, a1, a2)
            xi1 = sg1
        else:
            yx, yy, yz = region_point(cx, cy, cz, sg1, sg2, h, sx, sy, sz)
            sd_region, u0, u1, u2 = closest3(a0, a1, a2, yx, yy, yz, gx, gy, gz)
            xi1, xi2 = sg1, sg2
            region = True
        gx, gy, gz = u0, u1, u2
        go_on, act1, act2, sg1, sg2 = walk_next(u0, u1, u2, xi1, xi2, act1, act2, sg1, sg2, h, sx, sy, sz, ss, sxy2)
        if not go_on:
            break
    if go_on:
        # A walk that cycles or runs out of steps ends off the KKT point of any stratum: its value
        # may pass the certificate while its direction does not (the witnesses would not meet). The
        # value still bounds min H above, which callers use to rule a body out.
        return False, h_value(u0, u1, u2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz), u0, u1, u2, xi1, xi2
    # Certificate.
    hv, x1, x2, yx, yy, yz = certificate_point(u0, u1, u2, xi1, xi2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz)
    if hv < 0.0:
        bound = support_distance(u0, u1, u2, a0, a1, a2, yx, yy, yz)
    elif region and x1 == xi1 and x2 == xi2:
        bound = sd_region
    else:
        bound, _, _, _ = closest3(a0, a1, a2, yx, yy, yz, u0, u1, u2)
    gap = hv - r + bound
    return gap <= tol, hv, u0, u1, u2, x1, x2


@njit(cache=True, inline="always", error_model="numpy")
def _kkt(kind, g1, g2, u0, u1, u2, cx, cy, cz, a0, a1, a2, h, sx, sy, sz, scale):
    """Multipliers of a stratum's critical direction ``u`` and whether ``u`` is a KKT point of ``H``.

    ``kind``: 0 an open region with signs ``(g1, g2)``, 1 the equator (capsule sign ``g2``), 2 the
    capsule's kink circle (equator sign ``g1``), 3 a kink point. A critical point of a stratum's
    function is a critical point of ``H`` only if the inactive kinks have the stratum's signs and
    the active multipliers lie in [-1, 1] (up to rounding); only those can be the global minimum,
    and only they give consistent witness points. Returns ``(ok, xi1, xi2)`` with ``xi`` clamped.
    """
    k1 = h > 0.0
    ss = sx * sx + sy * sy + sz * sz
    k2 = ss > 0.0
    sn = np.sqrt(ss)
    ts = (sx * u0 + sy * u1 + sz * u2) / sn if k2 else 0.0
    side1 = (not k1) or g1 * u2 >= -1e-12
    side2 = (not k2) or g2 * ts >= -1e-12
    tol1 = 1e-12 + 32.0 * EPS * scale / h if k1 else 0.0
    tol2 = 1e-12 + 32.0 * EPS * scale / sn if k2 else 0.0
    if kind == 0:
        return side1 and side2, g1, g2
    if kind == 1:
        if k2 and sx == 0.0 and sy == 0.0:
            # s along the axis: the equator is both kink circles; one combined multiplier.
            xc = -cz / (h + abs(sz))
            ok = abs(xc) <= 1.0 + tol1
            xc = min(max(xc, -1.0), 1.0)
            return ok, xc, (xc if sz >= 0.0 else -xc)
        xi1 = -(cz + g2 * sz) / h
        return side2 and abs(xi1) <= 1.0 + tol1, min(max(xi1, -1.0), 1.0), g2
    if kind == 2:
        qx, qy, qz = _support_point(u0, u1, u2, a0, a1, a2)
        xi2 = -((cx + qx) * sx + (cy + qy) * sy + (cz + g1 * h + qz) * sz) / ss
        return side1 and abs(xi2) <= 1.0 + tol2, g1, min(max(xi2, -1.0), 1.0)
    xi1, xi2 = _kink_multipliers(u0, u1, cx, cy, cz, a0, a1, a2, h, sx, sy, sz)
    ok = abs(xi1) <= 1.0 + tol1 and abs(xi2) <= 1.0 + tol2
    return ok, min(max(xi1, -1.0), 1.0), min(max(xi2, -1.0), 1.0)


@njit(cache=True, inline="always", error_model="numpy")
def _better(best, b0, b1, b2, x1, x2, kind, g1, g2, v0, v1, v2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz, scale):
    """Keep the KKT candidate ``v`` of stratum ``(kind, g1, g2)`` if its ``H`` is below ``best``."""
    hv = h_value(v0, v1, v2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz)
    if hv < best:
        ok, y1, y2 = _kkt(kind, g1, g2, v0, v1, v2, cx, cy, cz, a0, a1, a2, h, sx, sy, sz, scale)
        if ok:
            return hv, v0, v1, v2, y1, y2
    return best, b0, b1, b2, x1, x2


@njit(cache=True, inline="always", error_model="numpy")
def _region_candidate(cand, a0, a1, a2, yx, yy, yz, emax):
    """Candidate ``cand`` (0 closest foot, 1 second local minimum, 2-7 hard-case point on axis
    ``(cand - 2) // 2`` at sign ``+`` for even ``cand``) among the local minima of ``-y.v + |D v|``
    on the sphere. Returns ``(found, v0, v1, v2)``."""
    if cand == 0:
        _, v0, v1, v2 = closest3(a0, a1, a2, yx, yy, yz, 0.0, 0.0, 0.0)
        return True, v0, v1, v2
    if cand == 1:
        return second_min3(a0, a1, a2, yx, yy, yz)
    ax = (cand - 2) // 2
    yv = yx if ax == 0 else (yy if ax == 1 else yz)
    if ax < 3 and abs(yv) < TINY * emax:
        return hard_point3(a0, a1, a2, yx, yy, yz, ax, 1.0 if cand % 2 == 0 else -1.0)
    return False, 0.0, 0.0, 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _circle_candidate(cand, e0, e1, p0, p1):
    """The same as :func:`_region_candidate` in the plane of a kink circle, for the ellipse
    ``(e0, e1)`` and the point ``p`` (candidates 0-5). Returns ``(found, n0, n1)``."""
    if cand == 0:
        _, n0, n1 = closest2(e0, e1, p0, p1, 0.0, 0.0)
        return True, n0, n1
    if cand == 1:
        return second_min2(e0, e1, p0, p1)
    ax = (cand - 2) // 2
    pv = p0 if ax == 0 else p1
    if ax < 2 and abs(pv) < TINY * max(e0, e1):
        return hard_point2(e0, e1, p0, p1, ax, 1.0 if cand % 2 == 0 else -1.0)
    return False, 0.0, 0.0


@njit(cache=True, error_model="numpy")
def exhaustive_solve(cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz):
    """Global ``min H`` by evaluating every local minimum of every stratum (module docstring).

    Returns ``(H, u0, u1, u2, xi1, xi2)``: the minimum over the candidates that are KKT points of
    ``H`` (:func:`_kkt`) and its multipliers. (Should rounding ever reject them all, the least
    ``H`` over all candidates is returned with multipliers from :func:`face_multipliers`.)
    """
    k1 = h > 0.0
    ss = sx * sx + sy * sy + sz * sz
    k2 = ss > 0.0
    n1 = 2 if k1 else 1
    n2 = 2 if k2 else 1
    emax = max(a0, a1, a2)
    scale = abs(cx) + abs(cy) + abs(cz) + r + emax + h + abs(sx) + abs(sy) + abs(sz)
    best = np.inf
    b0 = 1.0
    b1 = b2 = 0.0
    x1 = x2 = 0.0
    # Every candidate regardless of the KKT test, as a fallback.
    any_best = np.inf
    c0 = 1.0
    c1 = c2 = 0.0
    for stratum in range(4):
        if stratum == 0:
            count = n1 * n2
        elif stratum == 1:
            count = n2 if k1 else 0
        elif stratum == 2:
            count = n1 if k2 else 0
        else:
            count = 2 if (k1 and k2 and (sx != 0.0 or sy != 0.0)) else 0
        if stratum == 2 and k2:
            b0x, b0y, b0z, b1x, b1y, b1z, f0, f1 = _circle_frame(sx, sy, sz, a0, a1, a2)
        else:
            b0x = b0y = b0z = b1x = b1y = b1z = 0.0
            f0 = f1 = 1.0
        for idx in range(count):
            if stratum == 0:
                g1 = (1.0 if idx // n2 == 0 else -1.0) if k1 else 0.0
                g2 = (1.0 if idx % n2 == 0 else -1.0) if k2 else 0.0
            elif stratum == 1:
                g1 = 0.0
                g2 = (1.0 if idx == 0 else -1.0) if k2 else 0.0
            elif stratum == 2:
                g1 = (1.0 if idx == 0 else -1.0) if k1 else 0.0
                g2 = 0.0
            else:
                g1 = g2 = 0.0
            yx = -(cx + g2 * sx)
            yy = -(cy + g2 * sy)
            yz = -(cz + g1 * h + g2 * sz)
            if stratum == 2:
                p0 = -(cx * b0x + cy * b0y + (cz + g1 * h) * b0z)
                p1 = -(cx * b1x + cy * b1y + (cz + g1 * h) * b1z)
            else:
                p0, p1 = yx, yy
            # kinds of candidate: 0 closest, 1 second minimum, 2-7 hard-case points (axis, sign)
            for cand in range(8 if stratum < 3 else 1):
                found = False
                v0 = v1 = v2 = 0.0
                if stratum == 3:
                    sxy = np.sqrt(sx * sx + sy * sy)
                    sg = 1.0 if idx == 0 else -1.0
                    v0, v1, v2 = -sg * sy / sxy, sg * sx / sxy, 0.0
                    found = True
                elif stratum == 0:
                    found, v0, v1, v2 = _region_candidate(cand, a0, a1, a2, yx, yy, yz, emax)
                else:
                    e0, e1 = (a0, a1) if stratum == 1 else (f0, f1)
                    found, n0, nn1 = _circle_candidate(cand, e0, e1, p0, p1)
                    if found:
                        if stratum == 1:
                            v0, v1, v2 = n0, nn1, 0.0
                        else:
                            v0 = n0 * b0x + nn1 * b1x
                            v1 = n0 * b0y + nn1 * b1y
                            v2 = n0 * b0z + nn1 * b1z
                if not found:
                    continue
                kind = stratum
                best, b0, b1, b2, x1, x2 = _better(best, b0, b1, b2, x1, x2, kind, g1, g2, v0, v1, v2,
                                                   cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz, scale)
                hv = h_value(v0, v1, v2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz)
                if hv < any_best:
                    any_best, c0, c1, c2 = hv, v0, v1, v2
    if best == np.inf:
        x1, x2 = face_multipliers(any_best, c0, c1, c2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz)
        return any_best, c0, c1, c2, x1, x2
    return best, b0, b1, b2, x1, x2


@njit(cache=True, inline="always", error_model="numpy")
def _two_segment_value(v0, v1, v2, cx, cy, cz, r, a0, a1, a2, tx, ty, tz, sx, sy, sz):
    """``c.v + r + |D v| + |t.v| + |s.v|``."""
    e = np.sqrt((a0 * v0) ** 2 + (a1 * v1) ** 2 + (a2 * v2) ** 2)
    return (cx * v0 + cy * v1 + cz * v2 + r + e + abs(tx * v0 + ty * v1 + tz * v2)
            + abs(sx * v0 + sy * v1 + sz * v2))


@njit(cache=True, error_model="numpy")
def two_segment_minimum(cx, cy, cz, r, a0, a1, a2, tx, ty, tz, sx, sy, sz):
    """Global ``min_{|v| = 1} c.v + r + |D v| + |t.v| + |s.v|``: an ellipsoid and two segments in any
    direction (:func:`exhaustive_solve` has the first segment along the local z axis).

    Every stratum's local minima are candidates, as there: in each open region (signs of ``t.v`` and
    ``s.v``) the local minima of ``w.v + |D v|`` on the sphere (the closest foot, the second local
    minimum and the hard-case points of the point ``-w``); on each kink circle the same in the plane of
    the circle (the ellipse the ellipsoid projects to there); and the two points where the circles
    cross. The global minimiser is a local minimum of its stratum, so it is among them, and the least
    value of the function itself over the candidates (no test of optimality that rounding could fail)
    is the minimum.

    Returns
    -------
    tuple
        ``(H, u0, u1, u2)``.
    """
    tt = tx * tx + ty * ty + tz * tz
    ss = sx * sx + sy * sy + sz * sz
    emax = max(a0, a1, a2)
    best = np.inf
    b0, b1, b2 = 1.0, 0.0, 0.0
    nt = 2 if tt > 0.0 else 1
    ns = 2 if ss > 0.0 else 1
    # open regions
    for idx in range(nt * ns):
        gt = (1.0 if idx // ns == 0 else -1.0) if tt > 0.0 else 0.0
        gs = (1.0 if idx % ns == 0 else -1.0) if ss > 0.0 else 0.0
        yx = -(cx + gt * tx + gs * sx)
        yy = -(cy + gt * ty + gs * sy)
        yz = -(cz + gt * tz + gs * sz)
        for cand in range(8):
            found, v0, v1, v2 = _region_candidate(cand, a0, a1, a2, yx, yy, yz, emax)
            if found:
                hv = _two_segment_value(v0, v1, v2, cx, cy, cz, r, a0, a1, a2, tx, ty, tz, sx, sy, sz)
                if hv < best:
                    best, b0, b1, b2 = hv, v0, v1, v2
    # kink circles: t's (s at either sign) and s's (t at either sign)
    for circle in range(2):
        nn = tt if circle == 0 else ss
        if not nn > 0.0:
            continue
        kx, ky, kz = (tx, ty, tz) if circle == 0 else (sx, sy, sz)
        ox, oy, oz = (sx, sy, sz) if circle == 0 else (tx, ty, tz)
        other = ss if circle == 0 else tt
        q0x, q0y, q0z, q1x, q1y, q1z, f0, f1 = _circle_frame(kx, ky, kz, a0, a1, a2)
        for m in range(2 if other > 0.0 else 1):
            sign = (1.0 if m == 0 else -1.0) if other > 0.0 else 0.0
            wx, wy, wz = cx + sign * ox, cy + sign * oy, cz + sign * oz
            p0 = -(wx * q0x + wy * q0y + wz * q0z)
            p1 = -(wx * q1x + wy * q1y + wz * q1z)
            for cand in range(6):
                found, n0, n1 = _circle_candidate(cand, f0, f1, p0, p1)
                if found:
                    v0, v1, v2 = n0 * q0x + n1 * q1x, n0 * q0y + n1 * q1y, n0 * q0z + n1 * q1z
                    hv = _two_segment_value(v0, v1, v2, cx, cy, cz, r, a0, a1, a2, tx, ty, tz, sx, sy, sz)
                    if hv < best:
                        best, b0, b1, b2 = hv, v0, v1, v2
    # where the circles cross
    nx, ny, nz = ty * sz - tz * sy, tz * sx - tx * sz, tx * sy - ty * sx
    nn = np.sqrt(nx * nx + ny * ny + nz * nz)
    if nn > 0.0:
        for sign in (1.0, -1.0):
            v0, v1, v2 = sign * nx / nn, sign * ny / nn, sign * nz / nn
            hv = _two_segment_value(v0, v1, v2, cx, cy, cz, r, a0, a1, a2, tx, ty, tz, sx, sy, sz)
            if hv < best:
                best, b0, b1, b2 = hv, v0, v1, v2
    return best, b0, b1, b2


@njit(cache=True, error_model="numpy")
def face_multipliers(hv, u0, u1, u2, cx, cy, cz, r, a0, a1, a2, h, sx, sy, sz):
    """Segment positions ``(xi1, xi2)`` for the witness points at an optimal direction ``u``.

    Away from a kink the support of a segment is its end ``sign(s.u)``; within ``FACE_COSINE`` of
    perpendicular the position is solved (box-constrained least squares) so that
    ``x(u) + xi_1 h e_z + xi_2 s + c = (H - r) u``, which makes ``|point_b - point_a| = |distance|``.
    """
    k1 = h > 0.0
    ss = sx * sx + sy * sy + sz * sz
    k2 = ss > 0.0
    qx, qy, qz = _support_point(u0, u1, u2, a0, a1, a2)
    # rho: what the face terms have to supply.
    rx = (hv - r) * u0 - cx - qx
    ry = (hv - r) * u1 - cy - qy
    rz = (hv - r) * u2 - cz - qz
    xi1 = 0.0
    xi2 = 0.0
    face1 = False
    face2 = False
    if k1:
        if abs(u2) > FACE_COSINE:
            xi1 = 1.0 if u2 > 0.0 else -1.0
            rz -= xi1 * h
        else:
            face1 = True
    if k2:
        cs = (sx * u0 + sy * u1 + sz * u2) / np.sqrt(ss)
        if abs(cs) > FACE_COSINE:
            xi2 = 1.0 if cs > 0.0 else -1.0
            rx -= xi2 * sx
            ry -= xi2 * sy
            rz -= xi2 * sz
        else:
            face2 = True
    if face1 and not face2:
        xi1 = min(max(rz / h, -1.0), 1.0)
    elif face2 and not face1:
        xi2 = min(max((rx * sx + ry * sy + rz * sz) / ss, -1.0), 1.0)
    elif face1 and face2:
        # rho ~ xi1 (0, 0, h) + xi2 s, box-constrained.
        a = h * h
        b = h * sz
        d = ss
        e = h * rz
        f = rx * sx + ry * sy + rz * sz
        det = a * d - b * b
        done = False
        if det > 1e-14 * a * d:
            t0 = (d * e - b * f) / det
            t1 = (a * f - b * e) / det
            if abs(t0) <= 1.0 and abs(t1) <= 1.0:
                xi1, xi2 = t0, t1
                done = True
        if not done:
            best_err = np.inf
            for fix in range(2):
                for sgn in (-1.0, 1.0):
                    if fix == 0:
                        t0 = sgn
                        t1 = min(max((f - b * t0) / d, -1.0), 1.0)
                    else:
                        t1 = sgn
                        t0 = min(max((e - b * t1) / a, -1.0), 1.0)
                    ex = rx - t1 * sx
                    ey = ry - t1 * sy
                    ez = rz - t0 * h - t1 * sz
                    err = ex * ex + ey * ey + ez * ez
                    if err < best_err:
                        best_err = err
                        xi1, xi2 = t0, t1
    return xi1, xi2


@njit(cache=True, inline="always", error_model="numpy")
def local_pair(Cx, Cy, Cz, R00, R01, R02, R10, R11, R12, R20, R21, R22, a0, a1, a2, hh,
               p0x, p0y, p0z, p1x, p1y, p1z):
    """The capsule in the elliptical capsule's frame: ``(cx, cy, cz, sx, sy, sz, h, mwx, mwy, mwz, swx,
    swy, swz)`` with ``c = -m`` and ``s`` local, ``h`` the half-length, ``mw``, ``sw`` the world centre and
    half-vector of the capsule."""
    mwx = 0.5 * (p0x + p1x)
    mwy = 0.5 * (p0y + p1y)
    mwz = 0.5 * (p0z + p1z)
    swx = 0.5 * (p1x - p0x)
    swy = 0.5 * (p1y - p0y)
    swz = 0.5 * (p1z - p0z)
    dx, dy, dz = mwx - Cx, mwy - Cy, mwz - Cz
    cx = -(R00 * dx + R10 * dy + R20 * dz)
    cy = -(R01 * dx + R11 * dy + R21 * dz)
    cz = -(R02 * dx + R12 * dy + R22 * dz)
    sx = R00 * swx + R10 * swy + R20 * swz
    sy = R01 * swx + R11 * swy + R21 * swz
    sz = R02 * swx + R12 * swy + R22 * swz
    # Segments shorter than 1e-140 of the ellipsoid are points (the body moves by less than that),
    # which keeps 1 / h and 1 / |s|^2 finite.
    emax = max(a0, a1, a2)
    if not (hh > TINY_SEGMENT * emax):
        hh = 0.0
    if not (max(abs(sx), abs(sy), abs(sz)) > TINY_SEGMENT * emax):
        sx = sy = sz = 0.0
    return cx, cy, cz, sx, sy, sz, hh, mwx, mwy, mwz, swx, swy, swz


@njit(cache=True, inline="always", error_model="numpy")
def world_result(Cx, Cy, Cz, R00, R01, R02, R10, R11, R12, R20, R21, R22, a0, a1, a2, hh,
                 mwx, mwy, mwz, swx, swy, swz, rr, hv, u0, u1, u2, xi1, xi2):
    """``(distance, nx, ny, nz, pax, pay, paz, pbx, pby, pbz)`` in the world frame from the solution
    ``H``, ``u``, ``xi`` (see :func:`ec_round_pair`)."""
    qx, qy, qz = _support_point(u0, u1, u2, a0, a1, a2)
    qz += xi1 * hh
    nx = R00 * u0 + R01 * u1 + R02 * u2
    ny = R10 * u0 + R11 * u1 + R12 * u2
    nz = R20 * u0 + R21 * u1 + R22 * u2
    return (-hv, nx, ny, nz,
            Cx + R00 * qx + R01 * qy + R02 * qz, Cy + R10 * qx + R11 * qy + R12 * qz, Cz + R20 * qx + R21 * qy + R22 * qz,
            mwx - xi2 * swx - rr * nx, mwy - xi2 * swy - rr * ny, mwz - xi2 * swz - rr * nz)


@njit(cache=True, inline="always", error_model="numpy")
def ec_round_pair(Cx, Cy, Cz, R00, R01, R02, R10, R11, R12, R20, R21, R22, a0, a1, a2, hh,
                  p0x, p0y, p0z, p1x, p1y, p1z, rr):
    """Elliptical capsule (centre ``C``, rotation ``R``, semi-axes ``a``, half-length ``hh``) against
    the capsule ``p0``-``p1`` of radius ``rr``, world frame, on scalars.

    Returns ``(distance, nx, ny, nz, pax, pay, paz, pbx, pby, pbz)``: the normal from the elliptical
    capsule to the capsule, the witness on the elliptical capsule and on the capsule.
    """
    cx, cy, cz, sx, sy, sz, hh, mwx, mwy, mwz, swx, swy, swz = local_pair(
        Cx, Cy, Cz, R00, R01, R02, R10, R11, R12, R20, R21, R22, a0, a1, a2, hh, p0x, p0y, p0z, p1x, p1y, p1z)
    ok, hv, u0, u1, u2, xi1, xi2 = fast_solve(cx, cy, cz, rr, a0, a1, a2, hh, sx, sy, sz)
    if not ok:
        hv, u0, u1, u2, xi1, xi2 = exhaustive_solve(cx, cy, cz, rr, a0, a1, a2, hh, sx, sy, sz)
    return world_result(Cx, Cy, Cz, R00, R01, R02, R10, R11, R12, R20, R21, R22, a0, a1, a2, hh,
                        mwx, mwy, mwz, swx, swy, swz, rr, hv, u0, u1, u2, xi1, xi2)


@njit(cache=True, inline="always", error_model="numpy")
def _ec_round_row(C, R, D, h, P0, P1, r, sg, dist, pa, pb, normal, i):
    """Row ``i`` of :func:`ec_round_rows` (``sg`` multiplies the written normal)."""
    d, nx, ny, nz, pax, pay, paz, pbx, pby, pbz = ec_round_pair(
        C[i, 0], C[i, 1], C[i, 2], R[i, 0, 0], R[i, 0, 1], R[i, 0, 2], R[i, 1, 0], R[i, 1, 1],
        R[i, 1, 2], R[i, 2, 0], R[i, 2, 1], R[i, 2, 2], D[i, 0], D[i, 1], D[i, 2], h[i],
        P0[i, 0], P0[i, 1], P0[i, 2], P1[i, 0], P1[i, 1], P1[i, 2], r[i])
    dist[i] = d
    normal[i, 0], normal[i, 1], normal[i, 2] = sg * nx, sg * ny, sg * nz
    pa[i, 0], pa[i, 1], pa[i, 2] = pax, pay, paz
    pb[i, 0], pb[i, 1], pb[i, 2] = pbx, pby, pbz


@njit(cache=True, error_model="numpy")
def ec_round_rows(C, R, D, h, P0, P1, r, flip, dist, pa, pb, normal):
    """:func:`ec_round_pair` over N rows, row by row: the reference the blocked batch
    (:func:`one_ellipsoid_block.ec_round_batch`) is tested against. A sphere is a capsule with
    ``P0 = P1``, an ellipsoid has ``h = 0``; ``pa`` receives the elliptical capsule's witness, ``pb``
    the capsule's; ``flip`` negates the written normal (for pairs whose first shape is the capsule)."""
    sg = -1.0 if flip else 1.0
    for i in range(dist.shape[0]):
        _ec_round_row(C, R, D, h, P0, P1, r, sg, dist, pa, pb, normal, i)
