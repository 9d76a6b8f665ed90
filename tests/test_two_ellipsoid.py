"""The certified fast paths of the two-ellipsoid pairs (``reference_impl._kernels.two_ellipsoid``).

Separated pairs are solved by Newton steps and accepted on a duality-gap certificate; penetrating
and touching pairs by an exact Newton walk accepted on the lower bound of an inner one-ellipsoid
body; everything else falls back to the exhaustive search. Checked here:

- adversarial families (concentric, nearly touching, flat 20:1, needles 1:50, nested, equal shapes
  rotated by small angles, bodies of revolution with rings of minima) against the oracle through
  the public call, in both argument orders;
- the fast path certifies every separated pair of those families and of the seeded pair sets, and
  agrees with the exhaustive search run on the same pairs (the fallback forced);
- it refuses every penetrating pair, and a certificate it cannot meet (negative tolerance);
- the penetrating path agrees with the exhaustive search on the same families (plus barely
  overlapping pairs) and the seeded sets, and which path answers each category (``fallback_counts``);
- an ellipsoid with three equal semi-axes is answered as the ball (or capsule) it is;
- the exact walk ends at a stationary point on every penetrating row of random pairs;
- the S-lemma test of the folded inner body against that body's exact minimum and a dense sample;
- the saddle test of the inner bodies against second differences of each body, no flagged body
  certifying, and no two halves certifying where the half's bodies are saddles;
- the schedule of inner bodies at a shallower basin's stationary point: no certificate, and a lower
  direction to restart from.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from oracle import oracle_signed_distance
from pairgen import CATEGORIES, DEFAULT_N, DEFAULT_SEED, cached_pairs
from test_oracle_agreement import check_against_oracle

import reference_impl as ri
from reference_impl._kernels.support import CERTIFICATE_TOL, search_two_ellipsoids
from reference_impl._kernels.two_ellipsoid import fast_path_rows, separated_rows
from reference_impl.distance import pack
from scabench.geometry import body_sized_batch

TWO_ELLIPSOID_KINDS = [("ellipsoid", "ellipsoid"), ("ellipsoid", "elliptical_capsule"),
                       ("elliptical_capsule", "elliptical_capsule")]
KIND_IDS = ["-".join(k) for k in TWO_ELLIPSOID_KINDS]


def _rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _random_rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _shape(kind, centers, rotations, semi_axes, half_lengths):
    if kind == "ellipsoid":
        return ri.Ellipsoid(np.array(centers), np.array(rotations), np.array(semi_axes))
    return ri.EllipticalCapsule(np.array(centers), np.array(rotations), np.array(semi_axes), np.array(half_lengths))


def _fast_path(A, B, tol=CERTIFICATE_TOL):
    """Certified flags and ``-h`` of the fast path on two batches."""
    pA = [np.ascontiguousarray(x) for x in pack(A)]
    pB = [np.ascontiguousarray(x) for x in pack(B)]
    n = len(A)
    ok, gap, h = np.zeros(n, bool), np.empty(n), np.empty(n)
    separated_rows(pA[0], pA[1], pA[3], pA[4], pA[5], pB[0], pB[1], pB[3], pB[4], pB[5], tol, ok, gap, h)
    return ok, -h, pA, pB


def _search(pA, pB):
    """The exhaustive search's signed distance per row (the fast path's fallback, run on its own)."""
    d = np.empty(len(pA[0]))
    u = np.empty(3)
    for i in range(len(d)):
        c = pA[0][i] - pB[0][i]
        S = np.zeros((2, 3))
        k = 0
        for s in (pA[5][i], -pB[5][i]):
            if np.any(s != 0.0):
                S[k] = s
                k += 1
        R = np.ascontiguousarray(np.stack([pA[3][i], pB[3][i]]))
        D = np.ascontiguousarray(np.stack([pA[4][i], pB[4][i]]))
        d[i] = -search_two_ellipsoids(c, float(pA[1][i] + pB[1][i]), R, D, S, k, u, np.zeros(3))
    return d


def adversarial(kind_a, kind_b, rng):
    """``{family: (A, B)}`` batches of adversarial pairs of one pair type (sizes 1-50 cm)."""
    out = {}

    def build(rows):
        cols = list(zip(*rows, strict=True))
        A = _shape(kind_a, cols[0], cols[1], cols[2], cols[3])
        B = _shape(kind_b, cols[4], cols[5], cols[6], cols[7])
        return A, B

    def h(kind):
        return float(rng.uniform(0.02, 0.2)) if kind == "elliptical_capsule" else 0.0

    rows = []  # concentric: same centre, random rotations
    for _ in range(4):
        rows.append((np.zeros(3), _random_rotation(rng), rng.uniform(0.02, 0.2, 3), h(kind_a),
                     np.zeros(3), _random_rotation(rng), rng.uniform(0.02, 0.2, 3), h(kind_b)))
    out["concentric"] = build(rows)
    rows = []  # flat 20:1 and needles 1:50, separated along random directions and overlapping
    for shape_a, shape_b in (((0.2, 0.2, 0.01), (0.2, 0.01, 0.2)), ((0.005, 0.005, 0.25), (0.005, 0.25, 0.005)),
                             ((0.2, 0.2, 0.01), (0.005, 0.005, 0.25))):
        for offset in (0.6, 0.12, 0.03):
            direction = rng.normal(size=3)
            rows.append((np.zeros(3), _random_rotation(rng), np.array(shape_a), h(kind_a),
                         offset * direction / np.linalg.norm(direction), _random_rotation(rng), np.array(shape_b),
                         h(kind_b)))
    out["flat_and_needle"] = build(rows)
    rows = []  # nested: a small body inside a large one
    for _ in range(4):
        rows.append((np.zeros(3), _random_rotation(rng), rng.uniform(0.15, 0.25, 3), h(kind_a),
                     rng.uniform(-0.02, 0.02, 3), _random_rotation(rng), rng.uniform(0.005, 0.02, 3), 0.01 * h(kind_b)))
    out["nested"] = build(rows)
    rows = []  # equal shapes rotated by small angles, side by side and overlapping
    for angle in (1e-9, 1e-6, 1e-3, 3e-2):
        R = _random_rotation(rng)
        axes = rng.uniform(0.02, 0.2, 3)
        hh = h(kind_a)
        for gap in (0.3, 0.0):
            offset = R[:, 0] * (2 * axes[0] + gap)
            rows.append((np.zeros(3), R, axes, hh, offset, _rotation(rng.normal(size=3), angle) @ R, axes,
                         hh if kind_b == kind_a else h(kind_b)))
    out["equal_rotated"] = build(rows)
    rows = []  # bodies of revolution on one axis: tip to tip (separated) and interpenetrating (rings)
    for shift in (0.5, 0.25, 0.05, 0.0):
        R = _random_rotation(rng)
        a, b = rng.uniform(0.05, 0.2, 2)
        rows.append((np.zeros(3), R, np.array([a, a, 0.1]), h(kind_a), shift * R[:, 2], R, np.array([b, b, 0.08]),
                     h(kind_b)))
    out["revolution"] = build(rows)
    return out


def _nearly_touching(A, B, gaps):
    """B moved along the normal until the (exact) distance reads ``gaps``."""
    res = ri.signed_distance(A, B)
    arrays = B.arrays()
    centers = arrays["center"] + (gaps - res.distance)[:, None] * res.normal
    if isinstance(B, ri.Ellipsoid):
        return ri.Ellipsoid(centers, arrays["rotation"], arrays["semi_axes"])
    return ri.EllipticalCapsule(centers, arrays["rotation"], arrays["semi_axes"], arrays["half_length"])


@pytest.mark.parametrize("kinds", TWO_ELLIPSOID_KINDS, ids=KIND_IDS)
def test_adversarial_pairs_match_the_oracle(kinds):
    rng = np.random.default_rng(list(map(len, kinds)))
    families = adversarial(*kinds, rng)
    A, B = families["flat_and_needle"]
    families["nearly_touching"] = (A, _nearly_touching(A, B, 10.0 ** rng.uniform(-10, -6, len(A))))
    failures = []
    for name, (A, B) in families.items():
        oracle = oracle_signed_distance(A, B)
        recipe = [name] * len(A)
        failures += check_against_oracle(A, B, ri.signed_distance(A, B), oracle.distance, oracle.normal, recipe, name)
        failures += check_against_oracle(B, A, ri.signed_distance(B, A), oracle.distance, -oracle.normal, recipe,
                                         name + " (B, A)")
        ok, d_fast, pA, pB = _fast_path(A, B)
        apart = oracle.distance > 1e-9  # gaps below that may read as touching (H(u) >= 0 to rounding)
        # nearly parallel segments (within 1e-6 rad, not exactly parallel) may fall back
        parallel_ok = name == "equal_rotated" and kinds == ("elliptical_capsule", "elliptical_capsule")
        if not ok[apart].all() and not parallel_ok:
            failures.append(f"{name}: {int((~ok[apart]).sum())} separated pairs not certified")
        if np.any(ok & (oracle.distance < -1e-12)):
            failures.append(f"{name}: a penetrating pair certified as separated")
        if ok.any():
            d_search = _search([x[ok] for x in pA], [x[ok] for x in pB])
            err = np.abs(d_fast[ok] - d_search)
            if err.max() > 1e-12:
                failures.append(f"{name}: fast path and exhaustive search differ by {err.max():.3g}")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("kinds", TWO_ELLIPSOID_KINDS, ids=KIND_IDS)
def test_fast_path_certifies_separated_pairs_and_agrees_with_the_search(kinds):
    """Fallback counts per distance category on the seeded pair sets: none where the bodies are
    apart (far, near), every row where they overlap (shallow, deep)."""
    fallbacks = {}
    for category in CATEGORIES:
        ps = cached_pairs(*kinds, category, DEFAULT_N, DEFAULT_SEED)
        ok, d_fast, pA, pB = _fast_path(ps.A, ps.B)
        fallbacks[category] = int((~ok).sum())
        assert np.all(ps.distance[ok] > -1e-12), category
        if ok.any():
            d_search = _search([x[ok] for x in pA], [x[ok] for x in pB])
            assert np.abs(d_fast[ok] - d_search).max() <= 1e-12, category
            assert np.abs(d_fast[ok] - ps.distance[ok]).max() <= 1e-12, category
    assert fallbacks["far"] == 0 and fallbacks["near"] == 0, fallbacks
    assert fallbacks["shallow"] == DEFAULT_N and fallbacks["deep"] == DEFAULT_N, fallbacks


def test_fast_path_refuses_a_certificate_it_cannot_meet():
    """With a negative tolerance every row falls back: the gap is checked, never assumed."""
    ps = cached_pairs("ellipsoid", "elliptical_capsule", "far", DEFAULT_N, DEFAULT_SEED)
    ok, _, _, _ = _fast_path(ps.A, ps.B, tol=-1.0)
    assert not ok.any()


def test_subnormal_half_length_is_no_segment_for_the_witnesses():
    """A half-length whose square underflows is no segment in the fast path's problem; the witness
    points must read the other segment's multiplier, not a stale one (found by the property tests)."""
    flip = np.diag([-1.0, 1.0, -1.0])
    A = ri.EllipticalCapsule(np.zeros(3), flip, np.array([0.25, 0.25, 0.0625]), 1.1125e-313)
    B = ri.EllipticalCapsule(np.array([0.0, 0.0, 0.5]), np.diag([-1.0, -1.0, 1.0]), np.array([0.25, 0.25, 0.125]), 0.25)
    for X, Y in ((A, B), (B, A)):
        res = ri.signed_distance(X, Y)
        assert abs(res.distance - 0.0625) <= 1e-15
        assert np.linalg.norm(res.point_b - res.point_a - res.distance * res.normal) <= 1e-15


