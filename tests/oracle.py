"""Independent signed-distance oracle and overlap test for the kernel tests.

Nothing here imports or re-implements code from ``reference_impl``'s kernels; only the shape
classes are read (through ``Shape.arrays()``).

:func:`oracle_signed_distance` uses the support-function identity
``sd(A, B) = max over unit u of -(h_A(u) + h_B(-u))``, exact for separated and penetrating bodies,
and searches every stratum of the unit sphere (a Fibonacci lattice, batched Nelder-Mead on the
smooth regions, golden-section search on the kink circles where a segment's support switches ends,
and their intersections). Every candidate is a value of the objective at a unit vector, so the
answer is a **certified lower bound** that can only miss the maximum, never overshoot (measured
within 3.3e-16 m of the closed-form references, ``tests/test_closed_form.py``). :func:`closest_points` is an
independent primal upper bound (SLSQP); :func:`surface_residual` and :func:`inside_residual` are
membership functions from the bodies' implicit descriptions. Details: docs/oracle.md
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize
from scipy.spatial import cKDTree

__all__ = [
    "OracleResult",
    "oracle_signed_distance",
    "g_value",
    "support",
    "surface_residual",
    "inside_residual",
    "closest_points",
    "shape_size",
    "fibonacci_sphere",
]

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0
_ROUNDS = (260, 160, 160)  # Nelder-Mead iteration budgets: first run, then two restarts


# ----------------------------------------------------------------------------------------------
# Shapes as arrays
# ----------------------------------------------------------------------------------------------


class _Body:
    """A batch of one kind of shape as plain arrays (leading dimension N)."""

    def __init__(self, kind: str, arrays: dict[str, np.ndarray]):
        self.kind = kind
        self.arrays = {k: np.asarray(v, dtype=np.float64) for k, v in arrays.items()}

    @classmethod
    def of(cls, shape) -> _Body:
        return cls(shape.kind, shape.arrays())

    def __len__(self) -> int:
        return len(next(iter(self.arrays.values())))

    def take(self, index) -> _Body:
        return _Body(self.kind, {k: v[index] for k, v in self.arrays.items()})

    def support(self, u: np.ndarray) -> np.ndarray:
        """Support function h(u) for directions ``u`` of shape (N, K, 3); returns (N, K)."""
        return support(self.kind, self.arrays, u)

    def kink_normal(self) -> np.ndarray:
        """Unit segment direction (N, 3), rows of zeros where the body has no kink circle."""
        arr = self.arrays
        if self.kind == "capsule":
            s = arr["b"] - arr["a"]
        elif self.kind == "elliptical_capsule":
            s = arr["rotation"][:, :, 2] * (arr["half_length"] > 0)[:, None]
        else:
            return np.zeros((len(self), 3))
        n = np.linalg.norm(s, axis=1)
        out = np.zeros_like(s)
        ok = n > 0
        out[ok] = s[ok] / n[ok, None]
        return out


def support(kind: str, arrays: dict[str, np.ndarray], u: np.ndarray) -> np.ndarray:
    """Support function of a batch of shapes.

    Parameters
    ----------
    kind : str
        One of ``sphere``, ``capsule``, ``ellipsoid``, ``elliptical_capsule``.
    arrays : dict of str -> ndarray
        The shape's fields with a leading batch dimension N (as ``Shape.arrays()``).
    u : ndarray, shape (N, K, 3)
        K directions per shape (need not be unit).

    Returns
    -------
    h : ndarray, shape (N, K)
    """
    norm_u = np.sqrt((u * u).sum(axis=-1))
    if kind == "sphere":
        return np.matmul(u, arrays["center"][:, :, None])[:, :, 0] + arrays["radius"][:, None] * norm_u
    if kind == "capsule":
        ends = np.stack([arrays["a"], arrays["b"]], axis=2)  # (N, 3, 2)
        return np.matmul(u, ends).max(axis=2) + arrays["radius"][:, None] * norm_u
    local = np.matmul(u, arrays["rotation"])  # rows of R^T u
    scaled = local * arrays["semi_axes"][:, None, :]  # D R^T u
    h = np.matmul(u, arrays["center"][:, :, None])[:, :, 0] + np.sqrt((scaled * scaled).sum(axis=-1))
    if kind == "ellipsoid":
        return h
    if kind == "elliptical_capsule":
        return h + arrays["half_length"][:, None] * np.abs(local[:, :, 2])
    raise ValueError(f"unknown shape kind {kind!r}")


def _g(A: _Body, B: _Body, u: np.ndarray) -> np.ndarray:
    """g(u) = -(h_A(u) + h_B(-u)) for unit directions u of shape (N, K, 3)."""
    return -(A.support(u) + B.support(-u))


def g_value(A, B, u) -> np.ndarray:
    """The objective ``g(u) = -(h_A(u) + h_B(-u))`` at unit directions.

    Every value is a lower bound of the signed distance; it equals it at an optimal direction.

    Parameters
    ----------
    A, B : reference_impl shapes (single or batches of equal N)
    u : array-like, shape (3,), (N, 3) or (N, K, 3)
        Directions; normalised here.

    Returns
    -------
    g : float or ndarray, shape (N,) or (N, K)
    """
    bA, bB = _Body.of(A), _Body.of(B)
    u = np.asarray(u, dtype=np.float64)
    squeeze = u.ndim
    if u.ndim == 1:
        u = u[None, None, :]
    elif u.ndim == 2:
        u = u[:, None, :]
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    n = max(len(bA), len(bB), len(u))
    if len(bA) != n:
        bA = bA.take(np.zeros(n, dtype=int))
    if len(bB) != n:
        bB = bB.take(np.zeros(n, dtype=int))
    if len(u) != n:
        u = np.broadcast_to(u, (n,) + u.shape[1:])
    out = _g(bA, bB, u)
    if squeeze == 1:
        return float(out[0, 0])
    if squeeze == 2:
        return out[:, 0]
    return out


# ----------------------------------------------------------------------------------------------
# Sampling helpers
# ----------------------------------------------------------------------------------------------


@lru_cache(maxsize=8)
def fibonacci_sphere(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A Fibonacci lattice of ``n`` unit vectors and the indices of each one's 10 nearest neighbours.

    Returns
    -------
    points : ndarray, shape (n, 3)
    neighbours : ndarray, shape (n, 10)
    """
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    rho = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    pts = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)
    _, idx = cKDTree(pts).query(pts, k=11)
    pts.setflags(write=False)
    nb = idx[:, 1:]
    nb.setflags(write=False)
    return pts, nb


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _tangent_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal e1, e2 spanning the plane normal to unit vectors u (shape (P, 3))."""
    pick = np.argmin(np.abs(u), axis=1)
    helper = np.zeros_like(u)
    helper[np.arange(len(u)), pick] = 1.0
    e1 = _unit(np.cross(u, helper))
    e2 = np.cross(u, e1)
    return e1, e2


def _pick_starts(values: np.ndarray, dirs: np.ndarray, mask: np.ndarray, k: int, cos_sep: float) -> np.ndarray:
    """Greedy choice of up to ``k`` well separated best directions per row.

    Parameters
    ----------
    values : (N, M) objective values; mask : (N, M) candidates allowed; dirs : (M, 3) or (N, M, 3).

    Returns
    -------
    idx : (N, k) indices into M (repeats the best one when fewer than k candidates exist).
    """
    vals = np.where(mask, values, -np.inf)
    n = len(vals)
    rows = np.arange(n)
    out = np.empty((n, k), dtype=int)
    for j in range(k):
        best = np.argmax(vals, axis=1)
        if j == 0:
            out[:, 0] = best
        else:
            exhausted = ~np.isfinite(vals[rows, best])
            out[:, j] = np.where(exhausted, out[:, 0], best)
        d = dirs[best] if dirs.ndim == 2 else dirs[rows, best]
        cos = dirs @ d.T if dirs.ndim == 2 else np.einsum("nmj,nj->nm", dirs, d)
        if dirs.ndim == 2:
            cos = cos.T
        vals = np.where(cos > cos_sep, -np.inf, vals)
    return out


# ----------------------------------------------------------------------------------------------
# Batched derivative-free optimisers
# ----------------------------------------------------------------------------------------------


def _nelder_mead_max(f, x0: np.ndarray, step: float, iters: int, xatol: float = 1e-13) -> tuple[np.ndarray, np.ndarray]:
    """Batched 2-D Nelder-Mead maximisation (standard coefficients 1, 2, 1/2, 1/2).

    Parameters
    ----------
    f : callable
        ``f(x, idx, rows=None)`` for points x of shape (K, m, 2) of the problems ``idx`` (or of
        ``idx[rows]``) returns the (K, m) values to maximise (several trial points per problem in
        one vectorised call).
    x0 : ndarray, shape (P, 2)
    step : float
        Initial simplex edge.
    iters : int
        Maximum iterations; a problem stops once its simplex is smaller than ``xatol``.

    Returns
    -------
    x_best : (P, 2), f_best : (P,)
    """
    p = len(x0)
    every = np.arange(p)
    simplex = np.stack([x0, x0 + [step, 0.0], x0 + [0.0, step]], axis=1)  # (P, 3, 2)
    fs = f(simplex, every)
    active = every
    for _ in range(iters):
        sx, sf = simplex[active], fs[active]
        rows = np.arange(len(active))
        order = np.argsort(-sf, axis=1)  # best first
        sx = sx[rows[:, None], order]
        sf = sf[rows[:, None], order]
        size = np.abs(sx[:, 1:] - sx[:, :1]).max(axis=(1, 2))
        simplex[active], fs[active] = sx, sf
        keep = size >= xatol
        if not np.any(keep):
            break
        if keep.sum() < 0.75 * len(keep):  # compact only when worth re-gathering the problem data
            active, sx, sf = active[keep], sx[keep], sf[keep]
        best, second, worst = sx[:, 0], sx[:, 1], sx[:, 2]
        fb, fsec, fw = sf[:, 0], sf[:, 1], sf[:, 2]
        centroid = 0.5 * (best + second)
        xr = 2.0 * centroid - worst  # reflection
        xe = 3.0 * centroid - 2.0 * worst  # expansion
        xoc = 1.5 * centroid - 0.5 * worst  # outside contraction
        xic = 0.5 * centroid + 0.5 * worst  # inside contraction
        fr, fe, foc, fic = f(np.stack([xr, xe, xoc, xic], axis=1), active).T
        new_x, new_f = worst.copy(), fw.copy()
        c_exp = fr > fb  # expansion or reflection beyond the best
        use_e = c_exp & (fe > fr)
        new_x = np.where(use_e[:, None], xe, np.where(c_exp[:, None], xr, new_x))
        new_f = np.where(use_e, fe, np.where(c_exp, fr, new_f))
        c_ref = ~c_exp & (fr > fsec)  # plain reflection
        new_x = np.where(c_ref[:, None], xr, new_x)
        new_f = np.where(c_ref, fr, new_f)
        c_out = ~c_exp & ~c_ref & (fr > fw)  # outside contraction
        ok_out = c_out & (foc >= fr)
        new_x = np.where(ok_out[:, None], xoc, new_x)
        new_f = np.where(ok_out, foc, new_f)
        c_in = ~c_exp & ~c_ref & ~c_out  # inside contraction
        ok_in = c_in & (fic > fw)
        new_x = np.where(ok_in[:, None], xic, new_x)
        new_f = np.where(ok_in, fic, new_f)
        shrink = (c_out & ~ok_out) | (c_in & ~ok_in)
        sx[:, 2], sf[:, 2] = new_x, new_f
        if np.any(shrink):
            k = np.nonzero(shrink)[0]
            s12 = best[k, None] + 0.5 * (sx[k, 1:] - best[k, None])
            sx[k, 1:], sf[k, 1:] = s12, f(s12, active, k)
        simplex[active], fs[active] = sx, sf
    i = np.argmax(fs, axis=1)
    return simplex[every, i], fs[every, i]


def _golden_max(f, lo: np.ndarray, hi: np.ndarray, tol: float = 1e-13, iters: int = 90):
    """Batched golden-section maximisation of a unimodal function on [lo, hi] (arrays of shape (P,)).

    ``f(t)`` takes abscissae of shape (P, m) and returns (P, m) values. Returns the best abscissa
    seen and its value, shape (P,) each.
    """
    a, b = np.array(lo, dtype=float), np.array(hi, dtype=float)
    best_t = 0.5 * (a + b)
    best_f = f(best_t[:, None])[:, 0]
    for _ in range(iters):
        if np.all(b - a < tol):
            break
        c = b - _GOLDEN * (b - a)
        d = a + _GOLDEN * (b - a)
        fc, fd = f(np.stack([c, d], axis=1)).T
        left = fc >= fd  # a maximum lies in [a, d]
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        t = np.where(left, c, d)
        ft = np.maximum(fc, fd)
        better = ft > best_f
        best_t = np.where(better, t, best_t)
        best_f = np.where(better, ft, best_f)
    return best_t, best_f


# ----------------------------------------------------------------------------------------------
# The oracle
# ----------------------------------------------------------------------------------------------


class OracleResult(NamedTuple):
    """Oracle answer for a batch of pairs.

    Attributes
    ----------
    distance : ndarray, shape (N,)
        Signed distance (a certified lower bound up to rounding).
    normal : ndarray, shape (N, 3)
        The maximising direction u* (unit, from A towards B).
    stratum : ndarray of str, shape (N,)
        Where the best candidate came from: ``smooth``, ``kink`` or ``corner``.
    """

    distance: np.ndarray
    normal: np.ndarray
    stratum: np.ndarray


def _oracle_block(A: _Body, B: _Body, n_directions: int, n_starts: int, n_circle: int, nm_rounds) -> OracleResult:
    n = len(A)
    pts, nbrs = fibonacci_sphere(n_directions)
    spacing = np.sqrt(4.0 * np.pi / n_directions)
    cand_u = []
    cand_g = []
    cand_tag = []

    # 1. global sampling
    gs = _g(A, B, np.broadcast_to(pts, (n,) + pts.shape))  # (n, M)
    is_max = gs >= gs[:, nbrs].max(axis=2)
    starts = _pick_starts(gs, pts, is_max, n_starts, np.cos(3.0 * spacing))  # (n, k)
    u0 = pts[starts].reshape(-1, 3)  # (n*k, 3)
    owner = np.repeat(np.arange(n), n_starts)
    cand_u.append(pts[np.argmax(gs, axis=1)])
    cand_g.append(gs.max(axis=1))
    cand_tag.append(np.full(n, "smooth"))

    # 2. smooth strata: batched Nelder-Mead in tangent charts, with restarts
    Ap, Bp = A.take(owner), B.take(owner)
    step = spacing
    for rnd, iters in enumerate(nm_rounds):
        e1, e2 = _tangent_basis(u0)

        cache = {}

        def f(x, idx, rows=None, u0=u0, e1=e1, e2=e2, cache=cache):
            if cache.get("idx") is not idx:  # gather the problem data once per active set
                cache.update(idx=idx, A=Ap.take(idx), B=Bp.take(idx), u0=u0[idx], e1=e1[idx], e2=e2[idx])
            Ac, Bc, u0c, e1c, e2c = (cache[k] for k in ("A", "B", "u0", "e1", "e2"))
            if rows is not None:  # a subset of the active problems (shrink steps)
                Ac, Bc, u0c, e1c, e2c = Ac.take(rows), Bc.take(rows), u0c[rows], e1c[rows], e2c[rows]
            u = _unit(u0c[:, None, :] + x[:, :, :1] * e1c[:, None, :] + x[:, :, 1:] * e2c[:, None, :])
            return _g(Ac, Bc, u)

        x, _ = _nelder_mead_max(f, np.zeros((len(u0), 2)), step, iters)
        u0 = _unit(u0 + x[:, :1] * e1 + x[:, 1:] * e2)
        step = spacing * (1e-3 if rnd == 0 else 1e-6)
    gv = _g(Ap, Bp, u0[:, None, :])[:, 0].reshape(n, n_starts)
    best = np.argmax(gv, axis=1)
    cand_u.append(u0.reshape(n, n_starts, 3)[np.arange(n), best])
    cand_g.append(gv[np.arange(n), best])
    cand_tag.append(np.full(n, "smooth"))

    # 3. kink circles
    kinks = [A.kink_normal(), B.kink_normal()]
    for s in kinks:
        has = np.linalg.norm(s, axis=1) > 0
        if not np.any(has):
            continue
        idx = np.nonzero(has)[0]
        e1, e2 = _tangent_basis(s[idx])
        theta = np.linspace(0.0, 2.0 * np.pi, n_circle, endpoint=False)
        circle = np.cos(theta)[None, :, None] * e1[:, None, :] + np.sin(theta)[None, :, None] * e2[:, None, :]
        Ai, Bi = A.take(idx), B.take(idx)
        gc = _g(Ai, Bi, circle)  # (m, n_circle)
        loc = (gc >= np.roll(gc, 1, axis=1)) & (gc >= np.roll(gc, -1, axis=1))
        k = min(4, n_circle)
        st = _pick_starts(gc, circle, loc, k, np.cos(4.0 * 2.0 * np.pi / n_circle))  # (m, k)
        own = np.repeat(np.arange(len(idx)), k)
        t0 = theta[st.reshape(-1)]
        dt = 2.0 * np.pi / n_circle
        E1, E2 = e1[own], e2[own]
        Ak, Bk = Ai.take(own), Bi.take(own)

        def fc(t, E1=E1, E2=E2, Ak=Ak, Bk=Bk):
            u = np.cos(t)[:, :, None] * E1[:, None, :] + np.sin(t)[:, :, None] * E2[:, None, :]
            return _g(Ak, Bk, u)

        t, gt = _golden_max(fc, t0 - 1.2 * dt, t0 + 1.2 * dt)
        gt = gt.reshape(len(idx), k)
        t = t.reshape(len(idx), k)
        j = np.argmax(gt, axis=1)
        tb = t[np.arange(len(idx)), j]
        ub = np.cos(tb)[:, None] * e1 + np.sin(tb)[:, None] * e2
        uu = np.array(cand_u[0])
        gg = np.full(n, -np.inf)
        uu[idx] = ub
        gg[idx] = gt[np.arange(len(idx)), j]
        cand_u.append(uu)
        cand_g.append(gg)
        cand_tag.append(np.full(n, "kink"))

    # 4. kink intersections
    cr = np.cross(kinks[0], kinks[1])
    crn = np.linalg.norm(cr, axis=1)
    ok = crn > 1e-12
    if np.any(ok):
        for sign in (1.0, -1.0):
            uu = np.array(cand_u[0])
            uu[ok] = sign * cr[ok] / crn[ok, None]
            gg = np.where(ok, _g(A, B, uu[:, None, :])[:, 0], -np.inf)
            cand_u.append(uu)
            cand_g.append(gg)
            cand_tag.append(np.full(n, "corner"))

    G = np.stack(cand_g, axis=1)
    U = np.stack(cand_u, axis=1)
    T = np.stack(cand_tag, axis=1)
    j = np.argmax(G, axis=1)
    r = np.arange(n)
    return OracleResult(G[r, j], U[r, j], T[r, j])


def oracle_signed_distance(
    A,
    B,
    *,
    n_directions: int = 6000,
    n_starts: int = 8,
    n_circle: int = 1440,
    nm_rounds: tuple = _ROUNDS,
    block: int = 128,
) -> OracleResult:
    """Signed distance by maximising ``-(h_A(u) + h_B(-u))`` over the unit sphere.

    Parameters
    ----------
    A, B : reference_impl shapes
        Single shapes or batches of equal N (a single shape is broadcast against a batch).
    n_directions : int
        Size of the Fibonacci lattice of the global stage.
    n_starts : int
        Number of local (Nelder-Mead) refinements per pair.
    n_circle : int
        Samples per kink circle before golden-section refinement.
    nm_rounds : tuple of int
        Iteration budgets of the Nelder-Mead run and its restarts.
    block : int
        Pairs processed together (memory ~ block * n_directions * 100 bytes).

    Returns
    -------
    OracleResult
        ``distance`` (N,), ``normal`` (N, 3), ``stratum`` (N,). For two single shapes the fields are
        a float, a (3,) array and a str.
    """
    bA, bB = _Body.of(A), _Body.of(B)
    single = not getattr(A, "batched", False) and not getattr(B, "batched", False)
    n = max(len(bA), len(bB))
    if len(bA) != n:
        if len(bA) != 1:
            raise ValueError(f"mismatched batch sizes {len(bA)} and {len(bB)}")
        bA = bA.take(np.zeros(n, dtype=int))
    if len(bB) != n:
        if len(bB) != 1:
            raise ValueError(f"mismatched batch sizes {len(bA)} and {len(bB)}")
        bB = bB.take(np.zeros(n, dtype=int))
    parts = [
        _oracle_block(
            bA.take(slice(i, i + block)), bB.take(slice(i, i + block)), n_directions, n_starts, n_circle, nm_rounds
        )
        for i in range(0, n, block)
    ]
    res = OracleResult(*(np.concatenate([getattr(p, f) for p in parts]) for f in OracleResult._fields))
    if single:
        return OracleResult(float(res.distance[0]), res.normal[0], str(res.stratum[0]))
    return res


# ----------------------------------------------------------------------------------------------
# Point membership (implicit descriptions, not support functions)
# ----------------------------------------------------------------------------------------------


def _implicit(kind: str, arrays: dict[str, np.ndarray], p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed residual of points ``p`` (N, 3) and a first-order conversion to metres.

    Returns ``(phi, metres)`` where ``phi < 0`` inside, ``phi = 0`` on the surface, and ``metres`` is
    an estimate of the signed Euclidean distance to the surface (exact for sphere and capsule,
    first order ``phi / |grad phi|`` for the ellipsoidal bodies).
    """
    p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
    if kind == "sphere":
        m = np.linalg.norm(p - arrays["center"], axis=1) - arrays["radius"]
        return m, m
    if kind == "capsule":
        a, b, r = arrays["a"], arrays["b"], arrays["radius"]
        ab = b - a
        L2 = np.einsum("ij,ij->i", ab, ab)
        t = np.where(L2 > 0, np.einsum("ij,ij->i", p - a, ab) / np.where(L2 > 0, L2, 1.0), 0.0)
        t = np.clip(t, 0.0, 1.0)
        m = np.linalg.norm(p - (a + t[:, None] * ab), axis=1) - r
        return m, m
    rot, axes = arrays["rotation"], arrays["semi_axes"]
    q = np.einsum("nji,nj->ni", rot, p - arrays["center"])  # R^T (p - c)
    if kind == "elliptical_capsule":
        h = arrays["half_length"]
        q = q.copy()
        q[:, 2] = q[:, 2] - np.clip(q[:, 2], -h, h)
    w = q / axes
    rho = np.linalg.norm(w, axis=1)
    phi = rho - 1.0
    grad = w / axes / np.where(rho > 0, rho, 1.0)[:, None]
    gn = np.linalg.norm(grad, axis=1)
    metres = np.where(rho > 0, phi / np.where(gn > 0, gn, 1.0), -axes.min(axis=1))
    return phi, metres


