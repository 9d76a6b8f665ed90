"""Closed forms, a single-pair oracle and the result conventions for the backend adapter tests.

Why a second oracle beside ``tests/oracle.py``: that one is the batched, stratified oracle the
kernel tests rest on (1e-10 m over thousands of pairs). The adapter tests need single pairs at a
peer's tolerance (1e-4 m and up), witness-point and sign conventions, and closed forms; an
implementation of their own, written apart from both the kernels and the kernel oracle, keeps a
fault in either from passing the adapters unnoticed. Neither calls ``reference_impl``'s kernels.

- sphere-sphere, sphere-capsule, capsule-capsule: exact closed forms through segment-segment
  distance (a sphere is a zero-length segment swept by a ball);
- any convex pair: ``sd(A, B) = max_{|u|=1} -(h_A(u) + h_B(-u))``,
  maximised by multi-start Nelder-Mead on the sphere of directions - slow but independent,
  accurate to about 1e-10 m on body-sized shapes.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

import reference_impl as ri
from scabench.backends import get_backend
from scabench.geometry import random_rotation, tangent_basis


def closest_segment_segment(p1, q1, p2, q2):
    """Closest points of segments p1-q1 and p2-q2 (Ericson, RTCD 5.1.9, with the parallel branch).

    Returns
    -------
    c1, c2 : array, shape (3,)
    """
    p1, q1, p2, q2 = (np.asarray(x, dtype=np.float64) for x in (p1, q1, p2, q2))
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    if a == 0.0 and e == 0.0:
        return p1, p2
    if a == 0.0:
        return p1, p2 + np.clip(f / e, 0.0, 1.0) * d2
    c = d1 @ r
    if e == 0.0:
        return p1 + np.clip(-c / a, 0.0, 1.0) * d1, p2
    b = d1 @ d2
    denom = a * e - b * b
    s = np.clip((b * f - c * e) / denom, 0.0, 1.0) if denom > 1e-300 else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, np.clip(-c / a, 0.0, 1.0)
    elif t > 1.0:
        t, s = 1.0, np.clip((b - c) / a, 0.0, 1.0)
    return p1 + s * d1, p2 + t * d2


def _segment(shape):
    if shape.kind == "sphere":
        c = np.asarray(shape.center)
        return c, c, float(shape.radius)
    return np.asarray(shape.a), np.asarray(shape.b), float(shape.radius)


def closed_form(A, B) -> float:
    """Exact signed distance of two balls-swept-segments (spheres and capsules)."""
    pa, qa, ra = _segment(A)
    pb, qb, rb = _segment(B)
    c1, c2 = closest_segment_segment(pa, qa, pb, qb)
    return float(np.linalg.norm(c2 - c1)) - ra - rb


def support(shape, u):
    """Support function h_K(u) for directions u, shape (M, 3); returns shape (M,)."""
    u = np.atleast_2d(u)
    if shape.kind == "sphere":
        return u @ shape.center + shape.radius * np.linalg.norm(u, axis=1)
    if shape.kind == "capsule":
        return np.maximum(u @ shape.a, u @ shape.b) + shape.radius * np.linalg.norm(u, axis=1)
    local = u @ shape.rotation
    h = u @ shape.center + np.linalg.norm(local * shape.semi_axes, axis=1)
    if shape.kind == "elliptical_capsule":
        h = h + shape.half_length * np.abs(local[:, 2])
    return h


def _fibonacci(n):
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5**0.5) * i
    return np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)])


def oracle(A, B, n_start: int = 400, n_refine: int = 6) -> float:
    """sd(A, B) = max_u -(h_A(u) + h_B(-u)) by multi-start Nelder-Mead on the sphere."""

    def g(u):
        u = np.atleast_2d(u)
        u = u / np.linalg.norm(u, axis=1, keepdims=True)
        return -(support(A, u) + support(B, -u))

    cand = _fibonacci(n_start)
    vals = g(cand)
    best = -np.inf
    for idx in np.argsort(vals)[::-1][:n_refine]:
        u0 = cand[idx]
        e1, e2 = tangent_basis(u0)
        step = 0.2
        x0 = np.zeros(2)
        for _ in range(3):  # restarts shrink the simplex around the optimum
            res = minimize(lambda x, u0=u0, e1=e1, e2=e2: -g(u0 + x[0] * e1 + x[1] * e2)[0], x0,
                           method="Nelder-Mead",
                           options={"xatol": 1e-13, "fatol": 1e-16, "maxiter": 4000,
                                    "initial_simplex": x0 + np.array([[0, 0], [step, 0], [0, step]])})
            x0, step = res.x, step * 0.05
        best = max(best, -float(res.fun))
    return best


def random_shape(kind: str, rng, center=None, scale: float = 1.0):
    """A body-sized random shape (metres) of ``kind`` near ``center``."""
    c = np.zeros(3) if center is None else np.asarray(center, dtype=np.float64)
    if kind == "sphere":
        return ri.Sphere(c, rng.uniform(0.03, 0.08) * scale)
    if kind == "capsule":
        d = rng.normal(size=3)
        d *= rng.uniform(0.1, 0.3) * scale / np.linalg.norm(d)
        return ri.Capsule(c - d / 2, c + d / 2, rng.uniform(0.03, 0.06) * scale)
    axes = rng.uniform(0.05, 0.17, 3) * scale
    if kind == "ellipsoid":
        return ri.Ellipsoid(c, random_rotation(rng), axes)
    return ri.EllipticalCapsule(c, random_rotation(rng), axes, rng.uniform(0.05, 0.25) * scale)


def random_pair(kind_a: str, kind_b: str, rng, gap_range=(-0.05, 0.1)):
    """A random pair whose centres are placed so that the distance roughly spans ``gap_range``."""
    A = random_shape(kind_a, rng)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    B0 = random_shape(kind_b, rng)
    # place B along u: distance is monotone in the offset; pick an offset from the support widths
    reach = support(A, u[None])[0] + support(B0, -u[None])[0]
    offset = reach + rng.uniform(*gap_range)
    B = translate(B0, offset * u)
    return A, B


def translate(shape, t):
    t = np.asarray(t, dtype=np.float64)
    if shape.kind == "sphere":
        return ri.Sphere(shape.center + t, shape.radius)
    if shape.kind == "capsule":
        return ri.Capsule(shape.a + t, shape.b + t, shape.radius)
    if shape.kind == "ellipsoid":
        return ri.Ellipsoid(shape.center + t, shape.rotation, shape.semi_axes)
    return ri.EllipticalCapsule(shape.center + t, shape.rotation, shape.semi_axes, shape.half_length)


def on_surface(shape, p) -> float:
    """Signed distance-like residual of point p to the exact surface (0 on it), in metres.

    Exact for spheres and capsules; for ellipsoids and elliptical capsules it is
    ``(|D^-1 q| - 1) * min(semi_axes)`` - zero exactly on the surface, a scaled residual elsewhere.
    """
    p = np.asarray(p, dtype=np.float64)
    if shape.kind == "sphere":
        return float(np.linalg.norm(p - shape.center) - shape.radius)
    if shape.kind == "capsule":
        a, b = np.asarray(shape.a), np.asarray(shape.b)
        d = b - a
        t = 0.0 if d @ d == 0 else np.clip((p - a) @ d / (d @ d), 0, 1)
        return float(np.linalg.norm(p - (a + t * d)) - shape.radius)
    local = (p - shape.center) @ shape.rotation
    if shape.kind == "elliptical_capsule":
        local[2] -= np.clip(local[2], -shape.half_length, shape.half_length)
    return float((np.linalg.norm(local / shape.semi_axes) - 1.0) * np.min(shape.semi_axes))


def assert_convention(res, A, B, *, atol: float, surface_atol: float | None = None):
    """Check a DistanceResult against the suite's convention (witnesses, normal, surfaces)."""
    n = np.asarray(res.normal)
    assert abs(np.linalg.norm(n) - 1.0) < 1e-9, f"normal not unit: {n}"
    gap = np.asarray(res.point_b) - np.asarray(res.point_a)
    assert np.allclose(gap, res.distance * n, rtol=0.0, atol=atol), (gap, res.distance, n)
    if surface_atol is not None:
        assert abs(on_surface(A, res.point_a)) <= surface_atol, ("point_a off A", on_surface(A, res.point_a))
        assert abs(on_surface(B, res.point_b)) <= surface_atol, ("point_b off B", on_surface(B, res.point_b))


