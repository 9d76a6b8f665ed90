"""Batch kernels per pair type next to coal's per-call distance on the same pairs, same run.

`make bench` runs these. Every benchmark stores in ``extra_info``: ``pairs``, ``ns_per_pair``
(median round), ``ns_per_pair_min`` (best round), and where coal has a peer ``coal_ns_per_call``
(best of 7 loops over ``coal.distance``, one Python call per pair) with ``ratio_to_coal``
(kernel best / coal per call: the number to track across machines) and ``speedup_vs_coal``.
Elliptical capsules are compared with coal's ``Convex`` of a fine tessellation (see conftest).
JIT compilation happens before timing; everything is single-threaded except the ``parallel``
groups.
"""

import os
import time

import numpy as np
import pytest
from peers import COAL_HULL_SAMPLE, COAL_SAMPLE, coal_geometry, coal_ns_per_call, coal_pairs, uses_hull

import reference_impl as ri
from reference_impl.distance import signed_distance_indexed

coal = pytest.importorskip("coal")

#: ``SCABENCH_BENCH_QUICK=1`` (``make bench-check-quick``, CI): smaller batches and fewer rounds.
QUICK = os.environ.get("SCABENCH_BENCH_QUICK", "") not in ("", "0")
BATCH = 100_000
#: Pairs with an ellipsoid against a sphere or capsule (about 0.3 us a pair).
ONE_ELLIPSOID_BATCH = 20_000 if QUICK else BATCH
#: Two-ellipsoid pairs: the penetrating ones run the branch and bound; a smaller batch keeps a round short.
SLOW_BATCH = 200 if QUICK else 2_000
#: Separated / penetrating subsets of the two-ellipsoid pairs (taken from a pool of random pairs, of
#: which about 5% penetrate).
TWO_SPLIT = {"separated": 500 if QUICK else 5_000, "penetrating": 50 if QUICK else 200}
TWO_POOL = 4_000 if QUICK else 20_000
#: Separated / penetrating subsets of the elliptical-capsule-capsule pairs.
SPLIT_BATCH = 5_000 if QUICK else 20_000
#: Rounds (the best one is what the ratios use): many for the cheap round-shape batches.
ROUNDS_CHEAP = 50
ROUNDS = 5 if QUICK else 7
PAIR_IDS = ["-".join(p) for p in ri.PAIR_KINDS]
PAPER_KINDS = [p for p in ri.PAIR_KINDS if ri.paper.supports(*p)]


def _two_ellipsoids(kind_a, kind_b):
    return kind_a in ("ellipsoid", "elliptical_capsule") and kind_b in ("ellipsoid", "elliptical_capsule")


def _round_kinds(kind_a, kind_b):
    return kind_a in ("sphere", "capsule") and kind_b in ("sphere", "capsule")


def _batch(kind_a, kind_b):
    if _two_ellipsoids(kind_a, kind_b):
        return SLOW_BATCH
    return BATCH if _round_kinds(kind_a, kind_b) else ONE_ELLIPSOID_BATCH


def _rounds(kind_a, kind_b):
    return ROUNDS_CHEAP if _round_kinds(kind_a, kind_b) else ROUNDS


def _record(benchmark, n, A=None, B=None, peer_sample=None):
    stats = benchmark.stats.stats
    ns, ns_min = stats.median / n * 1e9, stats.min / n * 1e9
    info = dict(pairs=n, ns_per_pair=ns, ns_per_pair_min=ns_min)
    if A is not None:
        hull = uses_hull(A.kind, B.kind)
        sample = peer_sample or (COAL_HULL_SAMPLE if hull else COAL_SAMPLE)
        peer = coal_ns_per_call(coal_pairs(A, B, sample))
        info.update(coal_ns_per_call=peer, coal_geometry="Convex (fine tessellation)" if hull else "primitives",
                    ratio_to_coal=ns_min / peer, speedup_vs_coal=peer / ns_min)
    benchmark.extra_info.update(info)


@pytest.mark.parametrize("kind_a,kind_b", ri.PAIR_KINDS, ids=PAIR_IDS)
def test_exact_batch(benchmark, pair_batches, kind_a, kind_b):
    n = _batch(kind_a, kind_b)
    A, B = pair_batches(kind_a, kind_b, n)
    ri.signed_distance(A[:4], B[:4])  # compile before timing
    benchmark.group = f"exact {kind_a}-{kind_b}"
    result = benchmark.pedantic(ri.signed_distance, args=(A, B), rounds=_rounds(kind_a, kind_b), iterations=1,
                                warmup_rounds=1)
    assert np.all(np.isfinite(result.distance))
    _record(benchmark, n, A, B)
    if _two_ellipsoids(kind_a, kind_b):
        benchmark.extra_info["fallback_rate"] = _fallback_rate(A, B)


