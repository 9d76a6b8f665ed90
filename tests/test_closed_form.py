"""Closed-form answers, equivalences, scalar-vs-batch identity, and the oracle's own credentials.

Every closed-form case runs against both the exact kernels (``ri.signed_distance``) and the test
oracle (:mod:`oracle`), so the oracle is shown to be right before it judges the kernels. The
``test_oracle_*`` tests compare the oracle with references that do not use the support function at
all (segment-segment distance in extended precision, Eberly's point-ellipsoid bisection, the primal
closest-point search of :func:`oracle.closest_points`) on random pairs, at 1e-11 relative to the
shapes' size.
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest
from oracle import (
    closest_points,
    g_value,
    inside_residual,
    oracle_signed_distance,
    shape_size,
    surface_residual,
)
from pairgen import DEFAULT_N as SHARED_N
from pairgen import DEFAULT_SEED as SHARED_SEED
from pairgen import EQUIVALENCES, build_shape, cached_pairs, random_shapes, translate

import reference_impl as ri
from reference_impl import PAIR_KINDS
from scabench.geometry import random_rotations

LD = np.longdouble
ORACLE_REL = 1e-11  # oracle accuracy target, relative to the size of the shapes
KERNEL_TOL = 1e-9  # m, for shapes up to 50 cm


def kernel_sd(A, B) -> float | np.ndarray:
    return ri.signed_distance(A, B).distance


def oracle_sd(A, B) -> float | np.ndarray:
    return oracle_signed_distance(A, B).distance


class Impl:
    """A signed-distance implementation under test and the tolerance it is held to.

    The kernels are held to the contract (1e-9 m for shapes up to 50 cm, scaled with size), the
    oracle to 1e-12 m per 50 cm (its measured error is ~1e-16 m).
    """

    def __init__(self, name, fn, tol):
        self.name, self.fn, self.base_tol = name, fn, tol

    def __call__(self, A, B):
        return self.fn(A, B)

    def tol(self, scale: float = 0.5) -> float:
        """Absolute tolerance for shapes of ``scale`` metres."""
        return self.base_tol * max(1.0, scale / 0.5)

    def __repr__(self) -> str:
        return self.name


IMPLS = {"kernel": Impl("kernel", kernel_sd, KERNEL_TOL), "oracle": Impl("oracle", oracle_sd, 1e-12)}


@pytest.fixture(params=list(IMPLS), ids=list(IMPLS))
def sd(request) -> Impl:
    """Signed distance by the kernels or by the oracle (call it; ``sd.tol(scale)`` is its tolerance)."""
    return IMPLS[request.param]


def _rx(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


ROTATION = _rz(0.4) @ _ry(-1.1) @ _rx(0.3)  # a generic frame for the rotated variants


# ==============================================================================================
# Independent references (no support function)
# ==============================================================================================


def segment_distance(p0, p1, q0, q1) -> np.ndarray:
    """Distance between segments p0-p1 and q0-q1 (batched, (N, 3) each), in extended precision.

    The minimum of the convex quadratic ``|p(s) - q(t)|^2`` over the unit square is attained at the
    interior stationary point or on an edge; each edge minimum is a clamped projection. Taking the
    minimum over the five candidates is exact; long double keeps near-parallel rounding ~1e-19.
    """
    p0, p1, q0, q1 = (np.asarray(x, dtype=LD).reshape(-1, 3) for x in (p0, p1, q0, q1))
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0

    def dot(x, y):
        return (x * y).sum(axis=1)

    def dist(s, t):
        v = p0 + s[:, None] * d1 - (q0 + t[:, None] * d2)
        return np.sqrt(dot(v, v))

    a, e, b, c, f = dot(d1, d1), dot(d2, d2), dot(d1, d2), dot(d1, r), dot(d2, r)
    one = LD(1)
    den = a * e - b * b
    ok = den > 0
    s = np.where(ok, (b * f - c * e) / np.where(ok, den, one), 0)
    t = np.where(ok, (a * f - b * c) / np.where(ok, den, one), 0)
    inside = ok & (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    cands = [np.where(inside, dist(s, t), LD(np.inf))]
    for s0 in (LD(0), LD(1)):
        s = np.full(len(a), s0)
        t = np.clip(np.where(e > 0, (b * s + f) / np.where(e > 0, e, one), 0), 0, 1)
        cands.append(dist(s, t))
    for t0 in (LD(0), LD(1)):
        t = np.full(len(a), t0)
        s = np.clip(np.where(a > 0, (b * t - c) / np.where(a > 0, a, one), 0), 0, 1)
        cands.append(dist(s, t))
    return np.min(cands, axis=0).astype(np.float64)


def point_ellipsoid_sd(q, e, iters: int = 96) -> np.ndarray:
    """Signed distance of local points ``q`` (N, 3) to axis-aligned ellipsoids of semi-axes ``e``.

    Eberly, "Distance from a point to an ellipse, an ellipsoid, or a hyperellipsoid": the closest
    point is ``x_i = e_i^2 y_i / (t + e_i^2)`` where t is the unique root of
    ``F(t) = sum (e_i y_i / (t + e_i^2))^2 - 1`` on ``(-e_min^2, inf)``; bisection in long double.
    Valid for points off the coordinate planes (all |q_i| > 0), inside or outside.
    """
    y = np.abs(np.asarray(q, dtype=LD))
    e = np.asarray(e, dtype=LD)
    k = np.argmin(e, axis=1)
    emin = e[np.arange(len(e)), k]
    lo = -emin**2 + emin * y[np.arange(len(y)), k]
    hi = -emin**2 + np.sqrt(((e * y) ** 2).sum(axis=1))
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        big = (((e * y) / (mid[:, None] + e * e)) ** 2).sum(axis=1) > 1
        lo, hi = np.where(big, mid, lo), np.where(big, hi, mid)
    t = 0.5 * (lo + hi)
    x = e * e * y / (t[:, None] + e * e)
    d = np.sqrt(((x - y) ** 2).sum(axis=1))
    inside = ((y / e) ** 2).sum(axis=1) < 1
    return np.where(inside, -d, d).astype(np.float64)


def point_elliptical_capsule_gap(q, e, h, iters: int = 70) -> np.ndarray:
    """Distance of *outside* local points q to an elliptical capsule: min over |tau| <= h of the
    point-ellipsoid distance of ``q - tau e_z`` (convex in tau; golden section, then the minimum)."""
    q = np.asarray(q, dtype=np.float64)
    lo, hi = -np.asarray(h, dtype=np.float64), np.asarray(h, dtype=np.float64)

    def f(tau):
        return point_ellipsoid_sd(q - tau[:, None] * np.array([0.0, 0.0, 1.0]), e)

    g = (np.sqrt(5.0) - 1.0) / 2.0
    for _ in range(iters):
        c, d = hi - g * (hi - lo), lo + g * (hi - lo)
        left = f(c) <= f(d)
        lo, hi = np.where(left, lo, c), np.where(left, d, hi)
    return np.minimum.reduce([f(0.5 * (lo + hi)), f(-np.asarray(h, float)), f(np.asarray(h, float))])


# ==============================================================================================
# Closed forms (kernel and oracle)
# ==============================================================================================


@pytest.mark.parametrize(
    "c2,r1,r2,expected",
    [
        ([0.5, 0.0, 0.0], 0.1, 0.2, 0.2),
        ([0.1, 0.2, -0.2], 0.05, 0.1, 0.15),
        ([0.0, 0.3, 0.0], 0.1, 0.2, 0.0),
        ([0.0, 0.0, 0.25], 0.1, 0.2, -0.05),
        ([0.01, 0.0, 0.0], 0.1, 0.25, -0.34),
        ([0.0, 0.0, 0.0], 0.1, 0.25, -0.35),
    ],
    ids=["apart", "apart-diagonal", "touching", "shallow", "nested", "concentric"],
)
def test_sphere_sphere(sd, c2, r1, r2, expected):
    A, B = ri.Sphere([0.0, 0.0, 0.0], r1), ri.Sphere(c2, r2)
    assert abs(sd(A, B) - expected) <= sd.tol()


def test_sphere_sphere_witnesses():
    res = ri.signed_distance(ri.Sphere([0.1, 0.2, 0.3], 0.1), ri.Sphere([0.1, 0.7, 0.3], 0.15))
    assert abs(res.distance - 0.25) <= KERNEL_TOL
    assert np.allclose(res.point_a, [0.1, 0.3, 0.3], rtol=0.0, atol=KERNEL_TOL)
    assert np.allclose(res.point_b, [0.1, 0.55, 0.3], rtol=0.0, atol=KERNEL_TOL)
    assert np.allclose(res.normal, [0.0, 1.0, 0.0], rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("rotated", [False, True], ids=["axis-aligned", "rotated"])
@pytest.mark.parametrize(
    "gap_along_axis,expected",
    [(0.3, 0.3 - 0.05 - 0.08), (0.13, 0.0), (0.1, -0.03), (-0.2, -0.13)],
    ids=["apart", "touching", "shallow", "overlapping"],
)
def test_coaxial_capsules(sd, gap_along_axis, expected, rotated):
    """Capsules on one line: end gap minus radii; overlapping segments give -(r1 + r2)."""
    R = ROTATION if rotated else np.eye(3)
    z = R[:, 2]
    A = ri.Capsule(-0.2 * z, 0.0 * z, 0.05)
    B = ri.Capsule(gap_along_axis * z, (gap_along_axis + 0.3) * z, 0.08)
    assert abs(sd(A, B) - expected) <= sd.tol()


@pytest.mark.parametrize("rotated", [False, True], ids=["axis-aligned", "rotated"])
@pytest.mark.parametrize("height", [0.5, 0.13, 0.1, 0.0, -0.02], ids=["apart", "touching", "shallow", "crossing", "crossed"])
def test_crossing_capsules(sd, height, rotated):
    """Perpendicular segments whose interiors face each other: sd = |height| - r1 - r2."""
    R = ROTATION if rotated else np.eye(3)
    x, y, z = R.T
    A = ri.Capsule(-0.3 * x, 0.2 * x, 0.05)
    B = ri.Capsule(height * z - 0.1 * y, height * z + 0.4 * y, 0.08)
    assert abs(sd(A, B) - (abs(height) - 0.13)) <= sd.tol()


@pytest.mark.parametrize("offset", [0.4, 0.13, 0.05], ids=["apart", "touching", "penetrating"])
def test_parallel_capsules(sd, offset):
    """Parallel, overlapping extents: sd = offset - r1 - r2 (witness points are not unique)."""
    A = ri.Capsule([0.0, 0.0, -0.2], [0.0, 0.0, 0.2], 0.05)
    B = ri.Capsule([offset, 0.0, -0.1], [offset, 0.0, 0.3], 0.08)
    assert abs(sd(A, B) - (offset - 0.13)) <= sd.tol()


AXES = np.array([0.2, 0.12, 0.05])  # a > b > c


@pytest.mark.parametrize("rotated", [False, True], ids=["axis-aligned", "rotated"])
@pytest.mark.parametrize("axis", [0, 1, 2], ids=["x", "y", "z"])
@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["+", "-"])
@pytest.mark.parametrize("gap", [0.1, 1e-7, 0.0, -1e-7, -0.01], ids=["apart", "near", "touching", "shallow", "pen"])
def test_ellipsoid_vs_sphere_on_each_axis(sd, axis, sign, gap, rotated):
    """Sphere centred on a principal axis outside the ellipsoid: sd = |t| - a_axis - r."""
    R = ROTATION if rotated else np.eye(3)
    r = 0.03
    t = AXES[axis] + r + gap  # > AXES[axis]: the centre is outside, the vertex is the nearest point
    E = ri.Ellipsoid([0.1, -0.2, 0.3], R, AXES)
    S = ri.Sphere(np.array([0.1, -0.2, 0.3]) + sign * t * R[:, axis], r)
    assert abs(sd(E, S) - gap) <= sd.tol()
    assert abs(sd(S, E) - gap) <= sd.tol()


@pytest.mark.parametrize("rotated", [False, True], ids=["axis-aligned", "rotated"])
@pytest.mark.parametrize("depth_offset", [0.0, 0.01, 0.04], ids=["centre", "1cm", "4cm"])
def test_sphere_inside_ellipsoid_on_minor_axis(sd, depth_offset, rotated):
    """Centre inside on the shortest axis: the nearest boundary point is that axis' vertex."""
    R = ROTATION if rotated else np.eye(3)
    r = 0.01
    E = ri.Ellipsoid([0.0, 0.0, 0.0], R, AXES)
    S = ri.Sphere(depth_offset * R[:, 2], r)
    expected = -(AXES[2] - depth_offset) - r
    assert abs(sd(E, S) - expected) <= sd.tol()


