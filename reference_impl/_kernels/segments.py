"""Closest points between segments (and points), the exact core of every circular-capsule pair.

A capsule is a segment swept by a ball, so capsule-capsule, sphere-capsule and sphere-sphere signed
distances are ``dist(segment, segment) - r1 - r2`` exactly, penetration included. The segment-segment
closest points follow Ericson, *Real-Time Collision Detection*, section 5.1.9, including its branch
for (near-)parallel segments, where the witness is not unique and any pair of closest points is
returned. Everything here is allocation-free scalar code compiled by numba.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .vec import clamp, dot3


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
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = dot3(d1, d1)
    e = dot3(d2, d2)
    f = dot3(d2, r)
    scale = max(a, e, 1e-300)
    tiny = 1e-30 * scale
    if a <= tiny and e <= tiny:
        s = 0.0
        t = 0.0
    elif a <= tiny:
        s = 0.0
        t = clamp(f / e, 0.0, 1.0)
    else:
        c = dot3(d1, r)
        if e <= tiny:
            t = 0.0
            s = clamp(-c / a, 0.0, 1.0)
        else:
            b = dot3(d1, d2)
            denom = a * e - b * b
            # Parallel (denom ~ 0): any s works; Ericson picks s = 0 and lets t follow.
            if denom > 1e-14 * a * e:
                s = clamp((b * f - c * e) / denom, 0.0, 1.0)
            else:
                s = 0.0
            tnom = b * s + f
            if tnom < 0.0:
                t = 0.0
                s = clamp(-c / a, 0.0, 1.0)
            elif tnom > e:
                t = 1.0
                s = clamp((b - c) / a, 0.0, 1.0)
            else:
                t = tnom / e
    for i in range(3):
        out1[i] = p1[i] + s * d1[i]
        out2[i] = p2[i] + t * d2[i]
    dx = out2[0] - out1[0]
    dy = out2[1] - out1[1]
    dz = out2[2] - out1[2]
    return np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def any_perpendicular(v, out):
    """A unit vector perpendicular to ``v`` (any unit vector if ``v`` is zero)."""
    ax = abs(v[0])
    ay = abs(v[1])
    az = abs(v[2])
    if ax <= ay and ax <= az:
        out[0], out[1], out[2] = 0.0, -v[2], v[1]
    elif ay <= az:
        out[0], out[1], out[2] = -v[2], 0.0, v[0]
    else:
        out[0], out[1], out[2] = -v[1], v[0], 0.0
    n = np.sqrt(dot3(out, out))
    if n == 0.0:
        out[0], out[1], out[2] = 1.0, 0.0, 0.0
    else:
        for i in range(3):
            out[i] /= n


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
    c1 = np.empty(3)
    c2 = np.empty(3)
    dist = closest_segment_segment(a1, b1, a2, b2, c1, c2)
    if dist > 1e-300:
        for i in range(3):
            normal[i] = (c2[i] - c1[i]) / dist
    else:
        # Axes touch: the separating translation is perpendicular to both axes.
        d1 = b1 - a1
        d2 = b2 - a2
        n = np.empty(3)
        n[0] = d1[1] * d2[2] - d1[2] * d2[1]
        n[1] = d1[2] * d2[0] - d1[0] * d2[2]
        n[2] = d1[0] * d2[1] - d1[1] * d2[0]
        nn = np.sqrt(dot3(n, n))
        if nn > 1e-12 * np.sqrt(dot3(d1, d1) * dot3(d2, d2)) and nn > 0.0:
            for i in range(3):
                normal[i] = n[i] / nn
        elif dot3(d1, d1) >= dot3(d2, d2):
            any_perpendicular(d1, normal)
        else:
            any_perpendicular(d2, normal)
    for i in range(3):
        pa[i] = c1[i] + r1 * normal[i]
        pb[i] = c2[i] - r2 * normal[i]
    return dist - r1 - r2