PATHS = ("exhaustive", "separated", "penetrating", "two halves", "ball")


def paths(A, B) -> np.ndarray:
    """Per row, the index in :data:`PATHS` of the solver that answers it in the public call."""
    pA = [np.ascontiguousarray(x) for x in pack(A)]
    pB = [np.ascontiguousarray(x) for x in pack(B)]
    path = np.zeros(len(A), np.int64)
    fast_path_rows(pA[0], pA[1], pA[3], pA[4], pA[5], pB[0], pB[1], pB[3], pB[4], pB[5], CERTIFICATE_TOL, path)
    # an ellipsoid with three equal semi-axes is a ball: the public call gives its rows to the kernels
    # of round shapes
    path[_spherical(pA[4]) | _spherical(pB[4])] = PATHS.index("ball")
    return path


def _spherical(semi_axes):
    return (semi_axes[:, 0] == semi_axes[:, 1]) & (semi_axes[:, 1] == semi_axes[:, 2])


def fallback_counts(kinds, n=DEFAULT_N, seed=DEFAULT_SEED) -> dict[str, dict[str, int]]:
    """``{category: {path: rows}}`` on the seeded pair sets of one pair type (both argument orders)."""
    counts = {}
    for category in CATEGORIES:
        ps = cached_pairs(*kinds, category, n, seed)
        path = np.concatenate([paths(ps.A, ps.B), paths(ps.B, ps.A)])
        counts[category] = {name: int((path == k).sum()) for k, name in enumerate(PATHS)}
    return counts


