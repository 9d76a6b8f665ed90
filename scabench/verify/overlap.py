"""An independent overlap test and surface-membership residuals from the shapes' implicit functions.

Nothing here calls :func:`reference_impl.signed_distance` or any of its kernels; only the shape
parameters are read. The property runner (:mod:`scabench.verify.properties`) uses it to judge the
*sign* of any backend's distance and to check that witness points lie on the surfaces.

Each primitive is ``{x : phi(x) <= 0}`` for a convex ``phi = gamma - 1`` (``gamma`` a gauge-like
distance to the shape's core). A and B overlap iff ``min over x of max(phi_A, phi_B) <= 0``, found
with SLSQP from several starts, and every answer is **certified**: overlap by a point inside both,
separation by a plane whose support-function gap is positive. When neither certificate holds (the
shapes touch to within rounding) the test says so (:attr:`OverlapResult.decided` is False) instead
of guessing.

Details (the implicit functions, the epigraph problem, the certificates): docs/verification.md#overlap-test
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from reference_impl.shapes import Capsule, Ellipsoid, EllipticalCapsule, Shape, Sphere

__all__ = [
    "OverlapResult",
    "OverlapSettings",
    "OVERLAP_SETTINGS",
    "implicit",
    "implicit_gradient",
    "surface_residual",
    "support",
    "bounding_ball",
    "overlap",
    "overlaps",
]


@dataclass(frozen=True)
class OverlapSettings:
    """Numerical settings of the overlap test.

    Attributes
    ----------
    ftol : float
        SLSQP's convergence tolerance on the (scaled, dimensionless) objective.
    max_iterations : int
        SLSQP iteration limit per start.
    certificate_margin : float
        A certificate is accepted only beyond this margin: ``max(phi_A, phi_B) < -margin`` for an
        overlap (dimensionless), a plane gap ``> margin * size`` metres for a separation.
    good_enough : float
        Starts are skipped once a certificate stronger than this (dimensionless) is found.
    """

    ftol: float = 1e-15
    max_iterations: int = 200
    certificate_margin: float = 1e-12
    good_enough: float = 1e-6


OVERLAP_SETTINGS = OverlapSettings()


@dataclass(frozen=True)
class OverlapResult:
    """Outcome of :func:`overlap`.

    Attributes
    ----------
    overlapping : bool or None
        True if the shapes share a point, False if separated, None if undecided (touching).
    value : float
        ``min over x of max(phi_A(x), phi_B(x))`` as found (dimensionless; an upper bound of the
        true minimum).
    point : array, shape (3,)
        The minimiser found.
    plane_gap : float
        Support-function gap of the certificate plane, metres (> 0 proves separation; NaN if not
        computed).
    """

    overlapping: bool | None
    value: float
    point: np.ndarray
    plane_gap: float

    @property
    def decided(self) -> bool:
        """Whether a certificate was found."""
        return self.overlapping is not None


def _require_single(shape: Shape, name: str) -> None:
    if not isinstance(shape, Shape):
        raise ValueError(f"{name}: expected a reference_impl shape, got {type(shape).__name__}")
    if shape.batched:
        raise ValueError(f"{name}: expected a single shape, got a batch of {len(shape)}")


def _points(x) -> np.ndarray:
    p = np.asarray(x, dtype=np.float64)
    if p.shape == (3,):
        return p.reshape(1, 3)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"x: expected shape (3,) or (M, 3), got {p.shape}")
    return p


def _core_offset(shape: Shape, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Offsets from the core, scaled and unscaled.

    Returns
    -------
    scaled : array, shape (M, 3)
        The offset in the shape's unit metric (``gamma = |scaled|``).
    metric : array, shape (M, 3)
        ``grad_x (gamma^2) / 2`` in world coordinates.
    """
    if isinstance(shape, Sphere):
        q = x - shape.center
        r = float(shape.radius)
        return q / r, q / r**2
    if isinstance(shape, Capsule):
        a, b, r = np.asarray(shape.a), np.asarray(shape.b), float(shape.radius)
        s = b - a
        ss = float(s @ s)
        t = np.zeros(len(x)) if ss == 0.0 else np.clip((x - a) @ s / ss, 0.0, 1.0)
        q = x - (a + t[:, None] * s)
        return q / r, q / r**2
    R = np.asarray(shape.rotation)
    axes = np.asarray(shape.semi_axes)
    p = (x - shape.center) @ R
    if isinstance(shape, EllipticalCapsule):
        h = float(shape.half_length)
        p = p.copy()
        p[:, 2] -= np.clip(p[:, 2], -h, h)
    elif not isinstance(shape, Ellipsoid):
        raise ValueError(f"shape: unknown shape type {type(shape).__name__}")
    return p / axes, (p / axes**2) @ R.T


