"""The branch and bound's cell bound is a true lower bound of ``H`` on its cap, tight at the centre.

The certificate of the two-ellipsoid kernels (``reference_impl._kernels.branch_bound``) is only as
good as this bound, so it is checked on its own against dense samples of the cap, including caps
that straddle one or two kink circles and tiny caps.
"""

from functools import partial

import numpy as np
import pytest

from reference_impl._kernels.branch_bound import (
    NORM_FOURTH,
    VERTEX_COLUMNS,
    VERTICES,
    _cap_vertices,
    _cell_cap,
    _trust_region_bound,
    cell_lower_bound,
    cell_lower_bound_at,
    cubic_norm,
    segment_units,
    taylor_cell_bound,
    third_derivative_terms,
)


def _problem(rng, k):
    c = rng.normal(size=3) * 0.2
    L = np.empty((2, 3, 3))
    for e in range(2):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        L[e] = q * rng.uniform(0.01, 0.3, 3)[None, :]
    S = np.zeros((2, 3))
    S[:k] = rng.normal(size=(k, 3)) * 0.15
    return c, float(rng.uniform(0, 0.1)), L, S


def _h(U, c, r, L, S, k):
    h = U @ c + r
    for e in range(2):
        h += np.linalg.norm(U @ L[e], axis=1)
    for j in range(k):
        h += np.abs(U @ S[j])
    return h


def _cap_centre(rng, S, k):
    """A random unit direction, half the time (with segments) next to the first kink circle."""
    u0 = rng.normal(size=3)
    if k and rng.uniform() < 0.5:
        u0 -= (u0 @ S[0]) / (S[0] @ S[0]) * S[0]  # centred on a kink circle
        u0 += rng.normal(size=3) * 1e-3
    return u0 / np.linalg.norm(u0)


