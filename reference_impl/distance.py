"""Exact signed distance between the body model's primitives.

The algorithm of each pair type (see the kernel modules for the derivations):

================================  ====================================================================
pair                              method
================================  ====================================================================
sphere-sphere, sphere-capsule,    segment-segment closest points (Ericson 5.1.9, parallel branch);
capsule-capsule                   ``sd = dist(axis, axis) - r1 - r2`` is exact, penetration included
ellipsoid or elliptical capsule   support-function identity ``sd = -min_u H(u)``; every critical
vs sphere or capsule              direction of every stratum (open regions, kink circles, their
                                  intersections) is enumerated from the secular equation of a point
                                  against an ellipsoid or an ellipse, each root bracketed and bisected
                                  to the last bit: exact and global, no starting guess
ellipsoid / elliptical capsule    same identity; regions by safeguarded Riemannian Newton from the
vs ellipsoid / elliptical capsule critical directions of the one-ellipsoid relaxations, kink circles
                                  by dense sampling refined by golden-section search
================================  ====================================================================

Capsules and elliptical capsules enter through the exact Minkowski reductions ``capsule = segment
(+) ball`` and ``elliptical capsule = ellipsoid (+) segment``, so penetration depth is handled by the
same identity as separation.
"""

from __future__ import annotations

import numpy as np

from ._kernels.pairs import batch_signed_distance
from ._kernels.segments import capsule_capsule_batch, sphere_capsule_batch, sphere_sphere_batch
from .result import DistanceResult
from .shapes import Capsule, Ellipsoid, EllipticalCapsule, Shape, Sphere

__all__ = ["signed_distance", "pack"]


def pack(shape: Shape) -> tuple[np.ndarray, ...]:
    """The kernel representation of a (batch of) shape(s).

    Returns
    -------
    center : array, shape (N, 3)
    ball_radius : array, shape (N,)
    has_ellipsoid : array of bool, shape (N,)
    rotation : array, shape (N, 3, 3)
    semi_axes : array, shape (N, 3)
    half_vector : array, shape (N, 3)
        Half of the segment swept by the shape (zero for none).
    """
    arrays = shape.arrays()
    n = len(shape)
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    ones = np.ones((n, 3))
    if isinstance(shape, Sphere):
        return (arrays["center"], arrays["radius"], np.zeros(n, bool), eye, ones, np.zeros((n, 3)))
    if isinstance(shape, Capsule):
        a, b = arrays["a"], arrays["b"]
        return (0.5 * (a + b), arrays["radius"], np.zeros(n, bool), eye, ones, 0.5 * (b - a))
    if isinstance(shape, Ellipsoid):
        return (arrays["center"], np.zeros(n), np.ones(n, bool), arrays["rotation"], arrays["semi_axes"],
                np.zeros((n, 3)))
    if isinstance(shape, EllipticalCapsule):
        R = arrays["rotation"]
        return (arrays["center"], np.zeros(n), np.ones(n, bool), R, arrays["semi_axes"],
                arrays["half_length"][:, None] * R[:, :, 2])
    raise ValueError(f"signed_distance: unsupported shape type {type(shape).__name__}")


def _broadcast_pair(A: Shape, B: Shape) -> tuple[Shape, Shape, bool]:
    for name, shape in (("A", A), ("B", B)):
        if not isinstance(shape, Shape):
            raise ValueError(f"signed_distance: {name} must be a Sphere, Capsule, Ellipsoid or EllipticalCapsule, "
                             f"got {type(shape).__name__}")
    if A.batched and B.batched and len(A) != len(B):
        raise ValueError(f"signed_distance: mismatched batch sizes (A has N={len(A)}, B has N={len(B)})")
    batched = A.batched or B.batched
    n = len(A) if A.batched else len(B)
    return A.as_batch(n), B.as_batch(n), batched


def _round(shape: Shape) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Segment end points and radius of a sphere (zero-length segment) or capsule, no copies."""
    arrays = shape.arrays()
    if isinstance(shape, Sphere):
        return arrays["center"], arrays["center"], arrays["radius"]
    return arrays["a"], arrays["b"], arrays["radius"]


def signed_distance(A: Shape, B: Shape) -> DistanceResult:
    """Exact signed distance between two shapes or two equal-size batches.

    Parameters
    ----------
    A, B : Sphere, Capsule, Ellipsoid or EllipticalCapsule
        Single shapes or batches of N; a single shape broadcasts against a batch.

    Returns
    -------
    DistanceResult
        ``distance`` (float or (N,)), ``point_a``, ``point_b``, ``normal`` ((3,) or (N, 3)).
        ``distance < 0`` is minus the translational penetration depth.
    """
    A, B, batched = _broadcast_pair(A, B)
    n = len(A)
    dist = np.empty(n)
    pa = np.empty((n, 3))
    pb = np.empty((n, 3))
    normal = np.empty((n, 3))
    if isinstance(A, Sphere) and isinstance(B, Sphere):
        a, b = A.arrays(), B.arrays()
        sphere_sphere_batch(a["center"], a["radius"], b["center"], b["radius"], dist, pa, pb, normal)
    elif isinstance(A, Sphere) and isinstance(B, Capsule):
        a, b = A.arrays(), B.arrays()
        sphere_capsule_batch(a["center"], a["radius"], b["a"], b["b"], b["radius"], False, dist, pa, pb, normal)
    elif isinstance(A, Capsule) and isinstance(B, Sphere):
        a, b = A.arrays(), B.arrays()
        sphere_capsule_batch(b["center"], b["radius"], a["a"], a["b"], a["radius"], True, dist, pb, pa, normal)
    elif isinstance(A, Capsule) and isinstance(B, Capsule):
        capsule_capsule_batch(*_round(A), *_round(B), dist, pa, pb, normal)
    else:
        pA = [np.ascontiguousarray(x) for x in pack(A)]
        pB = [np.ascontiguousarray(x) for x in pack(B)]
        batch_signed_distance(*pA, *pB, dist, pa, pb, normal)
    if batched:
        return DistanceResult(dist, pa, pb, normal)
    return DistanceResult(float(dist[0]), pa[0], pb[0], normal[0])


def signed_distance_packed(packed_a, packed_b):
    """Exact signed distance of pre-packed batches (see :func:`pack`), skipping shape validation.

    For callers that build many small batches from trusted geometry (the dance runner evaluates
    a posture's pairs thousands of times); everything else should use :func:`signed_distance`.

    Parameters
    ----------
    packed_a, packed_b : tuple of arrays
        ``(center (N, 3), ball_radius (N,), has_ellipsoid (N,), rotation (N, 3, 3), semi_axes (N, 3),
        half_vector (N, 3))`` as returned by :func:`pack`.

    Returns
    -------
    DistanceResult
        Arrays of shape (N,) and (N, 3).
    """
    n = len(packed_a[0])
    dist = np.empty(n)
    pa = np.empty((n, 3))
    pb = np.empty((n, 3))
    normal = np.empty((n, 3))
    pA = [np.ascontiguousarray(x) for x in packed_a]
    pB = [np.ascontiguousarray(x) for x in packed_b]
    batch_signed_distance(*pA, *pB, dist, pa, pb, normal)
    return DistanceResult(dist, pa, pb, normal)