def _pairs_under_test(kinds, rng):
    """The adversarial families, the nearly touching ones on both sides of contact, and the seeded sets."""
    families = adversarial(*kinds, rng)
    A, B = families["flat_and_needle"]
    gaps = 10.0 ** rng.uniform(-10, -6, len(A))
    families["nearly_touching"] = (A, _nearly_touching(A, B, gaps))
    families["barely_overlapping"] = (A, _nearly_touching(A, B, -gaps))
    for category in CATEGORIES:
        ps = cached_pairs(*kinds, category, DEFAULT_N, DEFAULT_SEED)
        families[category] = (ps.A, ps.B)
    return families


def test_a_spherical_ellipsoid_is_a_ball():
    """An ellipsoid whose three semi-axes are equal is answered as the sphere it is (an elliptical
    capsule: as the capsule), in the batch call and the indexed one, in both orders, near and in
    contact: the same distance, witnesses and normal as the round shape, and the exhaustive
    two-ellipsoid search's distance."""
    rng = np.random.default_rng(11)
    n = 300
    rot = np.array([_random_rotation(rng) for _ in range(n)])
    centers = rng.normal(size=(n, 3)) * 0.08
    rho = rng.uniform(0.005, 0.08, n)
    half = rng.uniform(0.0, 0.1, n)
    other = ri.EllipticalCapsule(rng.normal(size=(n, 3)) * 0.08, np.array([_random_rotation(rng) for _ in range(n)]),
                                 rng.uniform(0.005, 0.1, (n, 3)), rng.uniform(0.0, 0.1, n))
    as_ellipsoid = ri.Ellipsoid(centers, rot, np.repeat(rho[:, None], 3, axis=1))
    as_capsule_ec = ri.EllipticalCapsule(centers, rot, np.repeat(rho[:, None], 3, axis=1), half)
    axis = rot[:, :, 2] * half[:, None]
    for spherical, round_shape in ((as_ellipsoid, ri.Sphere(centers, rho)),
                                   (as_capsule_ec, ri.Capsule(centers - axis, centers + axis, rho))):
        for A, B, A_round, B_round in ((spherical, other, round_shape, other), (other, spherical, other, round_shape)):
            got = ri.signed_distance(A, B)
            want = ri.signed_distance(A_round, B_round)
            np.testing.assert_allclose(got.distance, want.distance, rtol=0, atol=1e-12)
            for field in ("point_a", "point_b", "normal"):
                np.testing.assert_allclose(getattr(got, field), getattr(want, field), rtol=0, atol=1e-9)
            volumes = ri.distance.pack_volumes(A, B)
            idx = ri.distance.signed_distance_indexed(volumes, np.arange(n), n + np.arange(n))
            np.testing.assert_allclose(idx.distance, want.distance, rtol=0, atol=1e-12)
            pA = [np.ascontiguousarray(x) for x in pack(A)]
            pB = [np.ascontiguousarray(x) for x in pack(B)]
            np.testing.assert_allclose(got.distance, _search(pA, pB), rtol=0, atol=1e-11)
    # and two of them: two spheres
    got = ri.signed_distance(as_ellipsoid, as_ellipsoid.translated([0.01, 0.0, 0.0]))
    want = ri.signed_distance(ri.Sphere(centers, rho), ri.Sphere(centers + [0.01, 0.0, 0.0], rho))
    np.testing.assert_allclose(got.distance, want.distance, rtol=0, atol=1e-15)


