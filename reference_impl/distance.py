"""Exact signed distance between the body model's primitives.

Round pairs (spheres, capsules) are segment-segment closest points; pairs with one ellipsoid or
elliptical capsule use the support-function identity ``sd = -min_u H(u)`` with a certified fast
path and an exhaustive enumeration (:mod:`one_ellipsoid`); pairs with two use certified Newton
paths and a branch and bound as fallback (:mod:`two_ellipsoid`, :mod:`support`). The methods and
their derivations are in ``docs/kernels.md``. All lengths are metres.

Entry points: :func:`signed_distance` (two shapes or two equal batches of one kind each, with an
optional preallocated result ``out=``), :func:`signed_distance_packed` (pre-packed batches of mixed
kinds, :func:`pack` / :func:`pack_posed`) and :func:`signed_distance_indexed` (pairs of rows of one
packed array of volumes, :func:`pack_volumes`).
"""

from __future__ import annotations

import numpy as np

from ._check import check_indices, check_packed, check_volumes
from ._kernels import one_ellipsoid_block, pairs, segments
from ._kernels.pairs import N_COLUMNS, batch_signed_distance, pairs_indexed
from .result import DistanceResult
from .shapes import Capsule, Ellipsoid, EllipticalCapsule, Shape, Sphere

__all__ = ["signed_distance", "signed_distance_packed", "signed_distance_indexed", "pack", "pack_volumes",
           "empty_result", "pack_posed"]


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
    if isinstance(shape, Sphere):
        return (arrays["center"], arrays["radius"], np.zeros(n, bool), _identities(n), np.ones((n, 3)),
                np.zeros((n, 3)))
    if isinstance(shape, Capsule):
        a, b = arrays["a"], arrays["b"]
        return (0.5 * (a + b), arrays["radius"], np.zeros(n, bool), _identities(n), np.ones((n, 3)),
                0.5 * (b - a))
    if isinstance(shape, Ellipsoid):
        return (arrays["center"], np.zeros(n), np.ones(n, bool), arrays["rotation"], arrays["semi_axes"],
                np.zeros((n, 3)))
    if isinstance(shape, EllipticalCapsule):
        R = arrays["rotation"]
        return (arrays["center"], np.zeros(n), np.ones(n, bool), R, arrays["semi_axes"],
                arrays["half_length"][:, None] * R[:, :, 2])
    raise ValueError(f"signed_distance: unsupported shape type {type(shape).__name__}")


def _identities(n: int) -> np.ndarray:
    """``n`` identity rotations (a broadcast view: no memory per row)."""
    return np.broadcast_to(np.eye(3), (n, 3, 3))


def pack_posed(center, rotation, semi_axes, half_length, radius, elliptic, segment) -> tuple[np.ndarray, ...]:
    """:func:`pack` of posed volumes given as arrays, for callers that pose a fixed set of volumes many times.

    Parameters
    ----------
    center : array, shape (..., V, 3)
        Centres (a capsule's: the midpoint of its axis), metres.
    rotation : array, shape (..., V, 3, 3)
        Orientations; an elliptical capsule's or capsule's segment lies along ``rotation[..., :, 2]``.
    semi_axes : array, shape (V, 3) or (..., V, 3)
        Semi-axes of the elliptic volumes, metres (ignored elsewhere).
    half_length : array, shape (V,) or (..., V)
        Half-length of each capsule's or elliptical capsule's segment, metres (ignored for the others).
    radius : array, shape (V,) or (..., V)
        Radius of the spheres and capsules, metres (ignored for elliptic volumes; NaN allowed there).
    elliptic, segment : bool arrays, shape (V,)
        Which volumes are ellipsoids or elliptical capsules, and which have a segment (capsules and
        elliptical capsules).

    Returns
    -------
    tuple of arrays
        ``(center, ball_radius, has_ellipsoid, rotation, semi_axes, half_vector)`` with leading
        dimensions ``(..., V)``, as :func:`pack` returns them (rows of a non-elliptic volume carry
        its rotation and unit semi-axes, which the kernels do not read).
    """
    elliptic = np.asarray(elliptic, dtype=bool)
    segment = np.asarray(segment, dtype=bool)
    center = np.asarray(center, dtype=np.float64)
    rotation = np.asarray(rotation, dtype=np.float64)
    lead = center.shape[:-1]
    if center.shape[-1:] != (3,) or rotation.shape != lead + (3, 3) or elliptic.shape != lead[-1:] \
            or segment.shape != elliptic.shape:
        raise ValueError(f"pack_posed: expected center (..., V, 3), rotation (..., V, 3, 3) and flags (V,), got "
                         f"{center.shape}, {rotation.shape}, {elliptic.shape}, {segment.shape}")
    half = np.where(segment[:, None], np.asarray(half_length, dtype=np.float64)[..., None] * rotation[..., :, 2], 0.0)
    ball = np.where(elliptic, 0.0, np.nan_to_num(np.asarray(radius, dtype=np.float64)))
    semi = np.where(elliptic[:, None], semi_axes, 1.0)
    return (center, np.broadcast_to(ball, lead), np.broadcast_to(elliptic, lead), rotation,
            np.broadcast_to(semi, lead + (3,)), half)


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