def surface_residual(shape, p) -> np.ndarray:
    """Distance-like residual of points from the surface of a shape, in metres.

    Sphere: ``| |p - c| - r |``; capsule: ``| dist(p, segment) - r |``; ellipsoid:
    ``| |D^-1 R^T (p - c)| - 1 |`` divided by the gradient norm (first-order distance); elliptical
    capsule: the same after removing the axial coordinate clamped to ``[-h, h]`` (the distance to
    the swept axis' nearest ellipsoid).

    Parameters
    ----------
    shape : reference_impl shape (single or batch of N)
    p : array-like, shape (3,) or (N, 3)

    Returns
    -------
    residual : ndarray, shape (N,) (non-negative)
    """
    _, m = _implicit(shape.kind, shape.arrays(), p)
    return np.abs(m)


def inside_residual(shape, p) -> np.ndarray:
    """Signed membership residual in metres: <= 0 inside, > 0 outside (see :func:`surface_residual`)."""
    _, m = _implicit(shape.kind, shape.arrays(), p)
    return m


def shape_size(shape) -> np.ndarray:
    """A characteristic size of each shape in metres (largest extent from its centre), shape (N,)."""
    arr = shape.arrays()
    if shape.kind == "sphere":
        return arr["radius"].copy()
    if shape.kind == "capsule":
        return 0.5 * np.linalg.norm(arr["b"] - arr["a"], axis=1) + arr["radius"]
    size = arr["semi_axes"].max(axis=1)
    if shape.kind == "elliptical_capsule":
        size = size + arr["half_length"]
    return size


