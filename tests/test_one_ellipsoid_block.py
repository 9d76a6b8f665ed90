"""The blocked batch of the exact one-ellipsoid kernel is the scalar kernel, bit for bit.

:func:`one_ellipsoid_block.ec_round_batch` walks every row of a block with the steps of
:func:`one_ellipsoid.fast_solve`, its point-conic problems solved many at a time
(:mod:`lockstep`); :func:`one_ellipsoid.ec_round_rows` runs :func:`one_ellipsoid.ec_round_pair` row
by row. Every output must be identical: on the oracle tests' stratified pairs (which include the
pairs the fast path does not certify), on random batches with the hard shapes mixed in, on axis-
aligned and degenerate configurations, and at sizes where the point-conic code rescales.
"""

import numpy as np
import pytest
from blocks import assert_rows_identical, origin_pairs
from hypothesis import given, settings
from pairgen import CATEGORIES, DEFAULT_N, DEFAULT_SEED, build_shape, cached_pairs, random_shapes

from reference_impl._kernels.one_ellipsoid import ec_round_rows
from reference_impl._kernels.one_ellipsoid_block import BLOCK, ec_round_batch, ec_round_batch_parallel
from reference_impl.distance import _elliptic, _round
from scabench.geometry import random_rotations

ROUND = ("sphere", "capsule")
ELLIPTIC = ("ellipsoid", "elliptical_capsule")


def _assert_same_as_rows(elliptic, round_, flip=False):
    arrays = (*_elliptic(elliptic), *_round(round_))
    assert_rows_identical(ec_round_batch, ec_round_rows, arrays, (flip,))
    assert_rows_identical(ec_round_batch_parallel, ec_round_rows, arrays, (flip,))


@pytest.mark.parametrize("category", CATEGORIES)
@pytest.mark.parametrize("kind_r", ROUND)
@pytest.mark.parametrize("kind_e", ELLIPTIC)
def test_stratified_pairs_match_the_scalar_kernel(kind_e, kind_r, category):
    """The oracle tests' pairs (far to deep, with parallel, coaxial, on-axis and nested recipes)."""
    ps = cached_pairs(kind_r, kind_e, category, DEFAULT_N, DEFAULT_SEED)
    _assert_same_as_rows(ps.B, ps.A, flip=True)


@pytest.mark.parametrize("kind_r", ROUND)
@pytest.mark.parametrize("kind_e", ELLIPTIC)
def test_random_batches_with_hard_shapes_match_the_scalar_kernel(kind_e, kind_r):
    """Zero-length capsules, zero half-lengths, circular and flat cross-sections, needles; blocks
    of mixed strata and a last block cut short."""
    rng = np.random.default_rng(21)
    n = 12 * BLOCK + 5
    _assert_same_as_rows(build_shape(random_shapes(kind_e, n, rng, hard=0.5)),
                         build_shape(random_shapes(kind_r, n, rng)))


def _axis_aligned_rows():
    """Capsules along, across and through an axis-aligned elliptical capsule or ellipsoid."""
    rows = []
    for D in ((0.17, 0.12, 0.10), (0.15, 0.15, 0.10), (0.10, 0.10, 0.10), (0.12, 0.17, 0.25)):
        for h in (0.0, 0.2):
            for p in ((0, 0, 0), (0.01, 0, 0), (0, 0, 0.01), (0.3, 0, 0), (0, 0.3, 0), (0, 0, 0.3), (0, 0, 0.2),
                      (0.3, 0.2, 0.2), (0, 0, -0.25), (1e-160, 0, 0.05)):
                for d in ((0, 0, 1), (1, 0, 0), (0, 1, 0), (1, 1, 0), (0, 0, 0), (1, 0, 1), (1e-150, 0, 0)):
                    for r in (0.0, 0.04):
                        rows.append((D, h, np.array(p, float) - 0.2 * np.array(d), np.array(p, float) + 0.2 * np.array(d),
                                     r))
    n = len(rows)
    D = np.array([row[0] for row in rows])
    h = np.array([row[1] for row in rows])
    p0 = np.array([row[2] for row in rows])
    p1 = np.array([row[3] for row in rows])
    r = np.array([row[4] for row in rows])
    return n, D, h, p0, p1, r


def test_axis_aligned_and_degenerate_cases_match_the_scalar_kernel():
    """Parallel and coaxial axes (both kinks at once), points on principal planes (the point-conic
    hard case), segments below the 1e-140 rule, zero radii; also moved and turned as a whole."""
    n, D, h, p0, p1, r = _axis_aligned_rows()
    R = np.broadcast_to(np.eye(3), (n, 3, 3))
    for flip in (False, True):
        for kernel in (ec_round_batch, ec_round_batch_parallel):
            assert_rows_identical(kernel, ec_round_rows, (np.zeros((n, 3)), R, D, h, p0, p1, r), (flip,))
    rng = np.random.default_rng(22)
    Q = random_rotations(rng, n)
    shift = rng.normal(size=(n, 3))
    moved = (shift, Q, D, h, shift + np.einsum("nij,nj->ni", Q, p0), shift + np.einsum("nij,nj->ni", Q, p1), r)
    assert_rows_identical(ec_round_batch, ec_round_rows, moved, (False,))


def test_extreme_sizes_match_the_scalar_kernel():
    """Sizes where the point-conic code rescales by a power of two (left to the scalar code)."""
    n, D, h, p0, p1, r = _axis_aligned_rows()
    rng = np.random.default_rng(23)
    Q = random_rotations(rng, n)
    for scale in (1e-170, 1e-34, 1e34, 1e170):
        args = (np.zeros((n, 3)), Q, D * scale, h * scale, np.einsum("nij,nj->ni", Q, p0) * scale,
                np.einsum("nij,nj->ni", Q, p1) * scale, r * scale)
        assert_rows_identical(ec_round_batch, ec_round_rows, args, (False,))


@settings(max_examples=60, deadline=None)
@given(origin_pairs(2 * BLOCK + 3))
def test_arbitrary_pairs_match_the_scalar_kernel(args):
    """Axis-aligned elliptical capsules at the origin against arbitrary segments, in any number."""
    assert_rows_identical(ec_round_batch, ec_round_rows, args, (False,))
