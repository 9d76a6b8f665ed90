"""Batch kernels per pair type next to coal's per-call distance on the same pairs, same run.

`make bench` runs these; each benchmark stores ns/pair of the kernel and of coal in extra_info.
"""

import time

import numpy as np
import pytest

import reference_impl as ri

coal = pytest.importorskip("coal")

BATCH = 100_000
#: Two-ellipsoid pairs run the Newton search; a smaller batch keeps a round short.
SLOW_BATCH = 5_000
COAL_SAMPLE = 2_000


def _coal_shape(shape):
    """coal geometry and transform of one of our primitives (None if coal has no such primitive)."""
    T = coal.Transform3s()
    if isinstance(shape, ri.Sphere):
        T.setTranslation(np.asarray(shape.center))
        return coal.Sphere(float(shape.radius)), T
    if isinstance(shape, ri.Capsule):
        a, b = np.asarray(shape.a), np.asarray(shape.b)
        axis = b - a
        length = np.linalg.norm(axis)
        if length == 0:
            T.setTranslation(a)
            return coal.Sphere(float(shape.radius)), T
        z = axis / length
        x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
        x /= np.linalg.norm(x)
        T.setRotation(np.column_stack([x, np.cross(z, x), z]))
        T.setTranslation(0.5 * (a + b))
        return coal.Capsule(float(shape.radius), float(length)), T
    if isinstance(shape, ri.Ellipsoid):
        T.setRotation(np.asarray(shape.rotation))
        T.setTranslation(np.asarray(shape.center))
        return coal.Ellipsoid(*map(float, shape.semi_axes)), T
    return None


def coal_ns_per_pair(A, B, n):
    pairs = [(_coal_shape(A[i]), _coal_shape(B[i])) for i in range(n)]
    if any(p is None or q is None for p, q in pairs):
        return None
    req = coal.DistanceRequest()
    t0 = time.perf_counter()
    for (ga, ta), (gb, tb) in pairs:
        coal.distance(ga, ta, gb, tb, req, coal.DistanceResult())
    return (time.perf_counter() - t0) / n * 1e9


@pytest.mark.parametrize("kind_a,kind_b", ri.PAIR_KINDS, ids=["-".join(p) for p in ri.PAIR_KINDS])
def test_exact_batch(benchmark, pair_batches, kind_a, kind_b):
    n = SLOW_BATCH if kind_a in ("ellipsoid", "elliptical_capsule") else BATCH
    A, B = pair_batches(kind_a, kind_b, n)
    ri.signed_distance(A[:4], B[:4])  # compile before timing
    benchmark.group = f"exact {kind_a}-{kind_b}"
    result = benchmark.pedantic(ri.signed_distance, args=(A, B), rounds=3, iterations=1)
    assert np.all(np.isfinite(result.distance))
    ns = benchmark.stats.stats.median / n * 1e9
    peer = coal_ns_per_pair(A, B, min(COAL_SAMPLE, n))
    benchmark.extra_info.update(
        pairs=n, ns_per_pair=ns, coal_ns_per_pair=peer, speedup_vs_coal=None if peer is None else peer / ns
    )


@pytest.mark.parametrize("kind_a,kind_b", [p for p in ri.PAIR_KINDS if ri.paper.supports(*p)],
                         ids=["-".join(p) for p in ri.PAIR_KINDS if ri.paper.supports(*p)])
def test_paper_batch(benchmark, pair_batches, kind_a, kind_b):
    A, B = pair_batches(kind_a, kind_b, BATCH)
    ri.paper.signed_distance(A[:4], B[:4])
    benchmark.group = f"paper {kind_a}-{kind_b}"
    benchmark.pedantic(ri.paper.signed_distance, args=(A, B), rounds=3, iterations=1)
    benchmark.extra_info.update(pairs=BATCH, ns_per_pair=benchmark.stats.stats.median / BATCH * 1e9)