def implicit(shape: Shape, x) -> np.ndarray:
    """The convex implicit function ``phi`` of the module docstring (``<= 0`` inside).

    Parameters
    ----------
    shape : Shape
        A single shape.
    x : array-like, shape (3,) or (M, 3)

    Returns
    -------
    phi : array, shape (M,)
    """
    _require_single(shape, "shape")
    scaled, _ = _core_offset(shape, _points(x))
    return np.linalg.norm(scaled, axis=1) - 1.0


def implicit_gradient(shape: Shape, x) -> np.ndarray:
    """Gradient of ``phi``, shape (M, 3); zero where ``phi`` is not differentiable (on the core)."""
    _require_single(shape, "shape")
    scaled, metric = _core_offset(shape, _points(x))
    gamma = np.linalg.norm(scaled, axis=1)
    out = np.zeros_like(metric)
    nz = gamma > 0.0
    out[nz] = metric[nz] / gamma[nz, None]
    return out


def _min_half_thickness(shape: Shape) -> float:
    if isinstance(shape, (Sphere, Capsule)):
        return float(shape.radius)
    return float(np.min(shape.semi_axes))


def surface_residual(shape: Shape, x) -> np.ndarray:
    """Estimated distance (metres) of points from the shape's surface, from ``phi`` alone.

    ``|phi(x)| / |grad phi(x)|``: exact for spheres and capsules, first-order accurate for the
    ellipsoidal kinds (the Newton step to the level set ``phi = 0``). A point on the core (where
    ``phi = -1`` and the gradient vanishes) gets the shape's smallest half-thickness.

    Parameters
    ----------
    shape : Shape
    x : array-like, shape (3,) or (M, 3)

    Returns
    -------
    residual : array, shape (M,)
    """
    phi = implicit(shape, x)
    grad = np.linalg.norm(implicit_gradient(shape, x), axis=1)
    out = np.full(len(phi), _min_half_thickness(shape))
    ok = grad > 0.0
    out[ok] = np.abs(phi[ok]) / grad[ok]
    return out


def support(shape: Shape, u) -> np.ndarray:
    """Support function ``h(u) = max over x in shape of u.x``.

    Parameters
    ----------
    shape : Shape
    u : array-like, shape (3,) or (M, 3)

    Returns
    -------
    h : array, shape (M,)
    """
    _require_single(shape, "shape")
    u = _points(u)
    if isinstance(shape, Sphere):
        return u @ shape.center + float(shape.radius) * np.linalg.norm(u, axis=1)
    if isinstance(shape, Capsule):
        return np.maximum(u @ shape.a, u @ shape.b) + float(shape.radius) * np.linalg.norm(u, axis=1)
    R = np.asarray(shape.rotation)
    h = u @ shape.center + np.linalg.norm((u @ R) * shape.semi_axes, axis=1)
    if isinstance(shape, EllipticalCapsule):
        h = h + float(shape.half_length) * np.abs(u @ R[:, 2])
    return h