@pytest.mark.parametrize("scale", [1.0, 0.01], ids=["fcl-units", "metres"])
@pytest.mark.parametrize("x,expected", [(40.0, 10.0), (30.1, 0.1), (29.9, -0.1)], ids=["40", "30.1", "29.9"])
def test_fcl_ellipsoid_ellipsoid(sd, x, expected, scale):
    """FCL's test: Ellipsoid(20, 40, 50) vs Ellipsoid(10, 10, 10) translated along x."""
    A = ri.Ellipsoid([0.0, 0.0, 0.0], np.eye(3), np.array([20.0, 40.0, 50.0]) * scale)
    B = ri.Ellipsoid([x * scale, 0.0, 0.0], np.eye(3), np.array([10.0, 10.0, 10.0]) * scale)
    assert abs(sd(A, B) - expected * scale) <= sd.tol(50.0 * scale)


def test_fcl_ellipsoid_ellipsoid_witnesses():
    A = ri.Ellipsoid([0.0, 0.0, 0.0], np.eye(3), [20.0, 40.0, 50.0])
    B = ri.Ellipsoid([40.0, 0.0, 0.0], np.eye(3), [10.0, 10.0, 10.0])
    res = ri.signed_distance(A, B)
    assert np.allclose(res.point_a, [20.0, 0.0, 0.0], rtol=0.0, atol=1e-7)
    assert np.allclose(res.point_b, [30.0, 0.0, 0.0], rtol=0.0, atol=1e-7)
    assert np.allclose(res.normal, [1.0, 0.0, 0.0], rtol=0.0, atol=1e-9)


