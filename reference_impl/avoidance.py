"""The paper's collision-avoidance law (eqs 13-15) and joining function (eq 16), plus our variant.

These are the laws themselves, free of any robot model: the caller (``scabench.motion.dance``) decides
which joint each one adjusts and in which direction "away" lies.

Units follow the paper: the distance ``d`` enters eqs (13), (15) and (16) in **centimetres**; the
functions here take metres and convert. Eq (14) as printed, ``sqrt(p_c - p_S) / l``, is read as the
normalised lever arm ``|p_c - p_S| / l`` (a square root of a vector is undefined; the text says
"the distance ... of the collision point from the joint").
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "PAPER_THRESHOLD_M",
    "PAPER_FACTOR",
    "lever_ratio",
    "avoidance_angle",
    "joining_angle",
    "blended_joining_angle",
]

#: Eq (16): the joining function acts for 0 < d < d_t = 2 cm (the paper's value).
PAPER_THRESHOLD_M = 0.02
#: Eq (16): the factor f = 2.5 (the paper's empirical value).
PAPER_FACTOR = 2.5

_CM = 100.0


def lever_ratio(p_c, p_s, length):
    """Eq (14), read as ``d_S = |p_c - p_S| / l``.

    Parameters
    ----------
    p_c : array, shape (..., 3)
        Collision point on the moving segment.
    p_s : array, shape (..., 3)
        Position of the joint that moves it (glenohumeral or hip).
    length : float or array, shape (...)
        Length of the segment.

    Returns
    -------
    d_s : float or array, shape (...)
        Clipped below at 1e-3 so that a collision point at the joint itself stays finite.
    """
    d = np.linalg.norm(np.asarray(p_c, float) - np.asarray(p_s, float), axis=-1) / np.asarray(length, float)
    return np.maximum(d, 1e-3)


def avoidance_angle(distance_m, d_s, theta_col):
    """Magnitude of the correction of eqs (13) and (15): ``theta_col * (|d| + 1) / d_S``, d in cm.

    Parameters
    ----------
    distance_m : float or array
        Collision distance in metres (the law is applied where it is <= 0).
    d_s : float or array
        Lever ratio from :func:`lever_ratio`.
    theta_col : float
        Collision-avoidance angle in radians (a parameter the paper does not give).

    Returns
    -------
    angle : float or array
        Non-negative; the caller subtracts it from the abduction angle (eq 13) or adds it to the
        rotation / knee angle (eq 15), in whichever sense moves the segment away.
    """
    return theta_col * (np.abs(np.asarray(distance_m) * _CM) + 1.0) / d_s


def joining_angle(distance_m, theta_col, threshold_m=PAPER_THRESHOLD_M, factor=PAPER_FACTOR, two_sided=False):
    """Eq (16): ``theta_col * (f - |d|)`` for 0 < d < d_t (d in cm), zero elsewhere.

    As written it jumps by ``theta_col * (f - d_t)`` at ``d = d_t`` (0.5 theta_col with the paper's
    values); :func:`blended_joining_angle` is our continuous alternative. With ``two_sided`` the
    band is |d| < d_t, penetration included (the reading suggested by the |d| of eq 16).

    Parameters
    ----------
    distance_m : float or array
        Distance in metres.
    theta_col : float
    threshold_m : float
        d_t in metres.
    factor : float
        f (in centimetres, as the paper uses it).
    two_sided : bool
        Band |d| < d_t instead of 0 < d < d_t.

    Returns
    -------
    angle : float or array
        Non-negative correction, applied away from the collision.
    """
    d = np.asarray(distance_m, float)
    active = (np.abs(d) < threshold_m) if two_sided else ((d > 0.0) & (d < threshold_m))
    return np.where(active, theta_col * (factor - np.abs(d) * _CM), 0.0)


def blended_joining_angle(distance_m, at_contact, threshold_m=PAPER_THRESHOLD_M):
    """Our variant of eq (16): continuous at both ends of the band.

    A smoothstep from ``at_contact`` (the avoidance correction the law would apply at d = 0) down to
    zero at ``d = d_t``, so the joint angle is continuous where avoidance starts and where the band
    ends, with zero slope at d_t.

    Parameters
    ----------
    distance_m : float or array
        Distance in metres.
    at_contact : float or array
        Correction at d = 0 (e.g. ``avoidance_angle(0, d_s, theta_col)``).
    threshold_m : float

    Returns
    -------
    angle : float or array
    """
    d = np.asarray(distance_m, float)
    x = np.clip(d / threshold_m, 0.0, 1.0)
    weight = 1.0 - x * x * (3.0 - 2.0 * x)
    return np.where(d > 0.0, at_contact * weight, 0.0)