# ----------------------------------------------------------------------------------------------
# Independent overlap test: closest points by constrained minimisation
# ----------------------------------------------------------------------------------------------


def _primal(kind: str, arrays: dict[str, np.ndarray], i: int):
    """Point parametrisation x = c + t s + M v of body i (|v| <= 1, |t| <= 1)."""
    if kind == "sphere":
        return arrays["center"][i], np.zeros(3), arrays["radius"][i] * np.eye(3)
    if kind == "capsule":
        a, b = arrays["a"][i], arrays["b"][i]
        return 0.5 * (a + b), 0.5 * (b - a), arrays["radius"][i] * np.eye(3)
    M = arrays["rotation"][i] * arrays["semi_axes"][i][None, :]
    s = arrays["rotation"][i][:, 2] * arrays["half_length"][i] if kind == "elliptical_capsule" else np.zeros(3)
    return arrays["center"][i], s, M


def _closest_pair(cA, sA, MA, cB, sB, MB, *, seed: int, starts: int):
    """Closest feasible points of one pair of primal parametrisations; returns (gap, x, y)."""
    scale = max(np.abs(MA).max(), np.abs(MB).max(), np.linalg.norm(sA), np.linalg.norm(sB), 1e-3)

    def points(z):
        x = cA + z[6] * sA + MA @ z[0:3]
        y = cB + z[7] * sB + MB @ z[3:6]
        return x, y

    def fun(z):
        x, y = points(z)
        d = (x - y) / scale
        return float(d @ d)

    def jac(z):
        x, y = points(z)
        d = 2.0 * (x - y) / scale**2
        return np.concatenate([MA.T @ d, -(MB.T @ d), [sA @ d, -(sB @ d)]])

    cons = [
        {"type": "ineq", "fun": lambda z: 1.0 - z[0:3] @ z[0:3], "jac": lambda z: np.r_[-2 * z[0:3], 0, 0, 0, 0, 0]},
        {"type": "ineq", "fun": lambda z: 1.0 - z[3:6] @ z[3:6], "jac": lambda z: np.r_[0, 0, 0, -2 * z[3:6], 0, 0]},
    ]
    bounds = [(-1.0, 1.0)] * 8
    best = None
    direction = cB - cA
    nd = np.linalg.norm(direction)
    direction = direction / nd if nd > 0 else np.array([1.0, 0.0, 0.0])
    tA = np.sign(sA @ direction)
    tB = -np.sign(sB @ direction)
    rng = np.random.default_rng(seed)
    inits = [
        np.r_[0.9 * direction, -0.9 * direction, tA, tB],  # the sides facing each other
        np.zeros(8),  # the centres
        np.r_[rng.uniform(-0.5, 0.5, 6), rng.uniform(-1, 1, 2)],
    ]
    for z0 in inits[:starts]:
        z0 = np.array(z0, dtype=float)
        for sl in (slice(0, 3), slice(3, 6)):
            nz = np.linalg.norm(z0[sl])
            if nz > 0.9:
                z0[sl] *= 0.9 / nz
        res = minimize(fun, z0, jac=jac, bounds=bounds, constraints=cons, method="SLSQP",
                       options={"ftol": 1e-20, "maxiter": 500})
        z = res.x.copy()
        for sl in (slice(0, 3), slice(3, 6)):
            nz = np.linalg.norm(z[sl])
            if nz > 1.0:
                z[sl] /= nz
        z[6:] = np.clip(z[6:], -1.0, 1.0)
        x, y = points(z)
        gap = float(np.linalg.norm(x - y))
        if best is None or gap < best[0]:
            best = (gap, x, y)
        if best[0] < 1e-12 * scale:  # a common point: no other start can do better
            break
    return best