COAL_A = ri.Capsule([0.0, 0.0, -5.0], [0.0, 0.0, 5.0], 5.0)  # coal Capsule(radius=5, lz=10)


def _coal_capsule(center, rotation=None):
    center = np.asarray(center, dtype=np.float64)
    z = np.eye(3)[:, 2] if rotation is None else rotation[:, 2]
    return ri.Capsule(center - 5.0 * z, center + 5.0 * z, 5.0)


COAL_CASES = {
    "x=20.1": (_coal_capsule([20.1, 0.0, 0.0]), 10.1, [1.0, 0.0, 0.0]),
    "(20,20,0)": (_coal_capsule([20.0, 20.0, 0.0]), np.sqrt(800.0) - 10.0, [np.sqrt(0.5), np.sqrt(0.5), 0.0]),
    "z=20.1": (_coal_capsule([0.0, 0.0, 20.1]), 0.1, [0.0, 0.0, 1.0]),
    "rot-y-90,z=25.1": (_coal_capsule([0.0, 0.0, 25.1], _ry(np.pi / 2)), 10.1, [0.0, 0.0, 1.0]),
}


@pytest.mark.parametrize("case", list(COAL_CASES))
def test_coal_capsule_capsule(sd, case):
    """coal's test/capsule_capsule.cpp distances (radius 5, segment length 10)."""
    B, expected, _ = COAL_CASES[case]
    assert abs(sd(COAL_A, B) - expected) <= sd.tol(10.0)


