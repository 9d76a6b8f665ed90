"""The paper-faithful variant: Dube & Tapson's distance computation, eqs (1)-(12), as written.

Its deviations from :func:`reference_impl.signed_distance` are results the suite measures, not
bugs to fix: circular capsule pairs use the common normal and end-point distances of eqs (1)-(4)
(exact for segments); an ellipsoid or elliptical capsule against a capsule uses the turning point
of eq (8), which minimises the ellipse's affine metric rather than the Euclidean distance, so it
over-estimates the gap unless ``a = b`` or the line is parallel to an ellipse axis. Pairs of two
elliptic volumes raise :class:`NotImplementedError`. The readings chosen where the paper is silent
are listed in ``docs/kernels.md``. Lengths are metres; the result type and sign convention are
those of :func:`reference_impl.signed_distance`.
"""

from __future__ import annotations

import numpy as np

from ._check import check_packed
from ._kernels.paper_block import paper_ec_capsule_batch
from ._kernels.paper_kernels import paper_capsule_batch
from .distance import _broadcast_pair, _elliptic, _round, kernel_arrays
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
    contiguous = kernel_arrays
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