@pytest.mark.parametrize("kinds", TWO_ELLIPSOID_KINDS, ids=KIND_IDS)
def test_public_call_answers_as_the_packed_call(kinds):
    """The public batch call reads the shapes' own arrays (no packed copy): on the families under test,
    spherical ellipsoids and zero half-lengths among them, in both orders, it returns the packed call's
    results bit for bit, and so does the parallel variant."""
    rng = np.random.default_rng(12)
    families = _pairs_under_test(kinds, rng)
    A, B = families["concentric"]
    n = len(A)
    arrays = A.arrays()
    ball_like = {k: np.array(v) for k, v in arrays.items()}
    ball_like["semi_axes"][: n // 2] = ball_like["semi_axes"][: n // 2, :1]  # three equal semi-axes
    if "half_length" in ball_like:
        ball_like["half_length"][n // 4:] = 0.0
    families["spherical"] = (type(A)(**ball_like), B)
    for name, (A, B) in families.items():
        for X, Y in ((A, B), (B, A)):
            want = ri.signed_distance_packed(pack(X), pack(Y))
            for got in (ri.signed_distance(X, Y), ri.signed_distance(X, Y, parallel=True)):
                for field, a, b in zip(want._fields, got, want, strict=True):
                    assert np.array_equal(a, b), f"{name}: {field}"


def _agreement_with_the_search(families, path_of_interest, what):
    """Rows of each family (both argument orders) whose fast-path outcome ``path_of_interest`` selects,
    answered by the public call: their distances against the exhaustive search on its own (1e-11 m), the
    witness residual ``|point_b - point_a - distance * normal|`` (1e-11 m) and unit normals. Returns
    ``(rows used, failures)``."""
    failures = []
    used = 0
    for name, (A0, B0) in families.items():
        for A, B, label in ((A0, B0, name), (B0, A0, name + " (B, A)")):
            rows = np.nonzero(path_of_interest(paths(A, B)))[0]
            used += len(rows)
            if not len(rows):
                continue
            A, B = A[rows], B[rows]
            res = ri.signed_distance(A, B)
            pA = [np.ascontiguousarray(x) for x in pack(A)]
            pB = [np.ascontiguousarray(x) for x in pack(B)]
            err = np.abs(res.distance - _search(pA, pB))
            if err.max() > 1e-11:
                failures.append(f"{label}: {what} and exhaustive search differ by {err.max():.3g} m")
            resid = np.linalg.norm(res.point_b - res.point_a - res.distance[:, None] * res.normal, axis=1)
            if resid.max() > 1e-11:
                failures.append(f"{label}: witness residual {resid.max():.3g} m")
            if np.abs(np.linalg.norm(res.normal, axis=1) - 1.0).max() > 1e-12:
                failures.append(f"{label}: normal not unit")
    return used, failures


@pytest.mark.parametrize("kinds", TWO_ELLIPSOID_KINDS, ids=KIND_IDS)
def test_penetrating_path_agrees_with_the_search(kinds):
    """Every row the penetrating (and touching) path certifies gives the exhaustive search's distance,
    and witness points with ``point_b - point_a = distance * normal``, in both argument orders; rows it
    refuses are answered by the search itself."""
    rng = np.random.default_rng([7, *map(len, kinds)])
    used, failures = _agreement_with_the_search(_pairs_under_test(kinds, rng), lambda path: path >= 2,
                                                "penetrating path")
    assert used > 0, "the penetrating path certified no row at all"
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("kinds", TWO_ELLIPSOID_KINDS, ids=KIND_IDS)
def test_fallback_seeded_by_the_fast_path_agrees_with_the_search(kinds):
    """Rows the fast paths refuse go to the exhaustive search started where their last walk ended (which
    skips the polishes when that point is certified stationary and stays the best): the distance of the
    search on its own, and witness points with ``point_b - point_a = distance * normal``."""
    rng = np.random.default_rng([11, *map(len, kinds)])
    # random body-sized pairs add the refused rows the seeded sets have too few of
    random = (body_sized_batch(kinds[0], 12_000, rng), body_sized_batch(kinds[1], 12_000, rng))
    families = {**_pairs_under_test(kinds, rng), "random body-sized": random}
    used, failures = _agreement_with_the_search(families, lambda path: path == 0, "seeded search")
    assert used >= 10, f"only {used} rows fell back: too few to test"
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("kinds", TWO_ELLIPSOID_KINDS, ids=KIND_IDS)
def test_paths_by_category(kinds):
    """Far and near pairs never fall back (the separated path certifies them, or the penetrating one
    first when the centre line does not prove them apart); overlapping rows never take the separated
    path (its certificate needs ``H(u) < 0``); every row is answered by exactly one path."""
    counts = fallback_counts(kinds)
    for category, row in counts.items():
        assert sum(row.values()) == 2 * DEFAULT_N, (category, row)
    assert counts["far"]["exhaustive"] == counts["near"]["exhaustive"] == 0, counts
    assert counts["far"]["separated"] > 0 and counts["near"]["separated"] > 0, counts
    assert counts["shallow"]["separated"] == counts["deep"]["separated"] == 0, counts


def _pair_problems(A, B):
    """``(i, c, r, L, S, k, scale)`` per row of a two-ellipsoid batch: the support-function problem of
    ``two_ellipsoid.pair_problem``."""
    from reference_impl._kernels import two_ellipsoid as te

    pA = [np.ascontiguousarray(x) for x in pack(A)]
    pB = [np.ascontiguousarray(x) for x in pack(B)]
    for i in range(len(A)):
        c, L, S = np.empty(3), np.empty((2, 3, 3)), np.zeros((2, 3))
        r, k, scale = te.pair_problem(pA[0], pA[1], pA[3], pA[4], pA[5], pB[0], pB[1], pB[3], pB[4], pB[5], i, c,
                                      L, S)
        yield i, c, r, L, S, k, scale


def _folded_body_cases(kinds, rng):
    """``(c, r, L, S, k, u, xi0, xi1, twist, scale)`` per row of the pairs under test: the problem, a
    stationary point of ``H`` where the walk reaches one (else a random direction: the body is a valid
    bound anywhere), and the aligned twist there."""
    from reference_impl._kernels import two_ellipsoid as te

    cases = []
    for A, B in _pairs_under_test(kinds, rng).values():
        for _i, c, r, L, S, k, scale in _pair_problems(A, B):
            _best, s0, s1, s2 = te._best_start(c, r, L, S, k)
            done, u0, u1, u2, _h, _w, xi0, xi1 = te.stationary_point(c, r, L, S, k, CERTIFICATE_TOL * scale,
                                                                      s0, s1, s2, np.empty((12, 3)))
            u = np.array([u0, u1, u2])
            if not done:
                u = rng.normal(size=3)
                u /= np.linalg.norm(u)
                xi0 = xi1 = np.nan
            twist = te._aligned_twist(L, *u, False, np.empty((3, 3)))
            cases.append((c, r, L, S, k, u, xi0, xi1, twist, scale))
    return cases


@pytest.mark.parametrize("kinds", TWO_ELLIPSOID_KINDS, ids=KIND_IDS)
def test_exact_walk_reaches_a_stationary_point_on_random_pairs(kinds):
    """From the best cheap start, the exact walk (``stationary_point``) ends at a stationary point, with
    its witness within the tolerance, on every penetrating row of 20 000 random body-sized pairs,
    flat valleys included (where ``H`` curves down, the flipped model's steps are grown while ``H``
    falls; without that the walk ran out of steps on such rows)."""
    from reference_impl._kernels import two_ellipsoid as te

    rng = np.random.default_rng([29, *map(len, kinds)])
    A, B = body_sized_batch(kinds[0], 20_000, rng), body_sized_batch(kinds[1], 20_000, rng)
    work = np.empty((12, 3))
    penetrating = 0
    failed = []
    for i, c, r, L, S, k, scale in _pair_problems(A, B):
        best, s0, s1, s2 = te._best_start(c, r, L, S, k)
        if not best > 0.0:
            continue  # a start proves the pair apart (or touching)
        penetrating += 1
        tol = CERTIFICATE_TOL * scale
        done, _u0, _u1, _u2, h, witness, _xi0, _xi1 = te.stationary_point(c, r, L, S, k, tol, s0, s1, s2, work)
        if not (done and witness <= tol and h <= best):
            failed.append(i)
    assert penetrating >= 500, penetrating
    assert not failed, f"{len(failed)} of {penetrating} walks did not end: rows {failed[:10]}"


@pytest.mark.parametrize("kinds", TWO_ELLIPSOID_KINDS, ids=KIND_IDS)
def test_ball_in_folded_body_agrees_with_the_bodys_exact_minimum(kinds):
    """The S-lemma test of the one-ellipsoid inner bodies (``ball_in_folded_body``, the segments off their
    kink circles folded in or by their linear minorants) against three oracles: a dense sample of its
    body ``G`` (the ellipsoid with the kinks' extra axes, rebuilt here from the multipliers), a dense
    sample of ``H``, and the exact minimum of the body without the extra axes (``inner_bound``, by the
    eigen-decomposition and the one-ellipsoid solvers), which is below ``G``'s. It never proves a target
    above either sampled minimum, whatever the target, and it proves the certificate's own target
    ``H(u) - tol`` wherever that exact minimum clears it by half the tolerance (the body touches ``M`` at
    ``u``, where its multiplier is the right one). With segments, the linear minorants prove rows the
    folded body does not."""
    from reference_impl._kernels import two_ellipsoid as te

    rng = np.random.default_rng([13, *map(len, kinds)])
    sphere = rng.normal(size=(20_000, 3))
    sphere /= np.linalg.norm(sphere, axis=1)[:, None]
    work = np.empty((9, 3))
    touching = missed = only_linear = 0
    failures = []
    for c, r, L, S, k, u, xi0, xi1, twist, scale in _folded_body_cases(kinds, rng):
        tol = CERTIFICATE_TOL * scale
        certificate_target = te._h(c, r, L, S, k, *u) - tol
        sampled_h = (sphere @ c + r + np.linalg.norm(sphere @ L[0], axis=1) + np.linalg.norm(sphere @ L[1], axis=1)
                     + np.abs(sphere @ S[:k].T).sum(axis=1)).min()
        proved = {}
        for fold in (True, False):
            keep = -1 if fold else te.LINEAR_SEGMENTS
            exact, _g0, _g1, _g2 = te.inner_bound(c, r, L, S, k, *u, twist, False, keep, xi0, xi1, 0.0, 0.0, 0.0,
                                                  -np.inf, np.bool_(False), work)
            cx, cy, cz = te._inner_body(c, L, S, k, *u, twist, False, keep, xi0, xi1, 0.0, 0.0, 0.0, work)
            axes = [work[0:3].copy()]
            for j, xi in enumerate((xi0, xi1)[:k]):
                if xi == xi:  # on its kink circle: the rest of |s . v| beside xi s . v, as an extra axis
                    axes.append((1.0 - min(1.0, abs(xi))) * S[j][:, None])
            sampled = (sphere @ np.array([cx, cy, cz]) + r + np.linalg.norm(sphere @ np.hstack(axes), axis=1)).min()
            for target in (certificate_target, exact - 1e-9 * scale, exact - 1e-3 * scale, sampled + 1e-12 * scale,
                           exact + 1e-6 * scale):
                if te.ball_in_folded_body(c, r, L, S, k, *u, twist, xi0, xi1, target, np.bool_(fold), work) and (
                        target > sampled or target > sampled_h):
                    failures.append(f"fold={fold}: proved {target:.17g} above the sampled minima {sampled:.17g} "
                                    f"(G), {sampled_h:.17g} (H)")
            proved[fold] = te.ball_in_folded_body(c, r, L, S, k, *u, twist, xi0, xi1, certificate_target,
                                                  np.bool_(fold), work)
            if exact >= certificate_target + 0.5 * tol and certificate_target > r:
                touching += 1
                missed += not proved[fold]
        only_linear += proved[False] and not proved[True]
    assert not failures, "\n".join(failures[:10])
    assert touching >= 40, f"only {touching} bodies touch M at u: too few to test"
    assert missed == 0, f"{missed} of {touching} touching bodies did not prove H(u) - tol"
    if kinds[1] == "elliptical_capsule":
        assert only_linear >= 1, "the linear minorants proved no row the folded body does not"


def _body_support(v, centre, LG, segments):
    """``G - r`` of an inner body (centre (3,), ``L_G`` (3, 3), exact segments (m, 3)) at the rows of ``v`` (n, 3)."""
    return v @ centre + np.linalg.norm(v @ LG, axis=1) + np.abs(v @ segments.T).sum(axis=1)


def _second_difference(f, u, d, step):
    """The second difference of ``f`` along the great circle through the unit ``u`` in the unit tangent ``d``."""
    v = np.array([np.cos(step) * u + np.sin(step) * d, np.cos(step) * u - np.sin(step) * d, u])
    fv = f(v)
    return (fv[0] + fv[1] - 2.0 * fv[2]) / step**2


@pytest.mark.parametrize("kinds", TWO_ELLIPSOID_KINDS, ids=KIND_IDS)
def test_saddle_flags_the_bodies_that_curve_down_and_never_certify(kinds):
    """``_saddle`` on the schedule's inner bodies (both aligned twists, every choice of kept segments) at
    the pairs under test, against second differences of ``G`` along great circles through ``u`` (an
    oracle that knows no derivative; along the kink circle alone where a kept segment is on it): a
    body that curves down by more than ``1e-3`` of the pair's size is flagged, one that curves up by
    as much is not, and no flagged body has an exact minimum (``inner_bound``) that reaches
    ``H(u) - tol``, so the schedule loses no certificate by skipping them here."""
    from reference_impl._kernels import two_ellipsoid as te

    rng = np.random.default_rng([19, *map(len, kinds)])
    work = np.empty((9, 3))
    step = 1e-4
    flagged = certifying = 0
    failures = []
    for c, r, L, S, k, u, xi0, xi1, _twist, scale in _folded_body_cases(kinds, rng):
        target = te._h(c, r, L, S, k, *u) - CERTIFICATE_TOL * scale
        e1 = np.cross(u, rng.normal(size=3))
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        for reflect in (False, True):
            twist = te._aligned_twist(L, *u, reflect, np.empty((3, 3)))
            for keep in (-1, *range(k), *((te.BOTH_SEGMENTS,) if k == 2 else ())):
                exact, _g0, _g1, _g2 = te.inner_bound(c, r, L, S, k, *u, twist, reflect, keep, xi0, xi1,
                                                      0.0, 0.0, 0.0, -np.inf, np.bool_(False), work)
                cx, cy, cz = te._inner_body(c, L, S, k, *u, twist, reflect, keep, xi0, xi1, 0.0, 0.0, 0.0, work)
                LG = work[0:3].copy()
                saddle = te._saddle(cx, cy, cz, LG, S, k, keep, xi0, xi1, 0.0, 0.0, 0.0, *u)
                certifying += exact >= target
                flagged += saddle
                if saddle and exact >= target:
                    failures.append(f"a flagged body certifies: {exact:.17g} >= {target:.17g}")
                kept = [j for j in range(k) if j == keep or keep == te.BOTH_SEGMENTS]
                on = [j for j in kept if (xi0, xi1)[j] == (xi0, xi1)[j] or abs(S[j] @ u) <= 1e-6 * np.linalg.norm(S[j])]
                near = [j for j in kept if j not in on and abs(S[j] @ u) <= 10.0 * step * np.linalg.norm(S[j])]
                if len(on) > 1 or near:
                    continue  # a corner (no smooth direction), or a kink the differences would cross

                body = functools.partial(_body_support, centre=np.array([cx, cy, cz]), LG=LG, segments=S[kept])
                if on:
                    d = np.cross(u, S[on[0]])
                    curvature = _second_difference(body, u, d / np.linalg.norm(d), step)
                else:
                    # the Riemannian Hessian in the basis e1, e2, and its least eigenvalue
                    h11, h22 = _second_difference(body, u, e1, step), _second_difference(body, u, e2, step)
                    h12 = _second_difference(body, u, (e1 + e2) / np.sqrt(2.0), step) - 0.5 * (h11 + h22)
                    curvature = np.linalg.eigvalsh(np.array([[h11, h12], [h12, h22]]))[0]
                if curvature < -1e-3 * scale and not saddle or curvature > 1e-3 * scale and saddle:
                    failures.append(f"curvature {curvature / scale:.3g} x size, flagged {saddle} (k={k}, keep={keep})")
    assert not failures, "\n".join(failures[:10])
    assert flagged >= 20 and certifying >= 100, (flagged, certifying)


@pytest.mark.parametrize("kinds", TWO_ELLIPSOID_KINDS[1:], ids=KIND_IDS[1:])
def test_two_halves_fail_where_the_half_bodies_curve_down(kinds):
    """Where ``_half_bodies_curve_down`` holds at a stationary point ``u`` whose schedule fails, the
    penetrating path of a pair with segments skips the two halves (not the second walk, which may find
    a lower basin): on the pairs under test and random body-sized pairs, the two halves (with the second
    basin the walk from the failed body's minimiser finds) never certify there. (Without segments the halves also try the
    twist grid, which can hold where the aligned bodies do not: concentric pairs; they are not skipped.)"""
    from reference_impl._kernels import two_ellipsoid as te

    rng = np.random.default_rng([23, *map(len, kinds)])
    A, B = body_sized_batch(kinds[0], 30_000, rng), body_sized_batch(kinds[1], 30_000, rng)
    families = {**_pairs_under_test(kinds, rng), "random body-sized": (A, B)}
    work = np.empty((12, 3))
    skipped = 0
    for A, B in families.values():
        for _i, c, r, L, S, k, scale in _pair_problems(A, B):
            tol = CERTIFICATE_TOL * scale
            _best, s0, s1, s2 = te._best_start(c, r, L, S, k)
            done, u0, u1, u2, h, witness, xi0, xi1 = te.stationary_point(c, r, L, S, k, tol, s0, s1, s2, work)
            if not (done and witness <= tol and h > 0.0):
                continue
            if not te._half_bodies_curve_down(c, L, S, k, u0, u1, u2, xi0, xi1, np.empty((9, 3))):
                continue
            lower, g0, g1, g2 = te._best_inner_bound(c, r, L, S, k, u0, u1, u2, xi0, xi1, h - tol, 0.0, 0.0, 0.0,
                                                     np.empty((9, 3)), np.bool_(False))
            if lower >= h - tol or te._h(c, r, L, S, k, g0, g1, g2) < h - tol:
                continue
            done, v0, v1, v2, hv, _w, yi0, yi1 = te.stationary_point(c, r, L, S, k, tol, g0, g1, g2, work)
            if not done or hv < h - tol:
                continue
            skipped += 1
            assert not te._two_halves(c, r, L, S, k, u0, u1, u2, xi0, xi1, v0, v1, v2, yi0, yi1, h - tol,
                                      np.empty((9, 3)))
    assert skipped >= 4, f"only {skipped} rows skip the two halves: too few to test"


@pytest.mark.parametrize("kinds", TWO_ELLIPSOID_KINDS, ids=KIND_IDS)
def test_inner_bound_schedule_stops_at_a_lower_minimiser(kinds):
    """At a stationary point ``u`` of ``H`` above the global minimum (the walk ended in a shallower basin),
    the schedule of inner bodies (``_best_inner_bound``) never certifies ``H(u) - tol``, and in most such
    rows it returns the direction of a body's minimum where ``H`` is below that target (it stops at the
    first), where the walk restarts. Such rows are found among random body-sized pairs by the exact
    distance."""
    from reference_impl._kernels import two_ellipsoid as te

    rng = np.random.default_rng([17, *map(len, kinds)])
    A, B = body_sized_batch(kinds[0], 20_000, rng), body_sized_batch(kinds[1], 20_000, rng)
    exact = -ri.signed_distance(A, B).distance
    pA = [np.ascontiguousarray(x) for x in pack(A)]
    pB = [np.ascontiguousarray(x) for x in pack(B)]
    shallow = lower_found = 0
    for i in np.nonzero(exact > 0.0)[0]:
        c, L, S = np.empty(3), np.empty((2, 3, 3)), np.zeros((2, 3))
        r, k, scale = te.pair_problem(pA[0], pA[1], pA[3], pA[4], pA[5], pB[0], pB[1], pB[3], pB[4], pB[5], i,
                                      c, L, S)
        tol = CERTIFICATE_TOL * scale
        _best, s0, s1, s2 = te._best_start(c, r, L, S, k)
        done, u0, u1, u2, h, witness, xi0, xi1 = te.stationary_point(c, r, L, S, k, tol, s0, s1, s2,
                                                                      np.empty((12, 3)))
        if not (done and witness <= tol and h > exact[i] + 1e-6 * scale):
            continue
        shallow += 1
        lower, g0, g1, g2 = te._best_inner_bound(c, r, L, S, k, u0, u1, u2, xi0, xi1, h - tol, 0.0, 0.0, 0.0,
                                                 np.empty((9, 3)), np.bool_(True))
        assert lower < h - tol, (i, lower, h)
        lower_found += te._h(c, r, L, S, k, g0, g1, g2) < h - tol
    assert shallow >= 2, f"only {shallow} rows whose walk ends above the global minimum"
    assert lower_found >= 0.5 * shallow, f"a lower direction returned in {lower_found} of {shallow} rows"
