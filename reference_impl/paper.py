"""The paper-faithful variant: Dube & Tapson's distance computation, eqs (1)-(12), as written.

This module implements the paper's method, not the exact one: its deviations from
:func:`reference_impl.signed_distance` are results the suite measures, not bugs to fix.

Circular capsule pairs (and spheres, as zero-length capsules)
    The common-normal point of eqs (1)-(3) and the point-line distance of eq (4), plus "the
    distance between the capsule end points" and "between a capsule end point and a capsule axis".
    This decomposition is exact for segments, so capsule pairs agree with the exact method.

Elliptical capsule (or ellipsoid) against a circular capsule or sphere
    The capsule axis is expressed in the elliptical capsule's frame; its x, y components give the
    line of eqs (5)-(6), eq (7) the quadratic ``F(lambda)`` and eq (8) its turning point
    ``lambda_c = -beta / (2 alpha)``; the closest ellipse point to that critical point comes from the
    largest root of the quartic (9) and eqs (10)-(12). The turning point minimises the ellipse's
    affine metric ``(x/a)^2 + (y/b)^2`` along the line, not the Euclidean distance, so the result
    over-estimates the gap unless ``a = b`` or the line is parallel to an ellipse axis.

Choices where the paper is silent (each is the least surprising reading):

1. ``(u_x, u_y)``: the x, y components of the 3-D unit axis direction, so ``lambda`` is arc length.
2. ``n . n = 0`` (parallel capsule axes): the common normal is skipped; the end-point candidates
   remain. ``alpha = 0`` (limb parallel to the torso axis): the turning point is skipped likewise.
3. Clamping: a turning point or a common-normal foot outside its segment is discarded rather than
   clamped; the end points stand in for it (the paper's "end point" remarks).
4. The cylinder's z-range: the turning point counts for the cylinder only when its z lies within
   ``[-half_length, half_length]``; beyond it the same quadratic is formed in 3-D against the cap
   ellipsoid ("the equations can be adjusted ... between a point in space and an ellipsoid").
5. End points: within the z-range, point-ellipse distance in the cross-section; beyond it,
   point-ellipsoid distance to the cap ellipsoid centred at ``+-half_length``.
6. Points inside: the distance of eq (12) is made negative when the critical point lies inside the
   ellipse (ellipsoid), i.e. ``F(lambda_c) < 0``; this is depth to the nearest cross-section
   boundary, not the translational penetration depth.
7. An ellipsoid is an elliptical capsule with ``half_length = 0``.
8. Pairs the paper does not treat (two ellipsoids or elliptical capsules against each other)
   raise :class:`NotImplementedError`; the harness reports them as unsupported.

The result type and sign convention are those of :func:`reference_impl.signed_distance`.
"""

from __future__ import annotations

import numpy as np

from ._check import check_packed
from ._kernels.paper_block import paper_ec_capsule_batch
from ._kernels.paper_kernels import paper_capsule_batch
from .distance import _broadcast_pair, _elliptic, _round
from .result import DistanceResult
from .shapes import Capsule, Ellipsoid, EllipticalCapsule, Shape, Sphere

__all__ = ["signed_distance", "signed_distance_packed", "supports"]

_ROUND = (Sphere, Capsule)
_ELLIPTIC = (Ellipsoid, EllipticalCapsule)


def supports(kind_a: str, kind_b: str) -> bool:
    """Whether the paper defines a distance for this pair of shape kinds."""
    elliptic = {"ellipsoid", "elliptical_capsule"}
    return not (kind_a in elliptic and kind_b in elliptic)