def sampled_outcomes(backend, kinds, rng, n: int, exact=closed_form, **pair_options):
    """``n`` random pairs of ``kinds`` with their exact distance and what ``backend`` answers.

    Parameters
    ----------
    backend : Backend
    kinds : (str, str)
    rng : numpy.random.Generator
    n : int
    exact : callable
        ``exact(A, B)``: :func:`closed_form` (spheres and capsules) or :func:`oracle`.
    **pair_options
        Passed to :func:`random_pair` (``gap_range``).

    Yields
    ------
    A, B : Shape
    exact : float
    outcome : DistanceResult or marker
    """
    for _ in range(n):
        A, B = random_pair(*kinds, rng, **pair_options)
        yield A, B, exact(A, B), backend.distance(A, B)


def tessellated_answers(family: str, A, B, levels=("coarse", "medium", "fine")):
    """What the tessellated backend ``family`` answers on one pair at each of ``levels``.

    Yields
    ------
    distance : float
        The distance of ``family@level``.
    info : dict
        Its ``pair_info`` (the two tessellations' Hausdorff errors ``hausdorff_a``, ``hausdorff_b``).
    """
    for level in levels:
        backend = get_backend(f"{family}@{level}")
        yield backend.distance(A, B).distance, backend.pair_info(A, B)