@pytest.mark.parametrize("case", list(COAL_CASES))
def test_coal_capsule_capsule_normal(case):
    B, expected, normal = COAL_CASES[case]
    res = ri.signed_distance(COAL_A, B)
    assert np.allclose(res.normal, normal, rtol=0.0, atol=1e-9)
    assert np.allclose(res.point_b - res.point_a, expected * np.asarray(normal), rtol=0.0, atol=2e-8)


@pytest.mark.parametrize("rotated", [False, True], ids=["axis-aligned", "rotated"])
@pytest.mark.parametrize(
    "where,expected",
    [
        ("beside-x", 0.05),  # on the cross-section's major axis, beside the cylinder
        ("beside-y", 0.05),
        ("beyond-cap", 0.05),  # on the capsule axis beyond the cap
        ("inside-x", None),  # centre on the major axis inside the cylinder, sphere crossing the surface
    ],
)
def test_elliptical_capsule_vs_sphere_on_axes(sd, where, expected, rotated):
    R = ROTATION if rotated else np.eye(3)
    a, b, c, h, r = 0.17, 0.12, 0.06, 0.2, 0.02
    E = ri.EllipticalCapsule([0.0, 0.0, 0.0], R, [a, b, c], h)
    if where == "beside-x":
        p = (a + r + 0.05) * R[:, 0] + 0.1 * R[:, 2]
    elif where == "beside-y":
        p = -(b + r + 0.05) * R[:, 1] - 0.15 * R[:, 2]
    elif where == "beyond-cap":
        p = -(h + c + r + 0.05) * R[:, 2]
    else:  # centre 1 cm inside the major-axis vertex of the cross-section: depth = r + 0.01 (b < a)
        p = (a - 0.01) * R[:, 0]
        expected = -(r + 0.01)
    assert abs(sd(E, ri.Sphere(p, r)) - expected) <= sd.tol()