def _fallback_rate(A, B):
    """Fraction of the rows neither certified path takes (they run the exhaustive search)."""
    from reference_impl._kernels.support import CERTIFICATE_TOL
    from reference_impl._kernels.two_ellipsoid import fast_path_rows

    pA = [np.ascontiguousarray(x) for x in ri.pack(A)]
    pB = [np.ascontiguousarray(x) for x in ri.pack(B)]
    path = np.zeros(len(A), np.int64)
    fast_path_rows(pA[0], pA[1], pA[3], pA[4], pA[5], pB[0], pB[1], pB[3], pB[4], pB[5], CERTIFICATE_TOL, path)
    return float((path == 0).mean())


TWO_ELLIPSOID_KINDS = [p for p in ri.PAIR_KINDS if _two_ellipsoids(*p)]


@pytest.mark.parametrize("which", ["separated", "penetrating"])
@pytest.mark.parametrize("kind_a,kind_b", TWO_ELLIPSOID_KINDS, ids=["-".join(p) for p in TWO_ELLIPSOID_KINDS])
def test_exact_two_split(benchmark, pair_batches, kind_a, kind_b, which):
    """Two-ellipsoid pairs apart: separated ones take the certified Newton path, penetrating ones the
    certified inner-body path or else the exhaustive search (``fallback_rate``: the fraction that did)."""
    A, B = pair_batches(kind_a, kind_b, TWO_POOL)
    d = ri.signed_distance(A, B).distance
    idx = np.nonzero(d > 0 if which == "separated" else d < 0)[0][:TWO_SPLIT[which]]
    A, B = A[idx], B[idx]
    ri.signed_distance(A[:4], B[:4])
    benchmark.group = f"exact {kind_a}-{kind_b} {which}"
    benchmark.pedantic(ri.signed_distance, args=(A, B), rounds=ROUNDS, iterations=1)
    _record(benchmark, len(A), A, B)
    benchmark.extra_info["fallback_rate"] = _fallback_rate(A, B)


@pytest.mark.parametrize("which", ["separated", "penetrating", "shallow"])
@pytest.mark.parametrize("kind_a,kind_b", [("capsule", "elliptical_capsule"), ("capsule", "ellipsoid")],
                         ids=["capsule-elliptical_capsule", "capsule-ellipsoid"])
def test_exact_split(benchmark, split_batches, kind_a, kind_b, which):
    """Separated pairs take the certified fast path; penetrating ones may need the full search
    ("shallow": depth below 2 cm, the typical self-collision)."""
    A, B = split_batches(kind_a, kind_b, SPLIT_BATCH, which)
    ri.signed_distance(A[:4], B[:4])
    benchmark.group = f"exact {kind_a}-{kind_b} {which}"
    benchmark.pedantic(ri.signed_distance, args=(A, B), rounds=ROUNDS, iterations=1)
    _record(benchmark, len(A), A, B)


@pytest.mark.parametrize("kind_a,kind_b", [("capsule", "capsule"), ("capsule", "elliptical_capsule")],
                         ids=["capsule-capsule", "capsule-elliptical_capsule"])
def test_exact_parallel(benchmark, pair_batches, kind_a, kind_b):
    """The opt-in multi-core kernels (``parallel=True``), reported apart from the single-thread ones."""
    A, B = pair_batches(kind_a, kind_b, BATCH)
    ri.signed_distance(A[:4], B[:4], parallel=True)
    benchmark.group = f"exact {kind_a}-{kind_b} parallel"
    benchmark.pedantic(ri.signed_distance, args=(A, B), kwargs={"parallel": True}, rounds=5, iterations=1)
    _record(benchmark, BATCH)
    benchmark.extra_info["threads"] = int(__import__("numba").get_num_threads())


@pytest.mark.parametrize("kind_a,kind_b", PAPER_KINDS, ids=["-".join(p) for p in PAPER_KINDS])
def test_paper_batch(benchmark, pair_batches, kind_a, kind_b):
    """The paper's variant; its ratio is taken to coal on the same pairs (hulls for elliptical
    capsules), the peer of the exact kernel of that pair type."""
    n = BATCH if _round_kinds(kind_a, kind_b) else ONE_ELLIPSOID_BATCH
    A, B = pair_batches(kind_a, kind_b, n)
    ri.paper.signed_distance(A[:4], B[:4])
    benchmark.group = f"paper {kind_a}-{kind_b}"
    benchmark.pedantic(ri.paper.signed_distance, args=(A, B), rounds=_rounds(kind_a, kind_b), iterations=1,
                       warmup_rounds=1)
    _record(benchmark, n, A, B)