def bounding_ball(shape: Shape) -> tuple[np.ndarray, float]:
    """A ball containing the shape: centre, shape (3,), and radius (metres)."""
    _require_single(shape, "shape")
    if isinstance(shape, Sphere):
        return np.asarray(shape.center, dtype=np.float64), float(shape.radius)
    if isinstance(shape, Capsule):
        a, b = np.asarray(shape.a), np.asarray(shape.b)
        return 0.5 * (a + b), float(0.5 * np.linalg.norm(b - a) + shape.radius)
    extra = float(shape.half_length) if isinstance(shape, EllipticalCapsule) else 0.0
    return np.asarray(shape.center, dtype=np.float64), float(np.max(shape.semi_axes) + extra)


def _starts(ca, ra, cb, rb) -> list[np.ndarray]:
    weighted = ca + ra / (ra + rb) * (cb - ca)
    return [0.5 * (ca + cb), weighted, ca, cb]


def overlap(A: Shape, B: Shape, settings: OverlapSettings = OVERLAP_SETTINGS) -> OverlapResult:
    """Decide whether two shapes overlap, with a certificate (see the module docstring).

    Parameters
    ----------
    A, B : Shape
        Single shapes.
    settings : OverlapSettings

    Returns
    -------
    OverlapResult
    """
    _require_single(A, "A")
    _require_single(B, "B")
    ca, ra = bounding_ball(A)
    cb, rb = bounding_ball(B)
    scale = max(ra, rb)
    origin = 0.5 * (ca + cb)

    def psi_and_grad(shape, y):
        x = origin + scale * y.reshape(1, 3)
        scaled, metric = _core_offset(shape, x)
        return float(scaled[0] @ scaled[0]) - 1.0, 2.0 * scale * metric[0]

    def fun(z):
        return z[3]

    def fun_jac(z):
        return np.array([0.0, 0.0, 0.0, 1.0])

    def cons(z):
        return np.array([z[3] - psi_and_grad(A, z[:3])[0], z[3] - psi_and_grad(B, z[:3])[0]])

    def cons_jac(z):
        _, ga = psi_and_grad(A, z[:3])
        _, gb = psi_and_grad(B, z[:3])
        return np.array([[*(-ga), 1.0], [*(-gb), 1.0]])

    best_value, best_x = np.inf, None
    result = None
    for x0 in _starts(ca, ra, cb, rb):
        y0 = (x0 - origin) / scale
        t0 = max(psi_and_grad(A, y0)[0], psi_and_grad(B, y0)[0])
        sol = minimize(fun, np.array([*y0, t0]), jac=fun_jac, method="SLSQP",
                       constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                       options={"ftol": settings.ftol, "maxiter": settings.max_iterations})
        x = origin + scale * np.asarray(sol.x[:3])
        value = float(max(implicit(A, x)[0], implicit(B, x)[0]))
        if value < best_value:
            best_value, best_x = value, x
        result = _certify(A, B, best_x, best_value, scale, settings)
        if result.overlapping is True and -result.value > settings.good_enough:
            break
        if result.overlapping is False and result.plane_gap > settings.good_enough * scale:
            break
    return result


def _certify(A, B, x, value, scale, settings) -> OverlapResult:
    if value < -settings.certificate_margin:
        return OverlapResult(True, value, x, np.nan)
    ga = implicit_gradient(A, x)[0]
    gb = implicit_gradient(B, x)[0]
    gap = np.nan
    for n in (ga - gb, ga, -gb):  # at the optimum all three are the same direction
        norm = float(np.linalg.norm(n))
        if norm > 0.0:
            n = n / norm
            g = float(-(support(A, n)[0] + support(B, -n)[0]))
            gap = g if np.isnan(gap) else max(gap, g)
    if gap > settings.certificate_margin * scale:
        return OverlapResult(False, value, x, gap)
    return OverlapResult(None, value, x, gap)


def overlaps(A: Shape, B: Shape) -> bool | None:
    """True if A and B share a point, False if separated, None if they touch to within rounding."""
    return overlap(A, B).overlapping