# ==============================================================================================
# Equivalences and scalar vs batch (kernel)
# ==============================================================================================

OTHER_KINDS = ("sphere", "capsule", "ellipsoid", "elliptical_capsule")


def _others(kind: str, n: int, seed: int, around: np.ndarray):
    """Random shapes of ``kind`` placed around given centres (mixed gaps and penetrations)."""
    rng = np.random.default_rng(seed)
    raw = random_shapes(kind, n, rng)
    raw.center = around + rng.normal(size=(n, 3)) * 0.15
    return build_shape(raw)


def _equivalent_pairs(name: str, n: int, rng):
    """(special form, plain form) batches describing the same bodies."""
    c = rng.uniform(-0.5, 0.5, (n, 3))
    R = random_rotations(rng, n)
    r = np.exp(rng.uniform(np.log(0.005), np.log(0.25), n))
    axes = np.exp(rng.uniform(np.log(0.005), np.log(0.25), (n, 3)))
    h = rng.uniform(0.005, 0.25, n)
    if name == "zero-length capsule == sphere":
        return ri.Capsule(c, c, r), ri.Sphere(c, r), c
    if name == "half_length=0 elliptical capsule == ellipsoid":
        return ri.EllipticalCapsule(c, R, axes, np.zeros(n)), ri.Ellipsoid(c, R, axes), c
    if name == "a=b=c elliptical capsule == capsule":
        z = R[:, :, 2]
        return (ri.EllipticalCapsule(c, R, np.stack([r, r, r], 1), h),
                ri.Capsule(c - h[:, None] * z, c + h[:, None] * z, r), c)
    if name == "a=b=c ellipsoid == sphere":
        return ri.Ellipsoid(c, R, np.stack([r, r, r], 1)), ri.Sphere(c, r), c
    raise ValueError(name)



@pytest.mark.parametrize("other", OTHER_KINDS)
@pytest.mark.parametrize("name", EQUIVALENCES)
def test_equivalent_forms_agree(name, other):
    rng = np.random.default_rng(zlib.crc32(f"{name}/{other}".encode()))
    special, plain, centres = _equivalent_pairs(name, 40, rng)
    X = _others(other, 40, 7, centres)
    for first_special in (True, False):
        if first_special:
            rs, rp = ri.signed_distance(special, X), ri.signed_distance(plain, X)
        else:
            rs, rp = ri.signed_distance(X, special), ri.signed_distance(X, plain)
        err = np.abs(rs.distance - rp.distance)
        assert err.max() <= 2 * KERNEL_TOL, f"{name} vs {other}: max |difference| {err.max():.3g}"
        # both normals are optimal directions for the same bodies
        A, B = (special, X) if first_special else (X, special)
        assert np.all(g_value(A, B, rs.normal) >= rs.distance - 2 * KERNEL_TOL)
        assert np.all(g_value(A, B, rp.normal) >= rp.distance - 2 * KERNEL_TOL)


