"""The dance case study end to end: one variant's avoidance over the whole clip, exact model.

``correct_trajectory`` on cmu_94_01 (3602 frames after the calibration pose) with the exact
distances, one benchmark per variant that does work. Retargeting and a warm-up pass (numba
compilation, caches) happen before timing. The coal figure in ``extra_info`` is what coal would take
to evaluate every collision pair once per frame, one call per pair (its per-call time on one
posture's pairs times pairs times frames): the same queries, not the same algorithm (the avoidance
evaluates a frame's pairs again after each correction), and it gives the dance a ratio to track.
"""

import time

import pytest
from peers import coal_geometry, coal_ns_per_call

pytest.importorskip("coal")

CLIP = "cmu_94_01_indian_dance"
ROUNDS = 3


@pytest.fixture(scope="module")
def retargeted():
    from scabench.motion.dance_units import _retarget

    return _retarget(CLIP)


@pytest.mark.parametrize("variant", ["avoid", "avoid+join", "iterate+smooth_join"])
def test_dance_full_clip(benchmark, retargeted, posture, variant):
    from scabench.motion.dance import correct_trajectory

    model, r = retargeted
    frames = len(r.q)
    t0 = time.perf_counter()
    correct_trajectory(model, r.q, variant, "exact")  # warm-up: compilation and first-touch caches
    warmup = time.perf_counter() - t0
    benchmark.group = "dance: full clip, one variant, exact model"
    q = benchmark.pedantic(correct_trajectory, args=(model, r.q, variant, "exact"), rounds=ROUNDS, iterations=1)
    assert q.shape == r.q.shape
    shapes, _, ia, ib = posture
    prepared = [(*coal_geometry(shapes[i]), *coal_geometry(shapes[j])) for i, j in zip(ia, ib, strict=True)]
    coal_s = coal_ns_per_call(prepared, repeats=20) * len(ia) * frames / 1e9
    stats = benchmark.stats.stats
    queries = frames * len(ia)
    benchmark.extra_info.update(
        clip=CLIP, frames=frames, variant=variant, collision_model="exact", pairs=len(ia),
        seconds=stats.median, seconds_min=stats.min, warmup_seconds=warmup,
        ns_per_pair=stats.median / queries * 1e9, ns_per_pair_min=stats.min / queries * 1e9,
        coal_ns_per_call=coal_s / queries * 1e9, coal_seconds_same_queries=coal_s,
        ratio_to_coal=stats.min / coal_s, speedup_vs_coal=coal_s / stats.min,
        per="pair-frame (seconds / (frames x collision pairs))")