def signed_distance(A: Shape, B: Shape) -> DistanceResult:
    """Signed distance by the paper's method (eqs 1-12), same conventions as the exact one.

    Parameters
    ----------
    A, B : Sphere, Capsule, Ellipsoid or EllipticalCapsule
        Single shapes or equal-size batches; not both elliptic (see the module docstring).

    Returns
    -------
    DistanceResult

    Raises
    ------
    NotImplementedError
        For ellipsoid / elliptical-capsule pairs, which the paper does not define.
    """
    A, B, batched = _broadcast_pair(A, B)
    n = len(A)
    dist = np.empty(n)
    pa = np.empty((n, 3))
    pb = np.empty((n, 3))
    normal = np.empty((n, 3))
    contiguous = lambda arrays: [np.ascontiguousarray(x) for x in arrays]  # noqa: E731
    if isinstance(A, _ROUND) and isinstance(B, _ROUND):
        paper_capsule_batch(*contiguous(_round(A) + _round(B)), dist, pa, pb, normal)
    elif isinstance(A, _ELLIPTIC) and isinstance(B, _ROUND):
        paper_ec_capsule_batch(*contiguous(_elliptic(A) + _round(B)), dist, pa, pb, normal)
    elif isinstance(A, _ROUND) and isinstance(B, _ELLIPTIC):
        paper_ec_capsule_batch(*contiguous(_elliptic(B) + _round(A)), dist, pb, pa, normal)
        normal = -normal
    else:
        raise NotImplementedError(
            f"the paper defines no distance between {A.kind} and {B.kind}; use reference_impl.signed_distance"
        )
    if batched:
        return DistanceResult(dist, pa, pb, normal)
    return DistanceResult(float(dist[0]), pa[0], pb[0], normal[0])


def signed_distance_packed(packed_a, packed_b) -> DistanceResult:
    """The paper's signed distance of pre-packed batches of mixed kinds (see :func:`reference_impl.pack`).

    The counterpart of :func:`reference_impl.signed_distance_packed` for callers that evaluate many
    rows of trusted geometry: round rows (spheres, capsules) take eqs (1)-(4), rows with one ellipsoid
    or elliptical capsule eqs (5)-(12). An elliptical capsule's half-length is the length of its
    half-vector (which lies along its third axis, as :func:`reference_impl.pack` writes it).

    Parameters
    ----------
    packed_a, packed_b : tuple of arrays
        ``(center (N, 3), ball_radius (N,), has_ellipsoid (N,), rotation (N, 3, 3), semi_axes (N, 3),
        half_vector (N, 3))``, lengths in metres.

    Returns
    -------
    DistanceResult
        Arrays of shape (N,) and (N, 3), metres.

    Raises
    ------
    ValueError
        Malformed arrays, mismatched lengths, or a row whose two volumes are both elliptic (the paper
        defines no distance for it).
    """
    cA, rA, eA, RA, DA, sA = check_packed("packed_a", packed_a, rows=False)
    cB, rB, eB, RB, DB, sB = check_packed("packed_b", packed_b, rows=False)
    if len(cA) != len(cB):
        raise ValueError(f"paper.signed_distance_packed: mismatched batch sizes (A has N={len(cA)}, B has N={len(cB)})")
    both = eA & eB
    if both.any():
        raise ValueError(f"paper.signed_distance_packed: row {int(np.argmax(both))} pairs two elliptic volumes, "
                         "which the paper does not define")
    n = len(cA)
    dist = np.empty(n)
    pa = np.empty((n, 3))
    pb = np.empty((n, 3))
    normal = np.empty((n, 3))
    rnd = ~eA & ~eB
    if rnd.any():
        out = [np.empty(int(rnd.sum()))] + [np.empty((int(rnd.sum()), 3)) for _ in range(3)]
        paper_capsule_batch(cA[rnd] - sA[rnd], cA[rnd] + sA[rnd], rA[rnd], cB[rnd] - sB[rnd], cB[rnd] + sB[rnd],
                            rB[rnd], *out)
        dist[rnd], pa[rnd], pb[rnd], normal[rnd] = out
    for first_elliptic, rows in ((True, eA), (False, eB)):
        if not rows.any():
            continue
        m = int(rows.sum())
        cE, RE, DE, sE, cR, rR, sR = (cA, RA, DA, sA, cB, rB, sB) if first_elliptic else (cB, RB, DB, sB, cA, rA, sA)
        out = [np.empty(m)] + [np.empty((m, 3)) for _ in range(3)]
        paper_ec_capsule_batch(cE[rows], RE[rows], DE[rows], np.linalg.norm(sE[rows], axis=1),
                               cR[rows] - sR[rows], cR[rows] + sR[rows], rR[rows], *out)
        d, p_ell, p_round, n_ell = out
        dist[rows] = d
        if first_elliptic:
            pa[rows], pb[rows], normal[rows] = p_ell, p_round, n_ell
        else:
            pa[rows], pb[rows], normal[rows] = p_round, p_ell, -n_ell
    return DistanceResult(dist, pa, pb, normal)