def kernel_arrays(arrays) -> list[np.ndarray]:
    """C-contiguous read-only views of kernel inputs (no copy when already C-contiguous).

    numba compiles one specialisation per argument type, and writability is part of an array's type:
    every caller of a kernel hands it read-only arrays, so each kernel compiles once (the shapes' own
    arrays are read-only; a packed batch built by the caller usually is not).
    """
    views = []
    for x in arrays:
        if isinstance(x, np.ndarray) and x.flags.c_contiguous and not x.flags.writeable:
            views.append(x)  # a shape's own array: already what the kernels take
            continue
        v = np.ascontiguousarray(x).view()
        v.setflags(write=False)
        views.append(v)
    return views


def _zeros_readonly(n: int) -> np.ndarray:
    """Half-lengths of ellipsoids: read-only like the shapes' own arrays, so that ellipsoids and
    elliptical capsules reach a kernel with the same numba types (one compilation, not two)."""
    h = np.zeros(n)
    h.setflags(write=False)
    return h


def _elliptic(shape: Shape) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Centre, rotation, semi-axes and half-length (0 for an ellipsoid), no copies."""
    arrays = shape.arrays()
    h = arrays["half_length"] if isinstance(shape, EllipticalCapsule) else _zeros_readonly(len(shape))
    return arrays["center"], arrays["rotation"], arrays["semi_axes"], h


_ROUND = (Sphere, Capsule)
_ELLIPTIC = (Ellipsoid, EllipticalCapsule)


def _check_out(out, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The arrays of a caller's ``out=`` result, checked to be writeable float64 of the batch's shapes."""
    if not isinstance(out, DistanceResult):
        raise ValueError(f"signed_distance: out must be a DistanceResult, got {type(out).__name__}")
    arrays = tuple(out)
    for name, array, shape in zip(DistanceResult._fields, arrays, ((n,), (n, 3), (n, 3), (n, 3)), strict=True):
        if not isinstance(array, np.ndarray) or array.dtype != np.float64 or array.shape != shape:
            got = f"{array.dtype} {array.shape}" if isinstance(array, np.ndarray) else type(array).__name__
            raise ValueError(f"signed_distance: out.{name} must be a float64 array of shape {shape}, got {got}")
        if not (array.flags.writeable and array.flags.c_contiguous):
            raise ValueError(f"signed_distance: out.{name} must be writeable and C-contiguous")
    if any(np.may_share_memory(a, b) for i, a in enumerate(arrays) for b in arrays[i + 1:]):
        raise ValueError("signed_distance: the arrays of out must not overlap")
    return arrays