# -- all the humanoid's collision pairs of one posture, in one call ---------------------------------


def test_posture_one_call(benchmark, posture):
    """All the humanoid's collision pairs of one posture in one :func:`signed_distance_indexed` call,
    next to coal on the same pairs one call each (``coal_ns_per_call`` per pair; the ratio is per
    posture)."""
    shapes, volumes, ia, ib = posture
    res = signed_distance_indexed(volumes, ia, ib)
    for k in range(len(ia)):  # the one-call result is the pairwise one
        assert abs(res.distance[k] - ri.signed_distance(shapes[ia[k]], shapes[ib[k]]).distance) <= 1e-12
    benchmark.group = "posture: all collision pairs, one call"
    benchmark.pedantic(signed_distance_indexed, args=(volumes, ia, ib), rounds=30, iterations=50)
    stats = benchmark.stats.stats
    prepared = [(*coal_geometry(shapes[i]), *coal_geometry(shapes[j])) for i, j in zip(ia, ib, strict=True)]
    peer = coal_ns_per_call(prepared, repeats=20) * len(ia) / 1e3
    us, us_min = stats.median * 1e6, stats.min * 1e6
    kinds = sorted({"-".join(sorted((shapes[i].kind, shapes[j].kind))) for i, j in zip(ia, ib, strict=True)})
    benchmark.extra_info.update(pairs=len(ia), us_per_posture=us, us_per_posture_min=us_min,
                                ns_per_pair=us * 1e3 / len(ia), ns_per_pair_min=us_min * 1e3 / len(ia),
                                coal_ns_per_call=peer * 1e3 / len(ia),
                                coal_us_per_posture=peer, ratio_to_coal=us_min / peer, speedup_vs_coal=peer / us_min,
                                pair_kinds=kinds, coal_geometry="primitives; elliptical capsules as Convex (fine)")


# -- the public batch call against its own kernel -------------------------------------------------


@pytest.mark.parametrize("reuse", ["out", "fresh"])
def test_public_capsule_call(benchmark, pair_batches, reuse):
    """``signed_distance(Capsule batch, Capsule batch)`` from outside, next to its kernel on the same
    arrays in the same run (``ratio_to_kernel``): with ``out=`` (a result reused across calls) and with
    fresh output arrays (between rounds the allocator may hand back pages already touched; a first
    call in a process also pays for touching them, ``first_call_ns_per_pair``)."""
    from reference_impl._kernels.segments import capsule_capsule_batch

    A, B = pair_batches("capsule", "capsule", BATCH)
    out = ri.empty_result(BATCH)
    ri.signed_distance(A[:4], B[:4])
    a, b = A.arrays(), B.arrays()
    args = (a["a"], a["b"], a["radius"], b["a"], b["b"], b["radius"], *out)
    t0 = time.perf_counter()
    ri.signed_distance(A, B)  # fresh pages: nothing of this size was allocated before in this test
    first = (time.perf_counter() - t0) / BATCH * 1e9
    kernel = []
    for _ in range(ROUNDS_CHEAP):
        t0 = time.perf_counter()
        capsule_capsule_batch(*args)
        kernel.append(time.perf_counter() - t0)
    benchmark.group = f"public capsule-capsule call, {reuse}"
    if reuse == "out":
        res = benchmark.pedantic(ri.signed_distance, args=(A, B), kwargs={"out": out}, rounds=ROUNDS_CHEAP,
                                 iterations=1, warmup_rounds=1)
        assert res is out
    else:
        res = benchmark.pedantic(ri.signed_distance, args=(A, B), rounds=ROUNDS_CHEAP, iterations=1)
    assert np.array_equal(res.distance, ri.signed_distance(A, B).distance)
    _record(benchmark, BATCH)  # its coal peer is test_exact_batch[capsule-capsule]'s; tracked against the kernel
    kernel_ns = min(kernel) / BATCH * 1e9
    benchmark.extra_info.update(kernel_ns_per_pair=kernel_ns, first_call_ns_per_pair=first,
                                ratio_to_kernel=benchmark.extra_info["ns_per_pair_min"] / kernel_ns)