@pytest.mark.parametrize("name", EQUIVALENCES)
def test_equivalent_forms_agree_in_the_oracle(name):
    rng = np.random.default_rng(11)
    special, plain, centres = _equivalent_pairs(name, 24, rng)
    X = _others("elliptical_capsule", 24, 3, centres)
    a, b = oracle_sd(special, X), oracle_sd(plain, X)
    assert np.abs(a - b).max() <= 1e-12


@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=lambda k: "-".join(k))
def test_scalar_calls_equal_batch_calls(kinds):
    rng = np.random.default_rng(5)
    n = 24
    rawA, rawB = random_shapes(kinds[0], n, rng), random_shapes(kinds[1], n, rng)
    rawB.center = rawA.center + rng.normal(size=(n, 3)) * 0.2  # mixed gaps and penetrations
    A, B = build_shape(rawA), build_shape(rawB)
    batch = ri.signed_distance(A, B)
    assert np.shape(batch.distance) == (n,) and np.shape(batch.point_a) == (n, 3)
    assert np.shape(batch.point_b) == (n, 3) and np.shape(batch.normal) == (n, 3)
    for i in range(n):
        single = ri.signed_distance(A[i], B[i])
        assert np.ndim(single.distance) == 0 and np.shape(single.point_a) == (3,)
        assert float(single.distance) == float(batch.distance[i]), (i, single.distance, batch.distance[i])
        assert np.array_equal(single.point_a, batch.point_a[i])
        assert np.array_equal(single.point_b, batch.point_b[i])
        assert np.array_equal(single.normal, batch.normal[i])


# ==============================================================================================
# The oracle's credentials (oracle only: run before the kernels exist)
# ==============================================================================================


def _random_capsule_pairs(rng, n):
    """Capsule pairs: generic, parallel, collinear, crossing (segments intersect), zero-length."""
    c1 = rng.uniform(-0.4, 0.4, (n, 3))
    d1, d2 = (v / np.linalg.norm(v, axis=1, keepdims=True) for v in rng.normal(size=(2, n, 3)))
    L1, L2 = rng.uniform(0.0, 0.5, n), rng.uniform(0.0, 0.5, n)
    mode = rng.integers(0, 5, n)
    d2[mode == 1] = d1[mode == 1]
    c2 = c1 + rng.normal(size=(n, 3)) * 0.15
    col = mode == 2
    d2[col] = d1[col]
    c2[col] = c1[col] + d1[col] * rng.uniform(-0.6, 0.6, (col.sum(), 1))
    cross = mode == 3
    c2[cross] = c1[cross] + d1[cross] * (rng.uniform(-0.5, 0.5, cross.sum()) * L1[cross])[:, None]
    L1[mode == 4] = 0.0
    r1, r2 = np.exp(rng.uniform(np.log(0.005), np.log(0.25), (2, n)))
    a1, b1 = c1 - d1 * L1[:, None] / 2, c1 + d1 * L1[:, None] / 2
    a2, b2 = c2 - d2 * L2[:, None] / 2, c2 + d2 * L2[:, None] / 2
    return ri.Capsule(a1, b1, r1), ri.Capsule(a2, b2, r2), segment_distance(a1, b1, a2, b2) - r1 - r2


def _scale(A, B):
    return np.maximum(shape_size(A), shape_size(B))


def test_oracle_capsule_capsule_against_segment_distance():
    A, B, expected = _random_capsule_pairs(np.random.default_rng(21), 128)
    err = np.abs(oracle_sd(A, B) - expected)
    assert np.all(err <= ORACLE_REL * _scale(A, B)), f"max error {err.max():.3g}"