def _cap_samples(rng, u0, rho, n):
    """Unit vectors within angle rho of u0: random interior points and points on the rim."""
    t1 = np.cross(u0, [0.3, -0.5, 0.8])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(u0, t1)
    ang = rho * np.sqrt(rng.uniform(0, 1, n))
    ang[: n // 4] = rho  # the rim
    phi = rng.uniform(0, 2 * np.pi, n)
    U = np.cos(ang)[:, None] * u0 + np.sin(ang)[:, None] * (np.cos(phi)[:, None] * t1 + np.sin(phi)[:, None] * t2)
    return U / np.linalg.norm(U, axis=1, keepdims=True)


@pytest.mark.parametrize("k", [0, 1, 2])
def test_cell_bound_is_below_every_sample_of_its_cap(k):
    rng = np.random.default_rng(k)
    scratch = np.empty((18, 3))
    worst = np.inf
    for _ in range(150):
        c, r, L, S = _problem(rng, k)
        u0 = _cap_centre(rng, S, k)
        rho = float(10 ** rng.uniform(-6, np.log10(0.5)))
        lb = cell_lower_bound(u0, rho, c, r, L, 2, S, k, scratch)
        h = _h(_cap_samples(rng, u0, rho, 4000), c, r, L, S, k)
        assert lb <= h.min() + 1e-14, f"bound {lb!r} above a sample {h.min()!r} (rho = {rho:.3g})"
        worst = min(worst, h.min() - lb)
    assert worst < 1e-3  # and it is not vacuous


@pytest.mark.parametrize("k", [0, 1, 2])
def test_cell_bound_linearised_anywhere_is_below_every_sample_and_reports_its_minimum(k):
    """Linearised at any direction (in the cap, at its rim, far outside) the bound stays below every
    sample of the cap, and ``scratch[13]`` is a point of the cap where the piecewise-linear minorant
    takes the bound's value; linearised halfway to that point (as the search does) it is often tighter."""
    rng = np.random.default_rng(30 + k)
    scratch = np.empty((18, 3))
    tighter = 0
    for trial in range(150):
        c, r, L, S = _problem(rng, k)
        u0 = _cap_centre(rng, S, k)
        rho = float(10 ** rng.uniform(-4, np.log10(0.5)))
        lin = rng.normal(size=3) if trial % 3 == 0 else u0 + np.tan(rho) * rng.normal(size=3) / np.sqrt(3)
        lin /= np.linalg.norm(lin)
        lb = cell_lower_bound_at(u0, lin, rho, c, r, L, 2, S, k, scratch)
        h = _h(_cap_samples(rng, u0, rho, 4000), c, r, L, S, k)
        assert lb <= h.min() + 1e-14, f"bound {lb!r} above a sample {h.min()!r} (rho = {rho:.3g})"
        lb0 = cell_lower_bound(u0, rho, c, r, L, 2, S, k, scratch)
        x = scratch[13].copy()
        assert abs(np.linalg.norm(x) - 1.0) < 1e-12 and np.linalg.norm(x - u0) <= 2 * np.sin(rho / 2) * (1 + 1e-9) + 1e-12
        w = c + sum(L[e] @ (L[e].T @ u0) / np.linalg.norm(L[e].T @ u0) for e in range(2))
        minorant = r + w @ x + sum(abs(S[j] @ x) for j in range(k))
        assert abs(minorant - lb0) <= 1e-12, (minorant, lb0)
        half = (u0 + x) / np.linalg.norm(u0 + x)
        tighter += cell_lower_bound_at(u0, half, rho, c, r, L, 2, S, k, scratch) > lb0 + 1e-15
    assert tighter >= 120  # mostly tighter


def test_cap_vertices_lie_where_the_rim_meets_the_kink_circles():
    """The bound's fixed candidates, computed without trigonometry: each rim vertex is a unit vector
    at angle ``rho`` from the centre on a kink circle, down to tiny caps and caps that barely reach the
    circle; each circle that crosses the cap gives its two; the circles' crossing points are there."""
    rng = np.random.default_rng(50)
    units = np.empty((3, 3))
    table = np.empty((VERTICES, VERTEX_COLUMNS))
    rims = 0
    for trial in range(400):
        S = rng.normal(size=(2, 3))
        k = 1 + trial % 2
        segment_units(S, k, units)
        rho = float(10 ** rng.uniform(-7, np.log10(0.5)))
        # near tangency too, down to what the unit u0 resolves (its ulps move the circle by 1e-16)
        beta = rho * rng.choice([rng.uniform(0, 1), 1 - 10 ** rng.uniform(-6, -2)])
        e = rng.normal(size=3)
        e -= (e @ units[0]) * units[0]
        e /= np.linalg.norm(e)
        u0 = np.cos(beta) * e + np.sin(beta) * units[0]  # at angle beta from the first kink circle
        npts, fixed, _negative = _cap_vertices(u0, np.sin(0.5 * rho), S, units, k, table)
        assert not fixed & 1
        x = table[:npts, :3]
        assert np.allclose(np.linalg.norm(x, axis=1), 1.0, atol=1e-14)
        on_circle = np.abs(x[:, None, :] @ units[:k].T[None]).reshape(npts, k) <= 1e-15
        chord = np.linalg.norm(x - u0, axis=1)
        on_rim = np.abs(chord - 2 * np.sin(0.5 * rho)) <= 1e-12 * rho + 1e-15  # unit vectors differ by ulps
        rims += int((on_rim & on_circle[:, 0]).sum())
        assert (on_rim & on_circle[:, 0]).sum() == 2, (rho, beta, chord, 2 * np.sin(0.5 * rho))
        assert np.array_equal(table[:npts, 7] == 1.0, chord <= 2 * np.sin(0.5 * rho) * (1 + 1e-9) + 1e-15)
        assert np.allclose(table[:npts, 3:3 + k], x @ S[:k].T, rtol=0, atol=1e-15)
        if k == 2 and fixed == 0:
            cross = np.cross(S[0], S[1])
            cross /= np.linalg.norm(cross)
            assert min(np.abs(x @ cross - 1).min(), np.abs(x @ cross + 1).min()) <= 1e-15
    assert rims >= 800


def _semi_axes(L):
    norms = np.linalg.norm(L, axis=1)  # column norms of each L[e]
    return norms.max(axis=1), norms.min(axis=1)


@pytest.mark.parametrize("k", [0, 1, 2])
def test_second_order_bound_is_below_every_sample_of_its_cap(k):
    """The second-order cell bound (Taylor with a third-order remainder and a trust-region minimum), on
    caps anywhere, on kink circles and near local minima, from tiny to a third of a radian."""
    rng = np.random.default_rng(20 + k)
    scratch = np.empty((18, 3))
    applied = 0
    tighter = 0
    for trial in range(300):
        if trial % 3 == 0:
            c, r, L, S, u0, _best = _local_minimum(rng, k)
        else:
            c, r, L, S = _problem(rng, k)
            c *= 0.25  # mostly penetrating: F > 0 where the bound applies
            u0 = _cap_centre(rng, S, k)
        rho = float(10 ** rng.uniform(-6, np.log10(0.35)))
        dmax, dmin = _semi_axes(L)
        lb = taylor_cell_bound(u0, np.sin(0.5 * rho), c, r, L, 2, S, k, dmax, dmin)
        if lb == -np.inf:
            continue
        applied += 1
        h = _h(_cap_samples(rng, u0, rho, 4000), c, r, L, S, k)
        assert lb <= h.min() + 1e-14, f"bound {lb!r} above a sample {h.min()!r} (rho = {rho:.3g})"
        tighter += lb > cell_lower_bound(u0, rho, c, r, L, 2, S, k, scratch)
    assert applied > 150 and tighter > applied / 2  # it applies, and it is the tighter one mostly


def test_second_order_bound_is_exact_to_second_order():
    """Around a smooth point the bound is within O(rho^3) of the cap's minimum (on its rim, where the
    gradient points out: sampled densely there), where the first-order bound is O(rho^2) away."""
    rng = np.random.default_rng(30)
    scratch = np.empty((18, 3))
    checked = 0
    for _ in range(40):
        c, r, L, S = _problem(rng, 0)
        c *= 0.25
        u0 = rng.normal(size=3)
        u0 /= np.linalg.norm(u0)
        dmax, dmin = _semi_axes(L)
        t1 = np.cross(u0, [0.3, -0.5, 0.8])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(u0, t1)
        phi = np.linspace(0.0, 2.0 * np.pi, 200_001)
        gaps, first = [], []
        for rho in (4e-3, 1e-3):
            lb = taylor_cell_bound(u0, np.sin(0.5 * rho), c, r, L, 2, S, 0, dmax, dmin)
            rim = np.cos(rho) * u0 + np.sin(rho) * (np.cos(phi)[:, None] * t1 + np.sin(phi)[:, None] * t2)
            least = min(_h(rim, c, r, L, S, 0).min(), _h(_cap_samples(rng, u0, rho, 2000), c, r, L, S, 0).min())
            gaps.append(least - lb)
            first.append(least - cell_lower_bound(u0, rho, c, r, L, 2, S, 0, scratch))
        if gaps[0] == np.inf:
            continue
        checked += 1
        assert gaps[1] <= gaps[0] / 30.0 + 1e-13, gaps  # a quarter of rho: 1/64 at third order
        assert gaps[1] <= first[1] / 10.0 + 1e-13, (gaps, first)
    assert checked > 20


def _disc_minimum(g, B, tau):
    """``min_{|t| <= tau} g . t + t^T B t / 2`` sampled densely (rim and interior)."""
    phi = np.linspace(0.0, 2.0 * np.pi, 100_001)
    grid_r, grid_phi = np.meshgrid(tau * np.sqrt(np.linspace(0.0, 1.0, 300)), np.linspace(0.0, 2.0 * np.pi, 721))
    rad = np.concatenate([np.full(phi.size, tau), grid_r.ravel()])
    ang = np.concatenate([phi, grid_phi.ravel()])
    T = rad[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    return float((T @ g + 0.5 * np.einsum("ni,ij,nj->n", T, B, T)).min())


def test_trust_region_bound_is_a_bound_on_hard_and_degenerate_problems():
    """Definite, indefinite, singular, ill-conditioned and hard-case (gradient orthogonal to the least
    eigenvector) problems: never above the minimum, close to it, and no exception on non-finite data."""
    rng = np.random.default_rng(40)
    cases = []
    for _ in range(60):
        q, _r = np.linalg.qr(rng.normal(size=(2, 2)))
        lam = rng.normal(size=2) * 10.0 ** rng.uniform(-3, 1, 2)
        cases.append((rng.normal(size=2), lam))
    cases += [(np.array([0.0, 1.0]), np.array([-1.0, 2.0])), (np.array([0.0, 1e-12]), np.array([-1.0, 2.0])),
              (np.array([1.0, 0.0]), np.array([0.0, 0.0])), (np.array([1e-3, 1.0]), np.array([1e-14, 1.0])),
              (np.array([0.0, 0.0]), np.array([-2.0, -1.0])), (np.array([0.3, -0.2]), np.array([5.0, 5.0]))]
    for n, (g, lam) in enumerate(cases):
        q, _r = np.linalg.qr(np.random.default_rng(n).normal(size=(2, 2)))
        B = q @ np.diag(lam) @ q.T
        g = q @ g
        for tau in (1e-4, 0.05, 0.6):
            lb = _trust_region_bound(g[0], g[1], B[0, 0], B[0, 1], B[1, 1], tau)
            least = _disc_minimum(g, B, tau)
            scale = abs(least) + np.abs(B).sum() * tau * tau + np.abs(g).sum() * tau
            assert lb <= least + 1e-12 * scale, (g, lam, tau, lb, least)
            assert lb >= least - 1e-4 * scale, (g, lam, tau, lb, least)
    assert _trust_region_bound(np.nan, 0.0, 1.0, 0.0, 1.0, 0.1) == -np.inf
    assert _trust_region_bound(1.0, 0.0, np.inf, 0.0, 1.0, 0.1) == -np.inf


def test_a_cells_cap_holds_the_whole_cell():
    """The search bounds a cube-face cell by the cap ``_cell_cap`` returns (as the half chord
    ``sin(rho / 2)``): every point of the cell, its edges included, lies within ``rho`` of the centre."""
    rng = np.random.default_rng(7)
    centre = np.empty(3)
    corner = np.empty(3)
    for _ in range(300):
        face = int(rng.integers(6))
        size = float(2.0 ** -rng.integers(0, 40)) * 2.0 / 3.0
        s0, t0 = rng.uniform(-1.0, 1.0 - size, 2)
        half_chord = _cell_cap(face, s0, t0, size, centre, corner)
        st = np.concatenate([rng.uniform(0, 1, (200, 2)), [[0, 0], [0, 1], [1, 0], [1, 1]],
                             np.column_stack([rng.uniform(0, 1, 50), rng.integers(0, 2, 50)])])
        points = np.empty((len(st), 3))
        axis = face // 2
        points[:, axis] = 1.0 - 2.0 * (face % 2)
        points[:, (axis + 1) % 3] = s0 + st[:, 0] * size
        points[:, (axis + 2) % 3] = t0 + st[:, 1] * size
        points /= np.linalg.norm(points, axis=1, keepdims=True)
        assert np.linalg.norm(points - centre, axis=1).max() <= 2.0 * half_chord
        assert 2.0 * half_chord <= 1.01 * np.linalg.norm(points - centre, axis=1).max() + 1e-15  # not vacuous


@pytest.mark.parametrize("k", [0, 1, 2])
def test_cell_bound_is_exact_in_the_limit_of_a_small_cap(k):
    rng = np.random.default_rng(10 + k)
    scratch = np.empty((18, 3))
    for _ in range(50):
        c, r, L, S = _problem(rng, k)
        u0 = rng.normal(size=3)
        u0 /= np.linalg.norm(u0)
        h0 = _h(u0[None, :], c, r, L, S, k)[0]
        lipschitz = np.linalg.norm(c) + sum(np.linalg.norm(L[e], 2) for e in range(2)) + np.linalg.norm(S, axis=1).sum()
        for rho in (1e-2, 1e-4, 1e-6, 1e-9):
            gap = h0 - cell_lower_bound(u0, rho, c, r, L, 2, S, k, scratch)
            assert -1e-15 <= gap <= 2.0 * lipschitz * rho + 1e-14, f"gap {gap!r} at rho = {rho:g}"


def _local_minimum(rng, k):
    """A problem and a polished local minimum of its ``H`` (the search's Newton steps from a random start)."""
    from reference_impl._kernels.support import _polish

    c, r, L, S = _problem(rng, k)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    best = _polish(c, r, L, 2, S, k, float(_h(u[None], c, r, L, S, k)[0]), u)
    return c, r, L, S, u, best


@pytest.mark.parametrize("k", [0, 1, 2])
def test_local_cap_holds_on_every_sample_of_the_cap(k):
    """The cap of :func:`support.local_cap` is proven ``H >= H(u) - tol``: check it on dense samples,
    rim included, around polished local minima of random problems (a cap of radius 0 claims nothing)."""
    from reference_impl._kernels.support import local_cap

    rng = np.random.default_rng(10 + k)
    caps = 0
    for _ in range(300):
        c, r, L, S, u, best = _local_minimum(rng, k)
        tol = 1e-12 * (np.abs(c).sum() + r + np.abs(L).sum() + np.abs(S).sum())
        cap = local_cap(c, r, L, 2, S, k, u, tol)
        assert 0.0 <= cap < np.pi / 2
        if cap == 0.0:
            continue
        caps += 1
        h = _h(_cap_samples(rng, u, cap, 2000), c, r, L, S, k)
        assert h.min() >= best - tol - 1e-15, (cap, best - h.min())
    assert caps >= 20, caps  # enough caps that the check means something


def _corner_minimum(rng):
    """A problem with two segments whose ``H`` has a strict local minimum where both kink circles
    cross: ``c`` is chosen so that the smooth part's tangential gradient there is ``-(xi_0 s_0 + xi_1 s_1)``
    (tangential parts) with ``|xi_j| < 1``."""
    c, r, L, S = _problem(rng, 2)
    u = np.cross(S[0], S[1])
    u /= np.linalg.norm(u)
    grad = c + sum(L[e] @ (L[e].T @ u) / np.linalg.norm(L[e].T @ u) for e in range(2))
    xi = rng.uniform(-0.8, 0.8, 2)
    target = -(xi[0] * S[0] + xi[1] * S[1])
    tangential = (target - grad) - np.dot(target - grad, u) * u
    return c + tangential, r, L, S, u


def _kink_minimum(rng, k):
    """A problem whose ``H`` is stationary at a point of the first segment's kink circle: ``c`` cancels
    the tangential gradient there but for ``-xi s_0`` (``|xi| < 1``); it is a local minimum where the
    curvature along the circle is positive, which :func:`support._kink_cap` checks."""
    c, r, L, S = _problem(rng, k)
    u = rng.normal(size=3)
    u -= np.dot(u, S[0]) / np.dot(S[0], S[0]) * S[0]
    u /= np.linalg.norm(u)
    grad = c + sum(L[e] @ (L[e].T @ u) / np.linalg.norm(L[e].T @ u) for e in range(2))
    for j in range(1, k):
        grad = grad + np.sign(np.dot(S[j], u)) * S[j]
    want = -rng.uniform(-0.8, 0.8) * S[0]
    return c + (want - grad) - np.dot(want - grad, u) * u, r, L, S, u


@pytest.mark.parametrize("k", [1, 2])
def test_kink_cap_holds_on_every_sample_of_the_cap(k):
    """At a minimum on one kink circle the cap may rest on the growth across the kink and the curvature
    along it (:func:`support._kink_cap`): dense samples never go below ``H(u) - tol``."""
    from reference_impl._kernels.support import _kink_cap, local_cap

    rng = np.random.default_rng(40 + k)
    caps = kink_caps = 0
    scratch = np.empty((3, 3))
    for _ in range(300):
        c, r, L, S, u = _kink_minimum(rng, k)
        best = float(_h(u[None], c, r, L, S, k)[0])
        tol = 1e-12 * (np.abs(c).sum() + r + np.abs(L).sum() + np.abs(S).sum())
        w = c + sum(np.sign(np.dot(S[j], u)) * S[j] for j in range(1, k))
        kink = _kink_cap(u, w, L, 2, S[0], tol, np.empty(3), scratch, np.empty(3), np.empty(3))
        cap = local_cap(c, r, L, 2, S, k, u, tol)
        assert 0.0 <= kink <= cap < np.pi / 2
        kink_caps += kink > 0.0
        if cap == 0.0:
            continue
        caps += 1
        h = _h(_cap_samples(rng, u, cap, 2000), c, r, L, S, k)
        assert h.min() >= best - tol - 1e-15, (cap, best - h.min())
    assert caps >= 60 and kink_caps >= 30, (caps, kink_caps)


def test_corner_cap_holds_on_every_sample_of_the_cap():
    """Where both kink circles cross at a strict minimum the cap comes from the linear growth away from
    the corner (:func:`support._corner_cap`): dense samples of it, rim included, never go below
    ``H(u) - tol``, and most such corners get a cap."""
    from reference_impl._kernels.support import local_cap

    rng = np.random.default_rng(30)
    caps = 0
    for _ in range(300):
        c, r, L, S, u = _corner_minimum(rng)
        best = float(_h(u[None], c, r, L, S, 2)[0])
        tol = 1e-12 * (np.abs(c).sum() + r + np.abs(L).sum() + np.abs(S).sum())
        cap = local_cap(c, r, L, 2, S, 2, u, tol)
        assert 0.0 <= cap < np.pi / 2
        if cap == 0.0:
            continue
        caps += 1
        h = _h(_cap_samples(rng, u, cap, 2000), c, r, L, S, 2)
        assert h.min() >= best - tol - 1e-15, (cap, best - h.min())
    assert caps >= 200, caps


@pytest.mark.parametrize("k", [0, 1, 2])
def test_the_cap_changes_no_certified_minimum(k):
    """Branch and bound with and without the cap reach the same minimum (within the tolerance)."""
    from reference_impl._kernels.branch_bound import CERTIFIED, branch_and_bound
    from reference_impl._kernels.support import local_cap

    rng = np.random.default_rng(20 + k)
    for _ in range(40):
        c, r, L, S, u, best = _local_minimum(rng, k)
        tol = 1e-12 * (np.abs(c).sum() + r + np.abs(L).sum() + np.abs(S).sum())
        cap = local_cap(c, r, L, 2, S, k, u, tol)
        plain, ok0, _n0 = branch_and_bound(c, r, L, 2, S, k, best, u.copy(), tol, u[None].copy(), np.zeros(1), -np.inf)
        capped, ok1, _n1 = branch_and_bound(c, r, L, 2, S, k, best, u.copy(), tol, u[None].copy(), np.array([cap]),
                                            -np.inf)
        assert ok0 == CERTIFIED and ok1 == CERTIFIED
        assert abs(plain - capped) <= tol, (plain, capped, cap)


def test_third_derivative_terms_match_finite_differences():
    """The third derivative of ``|L^T (u + s t)|`` at ``s = 0`` from :func:`third_derivative_terms` (the
    tensor's components contracted with ``t``) against a fourth-order finite difference in long double,
    for tangent directions ``t``; :func:`cubic_norm` bounds the tensor on the unit circle, and not
    vacuously."""
    from reference_impl._kernels.segments import perpendicular_unit
    from reference_impl._kernels.two_ellipsoid import _ellipsoid_terms

    rng = np.random.default_rng(60)
    for _ in range(200):
        _c, _r, L, _S = _problem(rng, 0)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        a = np.array(perpendicular_unit(*u))
        b = np.cross(u, a)
        T = np.zeros(4)
        for e in range(2):
            T += third_derivative_terms(*_ellipsoid_terms(L, e, *u, *a, *b))
        phi = rng.uniform(0, 2 * np.pi, 8)
        for p in phi:
            t1, t2 = np.cos(p), np.sin(p)
            along = T[0] * t1**3 + 3 * T[1] * t1**2 * t2 + 3 * T[2] * t1 * t2**2 + T[3] * t2**3
            f = partial(_norms_along, L.astype(np.longdouble), u.astype(np.longdouble),
                        (t1 * a + t2 * b).astype(np.longdouble))
            h = np.longdouble(2e-3)
            # f''' = (f(2h) - 2 f(h) + 2 f(-h) - f(-2h)) / (2 h^3) + O(h^2), and again at h / 2 (Richardson)
            d3 = [(f(2 * q) - 2 * f(q) + 2 * f(-q) - f(-2 * q)) / (2 * q**3) for q in (h, h / 2)]
            numeric = float((4 * d3[1] - d3[0]) / 3)
            scale = sum(np.linalg.norm(L[e], 2) ** 3 / np.linalg.norm(L[e].T @ u) ** 2 for e in range(2))
            assert abs(along - numeric) <= 1e-5 * scale, (along, numeric)
        grid = np.linspace(0, 2 * np.pi, 3601)
        c1, s1 = np.cos(grid), np.sin(grid)
        largest = np.abs(T[0] * c1**3 + 3 * T[1] * c1**2 * s1 + 3 * T[2] * c1 * s1**2 + T[3] * s1**3).max()
        assert largest <= cubic_norm(*T) * (1 + 1e-12) <= 2.0 * largest + 1e-300


def _norms_along(L, u, d, s):
    """``sum_e |L_e^T (u + s d)|`` in the arrays' precision (long double for the finite differences)."""
    x = u + s * d
    return sum(np.sqrt(np.sum((L[e].T @ x) ** 2)) for e in range(len(L)))


def test_fourth_derivative_of_the_norm_along_a_line_is_bounded():
    """``|d^4 |y + s m| / ds^4| <= NORM_FOURTH |m|^4 / |y + s m|^3`` (the fourth-order remainders), checked by
    finite differences in long double on random lines, close to the bound's worst case too."""
    rng = np.random.default_rng(61)
    worst = 0.0
    for _ in range(3000):
        y = rng.normal(size=3)
        m = rng.normal(size=3) * 10 ** rng.uniform(-1, 1)
        if rng.uniform() < 0.5:
            y -= 0.99 * (y @ m) / (m @ m) * m  # near the line's closest point to 0, where the bound is tight
        f = partial(_norms_along, np.eye(3, dtype=np.longdouble)[None], y.astype(np.longdouble), m.astype(np.longdouble))
        h = np.longdouble(1e-3) * np.linalg.norm(y) / np.linalg.norm(m)
        d4 = float((f(2 * h) - 4 * f(h) + 6 * f(0) - 4 * f(-h) + f(-2 * h)) / h**4)
        bound = NORM_FOURTH * np.linalg.norm(m) ** 4 / np.linalg.norm(y) ** 3
        assert abs(d4) <= bound * (1 + 1e-4), (d4, bound)
        worst = max(worst, abs(d4) / bound)
    assert worst > 0.9  # and it is tight


def _flat_minimum(rng, k, flatness):
    """A local minimum ``u`` of a penetrating problem made flat: ``c`` moves along ``u`` until the least
    eigenvalue of the Riemannian Hessian there is ``flatness`` (relative to the size). ``u`` stays
    stationary (only the value of ``c . u`` changes), ``H`` curves up by ``flatness`` at second order."""
    from reference_impl._kernels.support import _smooth_taylor

    for _ in range(100):
        c, r, L, S, u, best = _local_minimum(rng, k)
        w = c.copy()
        if any(abs(S[j] @ u) <= 1e-6 * np.linalg.norm(S[j]) for j in range(k)):
            continue  # on a kink circle: not the smooth cap
        for j in range(k):
            w += np.sign(S[j] @ u) * S[j]
        e1, e2, g, Hm = np.empty(3), np.empty(3), np.empty(3), np.empty((3, 3))
        val, g1, g2, *_rest, mu, _rounding, _dmax, _dmin, _yu = _smooth_taylor(u, w, L, 2, g, Hm, e1, e2)
        size = np.abs(c).sum() + r + np.abs(L).sum() + np.abs(S).sum()
        shift = mu - flatness * size
        if not (mu > 0 and val + shift > 0 and np.hypot(g1, g2) <= 1e-13 * size):
            continue  # not a stationary point (the polish stopped short), or not penetrating once flat
        c = c + shift * u
        return c, r, L, S, u, float(_h(u[None], c, r, L, S, k)[0]), size
    raise AssertionError("no flat minimum found")


@pytest.mark.parametrize("k", [0, 1, 2])
def test_caps_and_cell_bounds_hold_around_flat_minima(k):
    """Where ``H`` is nearly flat at its minimum (the rows the inner bodies cannot certify), the fourth-order
    forms carry the local cap and the second-order cell bound: both checked on dense samples, cells at
    all distances from the minimum, and the cap wider than the third-order form alone would prove."""
    from reference_impl._kernels.support import local_cap

    rng = np.random.default_rng(62 + k)
    wider = 0
    for _ in range(60):
        flatness = 10 ** rng.uniform(-5, -2)
        c, r, L, S, u, best, size = _flat_minimum(rng, k, flatness)
        tol = 1e-12 * size
        cap = local_cap(c, r, L, 2, S, k, u, tol)
        if cap > 0.0:
            h = _h(_cap_samples(rng, u, cap, 3000), c, r, L, S, k)
            assert h.min() >= best - tol - 1e-15, (cap, best - h.min())
            wider += cap > 1.2 * np.arctan(_third_order_radius(u, c, L, S, k, flatness * size))
        dmax, dmin = _semi_axes(L)
        for _cell in range(5):
            rho = float(10 ** rng.uniform(-3, np.log10(0.3)))
            away = rng.uniform(0, 3) * rho
            t = np.cross(u, rng.normal(size=3))
            u0 = np.cos(away) * u + np.sin(away) * t / np.linalg.norm(t)
            lb = taylor_cell_bound(u0, np.sin(0.5 * rho), c, r, L, 2, S, k, dmax, dmin)
            h = _h(_cap_samples(rng, u0, rho, 3000), c, r, L, S, k)
            assert lb <= h.min() + 1e-14, (lb, h.min(), rho)
    assert wider >= 30, wider  # the fourth-order form proves the wider cap in most of them


def _third_order_radius(u, c, L, S, k, mu):
    """The chart radius the third-order form alone proves (the old cap's curvature condition,
    ``tau <= 2.9 mu / K3(tau)``)."""
    from reference_impl._kernels.support import CAP_FRACTION, _smooth_taylor, _third_derivative_bound

    def holds(tau, scale, ne, dmax, dmin, yu, curvature):
        return tau <= CAP_FRACTION * curvature / _third_derivative_bound(scale, ne, dmax, dmin, yu, tau)

    w = c.copy()
    for j in range(k):
        w += np.sign(S[j] @ u) * S[j]
    e1, e2, g, Hm = np.empty(3), np.empty(3), np.empty(3), np.empty((3, 3))
    val, *_rest, _mu, _rounding, dmax, dmin, yu = _smooth_taylor(u, w, L, 2, g, Hm, e1, e2)
    tau = 1.0
    while tau > 1e-12 and not holds(tau, abs(val), 2, dmax, dmin, yu, mu):
        tau *= 0.99
    return tau