def empty_result(n: int) -> DistanceResult:
    """An uninitialised batch result of ``n`` pairs, for :func:`signed_distance`'s ``out=``.

    Returns
    -------
    DistanceResult
        ``distance`` (n,), ``point_a``, ``point_b``, ``normal`` (n, 3), float64 (metres).
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"empty_result: n must be a non-negative integer, got {n!r}")
    return DistanceResult(np.empty(n), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)))


def signed_distance(A: Shape, B: Shape, *, parallel: bool = False, out: DistanceResult | None = None) -> DistanceResult:
    """Exact signed distance between two shapes or two equal-size batches.

    Parameters
    ----------
    A, B : Sphere, Capsule, Ellipsoid or EllipticalCapsule
        Single shapes or batches of N; a single shape broadcasts against a batch.
    parallel : bool
        Spread a batch over all cores (numba ``prange``; the first call compiles the parallel
        kernels). Results are identical to the single-threaded ones.
    out : DistanceResult, optional
        Arrays to write a batch's result into (``distance`` (N,), the others (N, 3), float64,
        writeable, C-contiguous; e.g. from :func:`empty_result`), returned as the result. For
        callers that repeat the call: fresh output arrays of a large batch cost about as much as
        the capsule-capsule kernel itself (the first touch of their pages).

    Returns
    -------
    DistanceResult
        ``distance`` (float or (N,)), ``point_a``, ``point_b``, ``normal`` ((3,) or (N, 3)), metres.
        ``distance < 0`` is minus the translational penetration depth.
    """
    A, B, batched = _broadcast_pair(A, B)
    n = len(A)
    if out is not None:
        if not batched:
            raise ValueError("signed_distance: out is for batches; a single pair returns fresh values")
        dist, pa, pb, normal = _check_out(out, n)
    else:
        dist = np.empty(n)
        pa = np.empty((n, 3))
        pb = np.empty((n, 3))
        normal = np.empty((n, 3))
    par = bool(parallel) and n > 1
    if isinstance(A, Sphere) and isinstance(B, Sphere):
        a, b = A.arrays(), B.arrays()
        kernel = segments.sphere_sphere_batch_parallel if par else segments.sphere_sphere_batch
        kernel(a["center"], a["radius"], b["center"], b["radius"], dist, pa, pb, normal)
    elif isinstance(A, _ROUND) and isinstance(B, _ROUND) and (isinstance(A, Sphere) or isinstance(B, Sphere)):
        S, C = (A, B) if isinstance(A, Sphere) else (B, A)
        s, c = S.arrays(), C.arrays()
        kernel = segments.sphere_capsule_batch_parallel if par else segments.sphere_capsule_batch
        flip = S is B
        kernel(s["center"], s["radius"], c["a"], c["b"], c["radius"], flip, dist, pb if flip else pa,
               pa if flip else pb, normal)
    elif isinstance(A, Capsule) and isinstance(B, Capsule):
        kernel = segments.capsule_capsule_batch_parallel if par else segments.capsule_capsule_batch
        kernel(*_round(A), *_round(B), dist, pa, pb, normal)
    elif isinstance(A, _ELLIPTIC) != isinstance(B, _ELLIPTIC):
        kernel = one_ellipsoid_block.ec_round_batch_parallel if par else one_ellipsoid_block.ec_round_batch
        if isinstance(A, _ELLIPTIC):
            kernel(*_elliptic(A), *_round(B), False, dist, pa, pb, normal)
        else:
            kernel(*_elliptic(B), *_round(A), True, dist, pb, pa, normal)
    elif not par:
        pairs.elliptic_batch(*_elliptic(A), *_elliptic(B), dist, pa, pb, normal)
    else:
        pairs.batch_signed_distance_parallel(*kernel_arrays(pack(A)), *kernel_arrays(pack(B)), dist, pa, pb, normal)
    if out is not None:
        return out
    if batched:
        return DistanceResult(dist, pa, pb, normal)
    return DistanceResult(float(dist[0]), pa[0], pb[0], normal[0])


def signed_distance_packed(packed_a, packed_b):
    """Exact signed distance of pre-packed batches (see :func:`pack`).

    For callers that build many small batches from trusted geometry without building shapes (the
    dance runner evaluates a posture's pairs thousands of times). The arrays' number, shapes, types
    and lengths are checked; their rows are checked (finite, in the magnitude domain, positive
    sizes, orthonormal rotations) when a distance comes out non-finite, so that a NaN or inf in the
    input raises ``ValueError`` naming its row. Everything else should use :func:`signed_distance`.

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
    pA = check_packed("packed_a", packed_a, rows=False)
    pB = check_packed("packed_b", packed_b, rows=False)
    if len(pA[0]) != len(pB[0]):
        raise ValueError(f"signed_distance_packed: mismatched batch sizes (A has N={len(pA[0])}, B has N={len(pB[0])})")
    n = len(pA[0])
    dist = np.empty(n)
    pa = np.empty((n, 3))
    pb = np.empty((n, 3))
    normal = np.empty((n, 3))
    batch_signed_distance(*kernel_arrays(pA), *kernel_arrays(pB), dist, pa, pb, normal)
    if not np.isfinite(dist).all():  # a bad row (NaN, inf, ...) shows here: say which one
        check_packed("packed_a", pA)
        check_packed("packed_b", pB)
    return DistanceResult(dist, pa, pb, normal)


def pack_volumes(*shapes: Shape) -> np.ndarray:
    """Pack shapes of any kinds (single shapes or batches) into one array of volumes, in order.

    Row layout (``N_COLUMNS = 21``): centre (3), ball radius, has-ellipsoid flag (0/1), rotation (9,
    row-major), semi-axes (3), segment half-vector (3), half-length of an elliptical capsule.

    Returns
    -------
    volumes : array, shape (V, 21)
        For :func:`signed_distance_indexed`; V is the total number of shapes.
    """
    blocks = []
    for k, shape in enumerate(shapes):
        if not isinstance(shape, Shape):
            raise ValueError(f"pack_volumes: argument {k} must be a Sphere, Capsule, Ellipsoid or "
                             f"EllipticalCapsule, got {type(shape).__name__}")
        center, radius, ellipsoid, rotation, semi_axes, half_vector = pack(shape)
        n = len(shape)
        block = np.empty((n, N_COLUMNS))
        block[:, 0:3] = center
        block[:, 3] = radius
        block[:, 4] = ellipsoid
        block[:, 5:14] = np.reshape(rotation, (n, 9))
        block[:, 14:17] = semi_axes
        block[:, 17:20] = half_vector
        block[:, 20] = shape.arrays()["half_length"] if isinstance(shape, EllipticalCapsule) else 0.0
        blocks.append(block)
    if not blocks:
        return np.empty((0, N_COLUMNS))
    return np.concatenate(blocks)


def signed_distance_indexed(volumes: np.ndarray, ia, ib) -> DistanceResult:
    """Exact signed distance of the pairs ``(volumes[ia[k]], volumes[ib[k]])`` in one call.

    Parameters
    ----------
    volumes : array, shape (V, 21)
        From :func:`pack_volumes` (or built the same way, e.g. from posed kinematics).
    ia, ib : int array-like, shape (P,)
        Row indices of A and B of each pair (integers within ``0..V-1``; anything else raises
        ``ValueError``). The volumes are trusted geometry; their rows are checked (finite, in the
        magnitude domain, positive sizes, orthonormal rotations) when a distance comes out
        non-finite, so that a NaN or inf raises ``ValueError`` naming its row.

    Returns
    -------
    DistanceResult
        ``distance`` of shape (P,), ``point_a``, ``point_b``, ``normal`` of shape (P, 3) (views into
        one (P, 10) result array).
    """
    V = np.ascontiguousarray(volumes, dtype=np.float64)
    if V.ndim != 2 or V.shape[1] != N_COLUMNS:
        raise ValueError(f"signed_distance_indexed: volumes must have shape (V, {N_COLUMNS}), got {V.shape}")
    ia = check_indices("ia", ia)
    ib = check_indices("ib", ib)
    if ia.ndim != 1 or ia.shape != ib.shape:
        raise ValueError(f"signed_distance_indexed: ia and ib must be 1-D of equal length, got {ia.shape}, {ib.shape}")
    out = np.empty((len(ia), 10))
    bad = pairs_indexed(V, ia, ib, out)
    if bad >= 0:
        raise ValueError(f"signed_distance_indexed: pair {bad} indexes ({ia[bad]}, {ib[bad]}) outside 0..{len(V) - 1}")
    if not np.isfinite(out[:, 0]).all():  # a bad volume (NaN, inf, ...) shows here: say which one
        check_volumes(V)
    return DistanceResult(out[:, 0], out[:, 4:7], out[:, 7:10], out[:, 1:4])
