"""The blocked batch of the paper's elliptical-capsule kernel is the scalar kernel, bit for bit.

:func:`paper_block.paper_ec_capsule_batch` evaluates :func:`paper_kernels.paper_ec_pair` for
``BLOCK`` rows at a time (vectorised candidates, lockstep Halley iteration, scalar code for the rare
cases); :func:`paper_kernels.paper_ec_capsule_rows` runs the scalar kernel row by row. Every output
must be identical, on random batches and on the cases that leave the vectorised path.
"""

import numpy as np
from blocks import assert_rows_identical, origin_pairs
from hypothesis import given, settings

from reference_impl._kernels.paper_block import BLOCK, paper_ec_capsule_batch
from reference_impl._kernels.paper_kernels import paper_ec_capsule_rows
from scabench.geometry import random_rotations


def _assert_same_as_rows(center, R, D, h, p0, p1, r):
    assert_rows_identical(paper_ec_capsule_batch, paper_ec_capsule_rows, (center, R, D, h, p0, p1, r))


def _random_batch(rng, n, scale=1.0):
    center = rng.normal(size=(n, 3)) * 0.3 * scale
    R = random_rotations(rng, n)
    D = rng.uniform(0.02, 0.2, (n, 3)) * scale
    h = np.where(rng.random(n) < 0.3, 0.0, rng.uniform(0.0, 0.2, n)) * scale
    mid = rng.normal(size=(n, 3)) * 0.3 * scale
    half = rng.normal(size=(n, 3)) * 0.1 * scale
    half[rng.random(n) < 0.1] = 0.0  # spheres
    return center, R, D, h, mid - half, mid + half, rng.uniform(0.01, 0.1, n) * scale


def test_random_batches_match_the_scalar_kernel():
    """Body-sized pairs (gaps and penetrations, ellipsoids, spheres), a last block cut short."""
    rng = np.random.default_rng(11)
    _assert_same_as_rows(*_random_batch(rng, 40 * BLOCK + 37))


def test_extreme_sizes_match_the_scalar_kernel():
    """Sizes where the point-conic code rescales by a power of two (left to the scalar code)."""
    rng = np.random.default_rng(12)
    for scale in (1e-170, 1e-34, 1e34, 1e170):
        _assert_same_as_rows(*_random_batch(rng, 3 * BLOCK, scale))


def test_axis_aligned_cases_match_the_scalar_kernel():
    """Limbs along and across the torso's axes, through its centre, on its principal planes and on
    its cap planes: the hard case of the point-conic problem, weightless axes, alpha = 0, circular
    cross-sections, zero-length limbs."""
    rows = []
    axes = ((0.17, 0.12, 0.10), (0.15, 0.15, 0.10), (0.10, 0.10, 0.10), (0.12, 0.17, 0.25))
    points = [np.array(p, float) for p in (
        (0, 0, 0), (0.01, 0, 0), (0, 0.01, 0), (0, 0, 0.01), (0.3, 0, 0), (0, 0.3, 0), (0, 0, 0.3), (0, 0, 0.2),
        (0.05, 0.02, 0.2), (0.3, 0.2, 0.2), (0.01, 0.01, 0), (0, 0, -0.25), (1e-160, 0, 0.05))]
    directions = [np.array(d, float) for d in ((0, 0, 1), (1, 0, 0), (0, 1, 0), (1, 1, 0), (0, 0, 0), (1, 0, 1))]
    for D in axes:
        for h in (0.0, 0.2):
            for p in points:
                for d in directions:
                    for r in (0.0, 0.04):
                        rows.append((D, h, p - 0.2 * d, p + 0.2 * d, r))
    n = len(rows)
    center = np.zeros((n, 3))
    R = np.broadcast_to(np.eye(3), (n, 3, 3))
    D = np.array([row[0] for row in rows])
    h = np.array([row[1] for row in rows])
    p0 = np.array([row[2] for row in rows])
    p1 = np.array([row[3] for row in rows])
    r = np.array([row[4] for row in rows])
    _assert_same_as_rows(center, R, D, h, p0, p1, r)
    # The same pairs moved and turned as a whole.
    rng = np.random.default_rng(13)
    Q = random_rotations(rng, n)
    shift = rng.normal(size=(n, 3))
    _assert_same_as_rows(shift, Q, D, h, shift + np.einsum("nij,nj->ni", Q, p0), shift + np.einsum("nij,nj->ni", Q, p1), r)


@settings(max_examples=60, deadline=None)
@given(origin_pairs(2 * BLOCK + 3))
def test_arbitrary_pairs_match_the_scalar_kernel(args):
    """Axis-aligned elliptical capsules at the origin against arbitrary segments, in any number."""
    _assert_same_as_rows(*args)
