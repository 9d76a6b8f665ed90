"""The 3 x 3 symmetric eigen-solver of the inner-body bound (``reference_impl._kernels.eigen3``).

The bound subtracts the decomposition's residual, so what must hold is that ``V`` is orthonormal to
rounding (the bound's change of frame assumes it), that the residual it reports is the true one, and
that it is small on every kind of spectrum: distinct, repeated, nearly repeated, all equal, graded
over many orders of magnitude, and singular. numpy's ``eigvalsh`` is the oracle for the values.
"""

import numpy as np
import pytest

from reference_impl._kernels.eigen3 import CLOSED_FORM_RESIDUAL, _closed_form, eigh3, jacobi3

EPS = np.finfo(float).eps


def _spectra(rng, n):
    """Eigenvalue triples of every kind, ``n`` of each."""
    kinds = {
        "distinct": lambda: rng.uniform(-1.0, 1.0, 3),
        "repeated": lambda: np.array([1.0, 1.0, rng.uniform(0.0, 2.0)]),
        "nearly repeated": lambda: np.array([1.0, 1.0 + 10.0 ** rng.uniform(-15, -5), rng.uniform(0.0, 2.0)]),
        "all equal": lambda: np.full(3, rng.uniform(0.1, 3.0)),
        "graded": lambda: 10.0 ** rng.uniform(-8, 2, 3),
        "singular": lambda: np.array([0.0, rng.uniform(0.1, 1.0), rng.uniform(0.1, 1.0)]),
    }
    for name, draw in kinds.items():
        for _ in range(n):
            yield name, draw()


def _matrix(rng, lam):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    a = (q * lam) @ q.T
    return 0.5 * (a + a.T)


@pytest.mark.parametrize("solver", ["eigh3", "jacobi3"])
def test_decomposition_is_orthonormal_and_reports_its_residual(solver):
    rng = np.random.default_rng(3)
    V = np.empty((3, 3))
    W = np.empty((3, 3))
    for name, lam in _spectra(rng, 400):
        A = _matrix(rng, lam)
        if solver == "eigh3":
            l0, l1, l2, resid = eigh3(A, V, W)
        else:
            B = A.copy()
            jacobi3(B, V)
            l0, l1, l2 = B[0, 0], B[1, 1], B[2, 2]
            resid = None
        values = np.array([l0, l1, l2])
        true = np.linalg.norm(V @ np.diag(values) @ V.T - A)
        size = np.linalg.norm(A)
        assert np.abs(V.T @ V - np.eye(3)).max() <= 16 * EPS, name
        assert true <= 32 * EPS * size, (name, true / size)
        if resid is not None:
            assert abs(resid - true) <= 4 * EPS * size, name
        assert np.allclose(np.sort(values), np.linalg.eigvalsh(A), rtol=0.0, atol=32 * EPS * size), name


def test_closed_form_covers_the_spectra_without_the_fallback():
    """The closed form alone meets the residual that keeps :func:`eigh3` from running Jacobi, so the
    fallback is for what rounding has not been seen to produce."""
    rng = np.random.default_rng(4)
    V = np.empty((3, 3))
    for name, lam in _spectra(rng, 400):
        A = _matrix(rng, lam)
        values = np.array(_closed_form(A, V))
        resid = np.linalg.norm(V @ np.diag(values) @ V.T - A)
        assert resid <= CLOSED_FORM_RESIDUAL * np.linalg.norm(A), (name, resid)


@pytest.mark.parametrize("scale", [1e-150, 1e-30, 1e30, 1e150])
def test_scale_invariant_where_squares_would_under_or_overflow(scale):
    """Ellipsoids of any size: the decomposition of ``scale A`` is that of ``A``, values scaled, and the
    residual reported scales with it (it would underflow to 0 without the scaling, and the inner body's
    bound would then claim an exact decomposition)."""
    rng = np.random.default_rng(5)
    V = np.empty((3, 3))
    V1 = np.empty((3, 3))
    W = np.empty((3, 3))
    for name, lam in _spectra(rng, 50):
        A = _matrix(rng, lam)
        l_unit = np.array(eigh3(A, V1, W)[:3])
        l0, l1, l2, resid = eigh3(A * scale, V, W)
        assert np.allclose(np.array([l0, l1, l2]) / scale, l_unit, rtol=0.0, atol=32 * EPS * np.linalg.norm(A)), name
        true = np.linalg.norm(V @ np.diag(np.array([l0, l1, l2]) / scale) @ V.T - A) * scale
        assert abs(resid - true) <= 4 * EPS * np.linalg.norm(A) * scale, name
