"""The exact kernels against the independent oracle, per pair type and distance category.

For every pair of :mod:`pairgen` (both argument orders) the kernel result must be finite with the
documented shapes, within 1e-9 m of the oracle's distance (scaled beyond 50 cm), with witness
points on the surfaces (:func:`oracle.surface_residual`), ``point_b - point_a = d * normal``, and a
unit ``normal`` that is an *optimal* direction; for separated and touching pairs, where it is
unique, within 1e-3 rad of the oracle's.

``make test`` runs :data:`pairgen.DEFAULT_N` pairs per pair type and category; the ``slow`` test
runs :data:`pairgen.SLOW_N` per category (2000 per pair type) with a different seed.
Details: docs/oracle.md#agreement-test
"""

from __future__ import annotations

import collections

import numpy as np
import pytest
from oracle import g_value, shape_size, surface_residual
from pairgen import CATEGORIES, DEFAULT_N, DEFAULT_SEED, SLOW_N, cached_pairs, generate_pairs

import reference_impl as ri
from reference_impl import PAIR_KINDS

KERNEL_TOL = 1e-9  # m, for shapes up to 50 cm
ANGLE_TOL = 1e-3  # rad, loose comparison with the oracle's normal
PAIR_IDS = ["-".join(k) for k in PAIR_KINDS]


def pair_tolerance(A, B) -> np.ndarray:
    """Per-pair absolute tolerance: 1e-9 m, growing linearly beyond shapes of 50 cm."""
    return KERNEL_TOL * np.maximum(1.0, np.maximum(shape_size(A), shape_size(B)) / 0.5)


def check_against_oracle(A, B, res, d_oracle, n_oracle, recipe, label: str) -> list[str]:
    """All agreement checks for one batch; returns human-readable failures (empty if all pass)."""
    n = len(d_oracle)
    failures = []
    d = np.asarray(res.distance, dtype=np.float64)
    pa, pb, nrm = (np.asarray(x, dtype=np.float64) for x in (res.point_a, res.point_b, res.normal))
    shapes = [np.shape(d), np.shape(pa), np.shape(pb), np.shape(nrm)]
    if shapes != [(n,), (n, 3), (n, 3), (n, 3)]:
        return [f"{label}: result shapes {shapes}, expected (N,), (N, 3) x 3 with N = {n}"]
    finite = np.isfinite(d) & np.all(np.isfinite(pa), 1) & np.all(np.isfinite(pb), 1) & np.all(np.isfinite(nrm), 1)
    if not finite.all():
        i = np.nonzero(~finite)[0]
        failures.append(f"{label}: {len(i)} results with NaN/inf, e.g. pair {i[0]} ({recipe[i[0]]})")
        d, pa, pb, nrm = d.copy(), pa.copy(), pb.copy(), nrm.copy()
        d[~finite], pa[~finite], pb[~finite], nrm[~finite] = 0.0, 0.0, 0.0, 1.0 / np.sqrt(3.0)
    tol = pair_tolerance(A, B)

    def report(name: str, value: np.ndarray, limit: np.ndarray):
        bad = (value > limit) | ~finite
        if bad.any():
            worst = np.argsort(-np.where(bad, value / limit, -np.inf))[: min(5, int(bad.sum()))]
            rows = "; ".join(
                f"#{i} {recipe[i]}: d_oracle={d_oracle[i]:.6g} d={d[i]:.6g} value={value[i]:.3g}" for i in worst
            )
            failures.append(f"{label}: {name} fails for {int(bad.sum())}/{n} pairs (limit {limit.max():.1g}): {rows}")

    report("|d - d_oracle|", np.abs(d - d_oracle), tol)
    report("| |normal| - 1 |", np.abs(np.linalg.norm(nrm, axis=1) - 1.0), np.full(n, 1e-12))
    report("|point_b - point_a - d normal|", np.linalg.norm(pb - pa - d[:, None] * nrm, axis=1),
           tol)
    report("point_a off A's surface", surface_residual(A, pa), tol)
    report("point_b off B's surface", surface_residual(B, pb), tol)
    unit = nrm / np.maximum(np.linalg.norm(nrm, axis=1), 1e-300)[:, None]
    report("normal not optimal: d - g(normal)", d - g_value(A, B, unit), tol)
    unique = d_oracle > -1e-12
    cos = np.clip(np.einsum("ij,ij->i", unit, n_oracle), -1.0, 1.0)
    report("angle(normal, oracle normal)", np.where(unique, np.arccos(cos), 0.0), np.full(n, ANGLE_TOL))
    return failures