def closest_points(A, B, *, starts: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Euclidean distance between two bodies (0 when they intersect) by constrained minimisation.

    Minimises ``|x - y|^2`` with ``x = c_A + t_A s_A + M_A v_A`` and ``y = c_B + t_B s_B + M_B v_B``
    subject to ``|v| <= 1`` and ``|t| <= 1`` (SLSQP, analytic gradients, several starts). The points
    returned are made exactly feasible, so ``gap`` is an upper bound of the true distance.

    Parameters
    ----------
    A, B : reference_impl shapes (single or batches of equal N)

    Returns
    -------
    gap : ndarray, shape (N,)
    x : ndarray, shape (N, 3)
        Point of A.
    y : ndarray, shape (N, 3)
        Point of B.
    """
    arrA, arrB = A.arrays(), B.arrays()
    n = max(len(A), len(B))
    ia = (lambda i: i) if len(A) == n else (lambda i: 0)
    ib = (lambda i: i) if len(B) == n else (lambda i: 0)
    gaps = np.empty(n)
    xs = np.empty((n, 3))
    ys = np.empty((n, 3))
    for i in range(n):
        best = _closest_pair(*_primal(A.kind, arrA, ia(i)), *_primal(B.kind, arrB, ib(i)), seed=i, starts=starts)
        gaps[i], xs[i], ys[i] = best
    return gaps, xs, ys
