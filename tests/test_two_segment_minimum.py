"""The exact minimum of one ellipsoid and two segments in any direction
(``reference_impl._kernels.one_ellipsoid.two_segment_minimum``), the inner body that keeps both segments
of two elliptical capsules exact.

Its oracle is the branch and bound with a single ellipsoid term, an independent method (cell bounds
over the sphere, no enumeration of strata). Checked on random problems and on the cases where the
enumeration could miss its minimum: segments nearly parallel (the kink circles cross obliquely),
a minimum on a principal plane (hard-case points), a zero-length segment, and minima where both kink
circles cross.
"""

import numpy as np
import pytest

from reference_impl._kernels.branch_bound import CERTIFIED, branch_and_bound
from reference_impl._kernels.one_ellipsoid import two_segment_minimum


def _problem(rng, case):
    a = rng.uniform(0.02, 0.3, 3)
    c = rng.normal(size=3) * rng.choice([0.02, 0.1, 0.3])
    t = rng.normal(size=3) * 0.15
    s = rng.normal(size=3) * 0.15
    if case == "nearly parallel":
        s = t * rng.uniform(-1.0, 1.0) + rng.normal(size=3) * 1e-9
    elif case == "principal plane":
        c[2] = 0.0
        t[2] = 0.0
        s[2] = 0.0
    elif case == "zero-length segment":
        s[:] = 0.0
    elif case == "corner":
        # the minimum where the circles cross: c cancels the gradient there up to multipliers in (-1, 1)
        u = np.cross(t, s)
        u /= np.linalg.norm(u)
        grad = c + a * a * u / np.linalg.norm(a * u)
        xi = rng.uniform(-0.8, 0.8, 2)
        want = -(xi[0] * t + xi[1] * s)
        c = c + (want - grad) - np.dot(want - grad, u) * u
    return c, float(rng.uniform(0.0, 0.05)), a, t, s


def _value(U, c, r, a, t, s):
    return U @ c + r + np.linalg.norm(U * a, axis=1) + np.abs(U @ t) + np.abs(U @ s)


@pytest.mark.parametrize("case", ["random", "nearly parallel", "principal plane", "zero-length segment", "corner"])
def test_two_segment_minimum_agrees_with_the_branch_and_bound(case):
    rng = np.random.default_rng(["random", "nearly parallel", "principal plane", "zero-length segment",
                                 "corner"].index(case))
    for _ in range(120):
        c, r, a, t, s = _problem(rng, case)
        h, u0, u1, u2 = two_segment_minimum(c[0], c[1], c[2], r, a[0], a[1], a[2], t[0], t[1], t[2], s[0], s[1], s[2])
        u = np.array([u0, u1, u2])
        scale = np.abs(c).sum() + r + a.sum() + np.abs(t).sum() + np.abs(s).sum()
        tol = 1e-12 * scale
        assert abs(np.linalg.norm(u) - 1.0) <= 1e-14
        assert abs(h - _value(u[None], c, r, a, t, s)[0]) <= 1e-15 * scale  # the value of its direction
        L = np.zeros((2, 3, 3))
        L[0] = np.diag(a)
        S = np.stack([t, s])
        k = 2 if np.any(s) else 1
        best, status, _cells = branch_and_bound(c, r, L, 1, S, k, np.inf, np.array([1.0, 0.0, 0.0]), tol,
                                                np.zeros((1, 3)), np.zeros(1), -np.inf)
        assert status == CERTIFIED
        # the candidates' least value is a point's value, so never below the true minimum; the branch
        # and bound is within tol above it
        assert h <= best + 1e-14 * scale, (case, h, best)
        assert h >= best - tol - 1e-15 * scale, (case, h, best)
