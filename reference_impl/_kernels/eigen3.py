"""Eigen-decomposition of a symmetric 3 x 3 matrix: closed form, with cyclic Jacobi as the fallback.

:func:`eigh3` takes the eigenvalues from the trigonometric solution of the characteristic cubic, the
eigenvector of the best separated one from a cross product of two rows of ``A - lambda I`` (accurate
to about ``eps |A| / gap``, and the gap is at least half the spread), and the other two from the
exact 2 x 2 problem in the plane perpendicular to it, so ``V`` is orthonormal to rounding whatever
the spectrum (Eberly, *A Robust Eigensolver for 3 x 3 Symmetric Matrices*, 2014). It reports the
residual ``|V diag(lambda) V^T - A|_F``; above ``eps``-level the caller's matrix gets the Jacobi
sweeps instead (:func:`jacobi3`), which converge quadratically and cost about four times as much.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .segments import perpendicular_unit

#: Sweeps of the cyclic Jacobi eigen-solver (it converges quadratically: 5-6 do).
JACOBI_SWEEPS = 12
#: Residual ``|V diag(lambda) V^T - A|_F`` (relative to ``|A|_F``) above which :func:`eigh3` runs Jacobi.
CLOSED_FORM_RESIDUAL = 64.0 * 2.220446049250313e-16


@njit(cache=True, error_model="numpy")
def jacobi3(A, V):
    """Eigen-decomposition of the symmetric 3 x 3 ``A`` in place: ``A`` ends diagonal (its eigenvalues),
    ``V`` (3, 3) receives the eigenvectors as columns (cyclic Jacobi rotations)."""
    for i in range(3):
        for j in range(3):
            V[i, j] = 1.0 if i == j else 0.0
    for _ in range(JACOBI_SWEEPS):
        off = A[0, 1] * A[0, 1] + A[0, 2] * A[0, 2] + A[1, 2] * A[1, 2]
        diag = A[0, 0] * A[0, 0] + A[1, 1] * A[1, 1] + A[2, 2] * A[2, 2]
        if not off > 1e-36 * diag:
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            apq = A[p, q]
            if apq == 0.0:
                continue
            theta = (A[q, q] - A[p, p]) / (2.0 * apq)
            t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + np.sqrt(theta * theta + 1.0))
            cs = 1.0 / np.sqrt(t * t + 1.0)
            sn = t * cs
            for m in range(3):
                amp, amq = A[m, p], A[m, q]
                A[m, p], A[m, q] = cs * amp - sn * amq, sn * amp + cs * amq
            for m in range(3):
                apm, aqm = A[p, m], A[q, m]
                A[p, m], A[q, m] = cs * apm - sn * aqm, sn * apm + cs * aqm
            for m in range(3):
                vmp, vmq = V[m, p], V[m, q]
                V[m, p], V[m, q] = cs * vmp - sn * vmq, sn * vmp + cs * vmq


@njit(cache=True, inline="always", error_model="numpy")
def _quadratic_form(a00, a11, a22, a01, a02, a12, x0, x1, x2, y0, y1, y2):
    """``x^T A y`` of the symmetric ``A`` given by its upper triangle."""
    return (x0 * (a00 * y0 + a01 * y1 + a02 * y2)
            + x1 * (a01 * y0 + a11 * y1 + a12 * y2)
            + x2 * (a02 * y0 + a12 * y1 + a22 * y2))


@njit(cache=True, error_model="numpy")
def _closed_form(A, V):
    """The closed form of :func:`eigh3` (``A`` read, not written): returns the three eigenvalues, the
    eigenvectors in the columns of ``V`` (3, 3), in the same order. The entries are scaled to at most 1
    first, so that no square under- or overflows."""
    m = max(abs(A[0, 0]), abs(A[1, 1]), abs(A[2, 2]), abs(A[0, 1]), abs(A[0, 2]), abs(A[1, 2]))
    if not 0.0 < m < np.inf:
        for i in range(3):
            for j in range(3):
                V[i, j] = 1.0 if i == j else 0.0
        return A[0, 0], A[1, 1], A[2, 2]
    l0, l1, l2 = _closed_form_unit(A[0, 0] / m, A[1, 1] / m, A[2, 2] / m, A[0, 1] / m, A[0, 2] / m,
                                   A[1, 2] / m, V)
    return l0 * m, l1 * m, l2 * m


@njit(cache=True, error_model="numpy")
def _closed_form_unit(a00, a11, a22, a01, a02, a12, V):
    """:func:`_closed_form` of the matrix with the upper triangle given, entries at most 1 in size."""
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1
    if not p2 > 0.0:
        for i in range(3):
            for j in range(3):
                V[i, j] = 1.0 if i == j else 0.0
        return a00, a11, a22
    p = np.sqrt(p2 / 6.0)
    # det(B) / 2 of B = (A - q I) / p, in [-1, 1] up to rounding
    det = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02) + a02 * (a01 * a12 - b11 * a02))
    half_det = 0.5 * det / (p * p * p)
    phi = np.arccos(min(1.0, max(-1.0, half_det))) / 3.0
    lam_hi = q + 2.0 * p * np.cos(phi)
    lam_lo = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    lam_mid = 3.0 * q - lam_hi - lam_lo
    lam = lam_hi if lam_hi - lam_mid >= lam_mid - lam_lo else lam_lo
    # its eigenvector: the longest cross product of two rows of A - lam I
    r00, r11, r22 = a00 - lam, a11 - lam, a22 - lam
    c0x, c0y, c0z = a01 * a12 - a02 * r11, a02 * a01 - r00 * a12, r00 * r11 - a01 * a01
    c1x, c1y, c1z = a01 * r22 - a02 * a12, a02 * a02 - r00 * r22, r00 * a12 - a01 * a02
    c2x, c2y, c2z = r11 * r22 - a12 * a12, a12 * a02 - a01 * r22, a01 * a12 - r11 * a02
    n0 = c0x * c0x + c0y * c0y + c0z * c0z
    n1 = c1x * c1x + c1y * c1y + c1z * c1z
    n2 = c2x * c2x + c2y * c2y + c2z * c2z
    if n0 >= n1 and n0 >= n2:
        vx, vy, vz, nn = c0x, c0y, c0z, n0
    elif n1 >= n2:
        vx, vy, vz, nn = c1x, c1y, c1z, n1
    else:
        vx, vy, vz, nn = c2x, c2y, c2z, n2
    if not nn > 0.0:
        vx, vy, vz, nn = 1.0, 0.0, 0.0, 1.0
    inv = 1.0 / np.sqrt(nn)
    vx, vy, vz = vx * inv, vy * inv, vz * inv
    # the 2 x 2 problem in the plane perpendicular to v, by one exact Jacobi rotation
    e0, e1, e2 = perpendicular_unit(vx, vy, vz)
    f0, f1, f2 = vy * e2 - vz * e1, vz * e0 - vx * e2, vx * e1 - vy * e0
    m00 = _quadratic_form(a00, a11, a22, a01, a02, a12, e0, e1, e2, e0, e1, e2)
    m01 = _quadratic_form(a00, a11, a22, a01, a02, a12, e0, e1, e2, f0, f1, f2)
    m11 = _quadratic_form(a00, a11, a22, a01, a02, a12, f0, f1, f2, f0, f1, f2)
    # the rotation by half of atan2(2 m01, m00 - m11), from the half-angle formulas
    x, y = m00 - m11, 2.0 * m01
    rr = np.sqrt(x * x + y * y)
    cs, sn = 1.0, 0.0
    if rr > 0.0:
        c2, s2 = x / rr, y / rr
        if c2 >= 0.0:
            cs = np.sqrt(0.5 * (1.0 + c2))
            sn = s2 / (2.0 * cs)
        else:
            sn = np.sqrt(0.5 * (1.0 - c2))
            if s2 < 0.0:
                sn = -sn
            cs = s2 / (2.0 * sn)
    V[0, 0], V[1, 0], V[2, 0] = vx, vy, vz
    V[0, 1], V[1, 1], V[2, 1] = cs * e0 + sn * f0, cs * e1 + sn * f1, cs * e2 + sn * f2
    V[0, 2], V[1, 2], V[2, 2] = cs * f0 - sn * e0, cs * f1 - sn * e1, cs * f2 - sn * e2
    lam_v = _quadratic_form(a00, a11, a22, a01, a02, a12, vx, vy, vz, vx, vy, vz)
    lam_b = cs * cs * m00 + 2.0 * cs * sn * m01 + sn * sn * m11
    lam_c = sn * sn * m00 - 2.0 * cs * sn * m01 + cs * cs * m11
    return lam_v, lam_b, lam_c


@njit(cache=True, error_model="numpy")
def _residual(A, V, l0, l1, l2):
    """``|V diag(l) V^T - A|_F`` and ``|A|_F`` (``A`` symmetric, its upper triangle read), summed in units
    of the largest entry so that no square under- or overflows."""
    m = max(abs(A[0, 0]), abs(A[1, 1]), abs(A[2, 2]), abs(A[0, 1]), abs(A[0, 2]), abs(A[1, 2]))
    if not 0.0 < m < np.inf:
        return (0.0 if m == 0.0 else np.inf), m
    resid = 0.0
    size = 0.0
    for i in range(3):
        for j in range(3):
            a = (A[i, j] if i <= j else A[j, i]) / m
            e = (V[i, 0] * l0 * V[j, 0] + V[i, 1] * l1 * V[j, 1] + V[i, 2] * l2 * V[j, 2]) / m - a
            resid += e * e
            size += a * a
    return np.sqrt(resid) * m, np.sqrt(size) * m


@njit(cache=True, error_model="numpy")
def eigh3(A, V, W):
    """Eigen-decomposition of the symmetric 3 x 3 ``A`` (read, not written).

    Parameters
    ----------
    A : array, shape (3, 3)
    V : array, shape (3, 3)
        Receives the eigenvectors as columns (orthonormal to rounding).
    W : array, shape (3, 3)
        Work space (the Jacobi fallback's copy of ``A``).

    Returns
    -------
    l0, l1, l2 : float
        The eigenvalues, in the order of ``V``'s columns.
    residual : float
        ``|V diag(l) V^T - A|_F`` of the decomposition returned (the caller's error bound needs it).
    """
    l0, l1, l2 = _closed_form(A, V)
    resid, size = _residual(A, V, l0, l1, l2)
    if resid <= CLOSED_FORM_RESIDUAL * size:
        return l0, l1, l2, resid
    for i in range(3):
        for j in range(3):
            W[i, j] = A[i, j]
    jacobi3(W, V)
    l0, l1, l2 = W[0, 0], W[1, 1], W[2, 2]
    resid, _size = _residual(A, V, l0, l1, l2)
    return l0, l1, l2, resid