def test_oracle_sphere_capsule_against_segment_distance():
    rng = np.random.default_rng(22)
    A, B, _ = _random_capsule_pairs(rng, 96)
    arr = A.arrays()
    S = ri.Sphere(arr["a"], arr["radius"])
    barr = B.arrays()
    expected = segment_distance(arr["a"], arr["a"], barr["a"], barr["b"]) - arr["radius"] - barr["radius"]
    err = np.abs(oracle_sd(S, B) - expected)
    assert np.all(err <= ORACLE_REL * _scale(S, B)), f"max error {err.max():.3g}"


def _ellipsoid_sphere_cases(rng, n):
    R = random_rotations(rng, n)
    axes = np.exp(rng.uniform(np.log(0.005), np.log(0.25), (n, 3)))
    flat = rng.random(n) < 0.3
    axes[flat, 2] = axes[flat, :2].max(axis=1) / 20.0  # 20:1
    c = rng.uniform(-0.5, 0.5, (n, 3))
    p = c + rng.normal(size=(n, 3)) * 0.2 * rng.random((n, 1))
    r = np.exp(rng.uniform(np.log(0.005), np.log(0.25), n))
    local = np.einsum("nji,nj->ni", R, p - c)
    return c, R, axes, p, r, local


def test_oracle_ellipsoid_sphere_against_eberly():
    c, R, axes, p, r, local = _ellipsoid_sphere_cases(np.random.default_rng(23), 128)
    expected = point_ellipsoid_sd(local, axes) - r
    E, S = ri.Ellipsoid(c, R, axes), ri.Sphere(p, r)
    assert (expected < 0).mean() > 0.2  # penetration (including centres inside) is covered
    err = np.abs(oracle_sd(E, S) - expected)
    assert np.all(err <= ORACLE_REL * _scale(E, S)), f"max error {err.max():.3g}"


def test_oracle_elliptical_capsule_sphere_against_eberly():
    """Outside points (kink stratum when beside the cylinder) and h = 0 (inside points too)."""
    c, R, axes, p, r, local = _ellipsoid_sphere_cases(np.random.default_rng(24), 96)
    h = np.random.default_rng(25).uniform(0.0, 0.25, len(c))
    gap = point_elliptical_capsule_gap(local, axes, h)
    outside = gap > 1e-3
    EC, S = ri.EllipticalCapsule(c, R, axes, h), ri.Sphere(p, r)
    err = np.abs(oracle_sd(EC, S) - (gap - r))[outside]
    assert outside.sum() > 30
    assert np.all(err <= ORACLE_REL * _scale(EC, S)[outside]), f"max error {err.max():.3g}"
    EC0 = ri.EllipticalCapsule(c, R, axes, np.zeros(len(c)))
    err0 = np.abs(oracle_sd(EC0, S) - (point_ellipsoid_sd(local, axes) - r))
    assert np.all(err0 <= ORACLE_REL * _scale(EC0, S)), f"max error {err0.max():.3g}"


def test_oracle_round_elliptical_capsule_against_segment_distance():
    rng = np.random.default_rng(26)
    n = 96
    R = random_rotations(rng, n)
    c = rng.uniform(-0.3, 0.3, (n, 3))
    rr, r = np.exp(rng.uniform(np.log(0.005), np.log(0.25), (2, n)))
    h = rng.uniform(0.0, 0.25, n)
    z = R[:, :, 2]
    a2, b2 = c + rng.normal(size=(n, 3)) * 0.15, c + rng.normal(size=(n, 3)) * 0.15
    EC = ri.EllipticalCapsule(c, R, np.stack([rr, rr, rr], 1), h)
    C = ri.Capsule(a2, b2, r)
    expected = segment_distance(c - h[:, None] * z, c + h[:, None] * z, a2, b2) - rr - r
    err = np.abs(oracle_sd(EC, C) - expected)
    assert np.all(err <= ORACLE_REL * _scale(EC, C)), f"max error {err.max():.3g}"