def run_agreement(ps) -> list[str]:
    """Kernel vs oracle for a PairSet, in both argument orders."""
    label = f"{ps.kinds[0]}/{ps.kinds[1]} {ps.category}"
    res = ri.signed_distance(ps.A, ps.B)
    failures = check_against_oracle(ps.A, ps.B, res, ps.distance, ps.normal, ps.recipe, label)
    res_swapped = ri.signed_distance(ps.B, ps.A)
    failures += check_against_oracle(ps.B, ps.A, res_swapped, ps.distance, -ps.normal, ps.recipe, label + " (B, A)")
    return failures


@pytest.mark.parametrize("category", CATEGORIES)
@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=PAIR_IDS)
def test_kernels_match_oracle(kinds, category):
    ps = cached_pairs(*kinds, category, DEFAULT_N, DEFAULT_SEED)
    failures = run_agreement(ps)
    assert not failures, "\n".join(failures)


@pytest.mark.slow
@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=PAIR_IDS)
def test_kernels_match_oracle_slow(kinds):
    """>= 2000 seeded pairs per pair type (SLOW_N per category), a different seed from the default run."""
    failures = []
    for category in CATEGORIES:
        ps = generate_pairs(*kinds, category, SLOW_N, seed=DEFAULT_SEED + 1)
        failures += run_agreement(ps)
    assert not failures, "\n".join(failures)


# -- the generator itself (no kernel needed) -----------------------------------------------------


@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=PAIR_IDS)
def test_pair_sets_lie_in_their_categories(kinds):
    bounds = {
        "far": (0.05, np.inf),
        "near": (0.0, 0.01),
        "touching": (-1e-12, 1e-12),
        "shallow": (-0.01, 0.0),
        "deep": (-np.inf, -0.01),
    }
    for category in CATEGORIES:
        ps = cached_pairs(*kinds, category, DEFAULT_N, DEFAULT_SEED)
        lo, hi = bounds[category]
        assert len(ps) == DEFAULT_N
        assert np.all((ps.distance > lo) & (ps.distance < hi)), category
        assert np.allclose(np.linalg.norm(ps.normal, axis=1), 1.0, rtol=0.0, atol=1e-12)
        sizes = np.concatenate([shape_size(ps.A), shape_size(ps.B)])
        assert sizes.min() >= 0.005 - 1e-12 and sizes.max() <= 0.5 + 1e-12  # extents of 1-50 cm shapes


def test_pair_sets_cover_the_hard_configurations():
    """Every hard configuration of the pair generator occurs in the default run."""
    seen = collections.Counter()
    for kinds in PAIR_KINDS:
        for category in CATEGORIES:
            for label in cached_pairs(*kinds, category, DEFAULT_N, DEFAULT_SEED).recipe:
                parts = label.split("|")
                seen[parts[0]] += 1
                seen.update(p.split(":", 1)[1] for p in parts[1:])
    required = [
        "zero_length",  # capsule a = b
        "zero_half_length",  # elliptical capsule h = 0
        "a_eq_b",
        "a_eq_b_eq_c",
        "flat",
        "flat_disk",
        "needle",
        "flat_cap",  # 20:1 shapes
        "parallel",
        "coaxial",
        "intersecting",
        "on_axis",
        "inside",
        "contains",
    ]
    missing = [name for name in required if seen[name] < 5]
    assert not missing, f"hard configurations missing or rare: {missing} (seen: {dict(seen)})"