@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=lambda k: "-".join(k))
def test_oracle_matches_primal_closest_points_when_separated(kinds):
    """Duality certificate: the oracle (a lower bound) meets the primal closest-point gap (an upper
    bound from feasible points) for separated pairs, hard configurations included."""
    for category in ("near", "far"):
        ps = cached_pairs(*kinds, category, SHARED_N, seed=SHARED_SEED)
        A, B, d, recipe = ps.A[:5], ps.B[:5], ps.distance[:5], ps.recipe[:5]
        gap, x, y = closest_points(A, B)
        assert np.all(inside_residual(A, x) <= 1e-12) and np.all(inside_residual(B, y) <= 1e-12)
        err = np.abs(gap - d)
        assert np.all(err <= ORACLE_REL * _scale(A, B)), (category, err.max(), recipe[np.argmax(err)])


@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=lambda k: "-".join(k))
def test_oracle_default_settings_match_heavy_settings(kinds):
    """Multi-start coverage on penetrating hard configurations: 7x the directions and 3x the starts
    find nothing better (the oracle is a lower bound, so a miss would show as heavy > default)."""
    for category in ("shallow", "deep"):
        ps = cached_pairs(*kinds, category, SHARED_N, seed=SHARED_SEED)
        A, B, d, recipe = ps.A[-5:], ps.B[-5:], ps.distance[-5:], ps.recipe[-5:]
        heavy = oracle_signed_distance(A, B, n_directions=40000, n_starts=24, n_circle=6000)
        err = heavy.distance - d
        assert np.all(err <= ORACLE_REL * _scale(A, B)), (category, err.max(), recipe[np.argmax(err)])


def test_oracle_is_a_lower_bound_at_its_normal():
    """The reported distance is g at the reported normal (consistency of the result fields)."""
    ps = cached_pairs("ellipsoid", "elliptical_capsule", "deep", SHARED_N, seed=SHARED_SEED)
    assert np.allclose(g_value(ps.A, ps.B, ps.normal), ps.distance, rtol=0.0, atol=1e-15)


def test_closest_points_on_spheres():
    rng = np.random.default_rng(27)
    c1, c2 = rng.uniform(-0.3, 0.3, (2, 20, 3))
    r1, r2 = rng.uniform(0.01, 0.25, (2, 20))
    A, B = ri.Sphere(c1, r1), ri.Sphere(c2, r2)
    gap, _, _ = closest_points(A, B)
    expected = np.maximum(0.0, np.linalg.norm(c2 - c1, axis=1) - r1 - r2)
    assert np.allclose(gap, expected, rtol=0.0, atol=1e-10)


def test_surface_residual_is_zero_on_surfaces_and_measures_offsets():
    rng = np.random.default_rng(28)
    R = random_rotations(rng, 1)[0]
    axes = np.array([0.2, 0.05, 0.01])
    E = ri.Ellipsoid([0.1, 0.0, 0.0], R, axes)
    EC = ri.EllipticalCapsule([0.1, 0.0, 0.0], R, axes, 0.3)
    w = rng.normal(size=(50, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    on_e = np.array([0.1, 0.0, 0.0]) + (R @ (axes * w).T).T
    assert surface_residual(E.as_batch(50), on_e).max() <= 1e-15
    shift = np.where(w[:, 2:] >= 0, 0.3, -0.3) * R[:, 2]
    assert surface_residual(EC.as_batch(50), on_e + shift).max() <= 1e-15
    # offsets along principal axes are measured in metres
    for k in range(3):
        p = np.array([0.1, 0.0, 0.0]) + (axes[k] + 1e-6) * R[:, k]
        assert abs(surface_residual(E, p)[0] - 1e-6) <= 1e-12
    cap = ri.Capsule([0.0, 0.0, 0.0], [0.0, 0.0, 0.4], 0.05)
    assert abs(surface_residual(cap, [0.0, 0.07, 0.2])[0] - 0.02) <= 1e-15
    assert abs(surface_residual(cap, [0.0, 0.0, 0.47])[0] - 0.02) <= 1e-15


def test_translate_moves_every_kind():
    rng = np.random.default_rng(29)
    for kind in OTHER_KINDS:
        S = build_shape(random_shapes(kind, 3, rng))
        T = translate(S, [0.001, 0.002, -0.001])
        out = oracle_sd(S, T)
        assert np.all(out < 0)  # a translated copy overlaps the original
