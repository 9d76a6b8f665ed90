"""Seeded, stratified pair generators for the oracle-agreement tests.

For every unordered pair type of :data:`reference_impl.PAIR_KINDS` and every distance category
(:data:`CATEGORIES`: far > 5 cm, near 0-1 cm, touching |d| < 1e-12, shallow -1 cm-0, deep < -1 cm)
:func:`generate_pairs` returns ``n`` pairs of 1-50 cm shapes whose signed distance, as measured by
the independent oracle (:mod:`oracle`), lies in the category.

Hard configurations (zero-length and flat shapes, parallel, coaxial and intersecting axes, on-axis
placements, one body inside the other) are mixed in on purpose and recorded per pair in
``PairSet.recipe``. B is moved along the oracle's optimal direction towards the target distance and
a pair is kept only if the full oracle places it in the category. Everything is drawn from
``numpy.random.default_rng`` seeded by ``(seed, pair type, category)``, so a set is reproducible
from its arguments.

Details (ranges, recipes, placement): docs/oracle.md#pair-generator
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from oracle import oracle_signed_distance

import reference_impl as ri
from reference_impl import PAIR_KINDS
from scabench.geometry import random_rotations

__all__ = [
    "EQUIVALENCES",
    "CATEGORIES",
    "DEFAULT_N",
    "SLOW_N",
    "DEFAULT_SEED",
    "KINDS",
    "PairSet",
    "generate_pairs",
    "cached_pairs",
    "random_shapes",
    "translate",
    "concatenate",
    "build_shape",
]

KINDS = ("sphere", "capsule", "ellipsoid", "elliptical_capsule")
CATEGORIES = ("far", "near", "touching", "shallow", "deep")
SIZE_MIN, SIZE_MAX = 0.005, 0.25  # radii / semi-axes, m
LENGTH_MIN, LENGTH_MAX = 0.01, 0.5  # segment lengths, m
TOUCH_TOL = 1e-12
DEFAULT_N = 30  # pairs per pair type and category in the default (``make test``) run
SLOW_N = 400  # ... in the slow run: 5 x 400 = 2000 pairs per pair type
DEFAULT_SEED = 0

#: The equivalent forms every kernel must honour (each built by the closed-form and property tests).
EQUIVALENCES = (
    "zero-length capsule == sphere",
    "half_length=0 elliptical capsule == ellipsoid",
    "a=b=c elliptical capsule == capsule",
    "a=b=c ellipsoid == sphere",
)
# cheap oracle settings while a pair is being moved towards its target (the final measurement is full)
_LIGHT = {"n_directions": 1500, "n_starts": 2, "n_circle": 360, "nm_rounds": (80, 60)}

_AXIAL = ("capsule", "ellipsoid", "elliptical_capsule")  # kinds with a distinguished axis R[:, 2]
_ELLIPSOIDAL = ("ellipsoid", "elliptical_capsule")


# ----------------------------------------------------------------------------------------------
# Generic shape description: every shape has a centre and a rotation (axis = R[:, 2])
# ----------------------------------------------------------------------------------------------


@dataclass
class _Raw:
    """Shape parameters of a batch before they become a ``reference_impl`` shape."""

    kind: str
    center: np.ndarray  # (N, 3)
    rotation: np.ndarray  # (N, 3, 3)
    semi_axes: np.ndarray  # (N, 3); sphere/capsule use column 0 as the radius
    half_length: np.ndarray  # (N,); capsule: half segment length, sphere/ellipsoid: 0
    tags: list

    def copy(self) -> _Raw:
        return _Raw(self.kind, self.center.copy(), self.rotation.copy(), self.semi_axes.copy(),
                    self.half_length.copy(), [list(t) for t in self.tags])

    def size(self) -> np.ndarray:
        """Largest extent from the centre, (N,)."""
        if self.kind in ("sphere", "capsule"):
            return self.semi_axes[:, 0] + self.half_length
        return self.semi_axes.max(axis=1) + self.half_length

    def inradius(self) -> np.ndarray:
        """Radius of a ball about the centre contained in the shape, (N,)."""
        if self.kind in ("sphere", "capsule"):
            return self.semi_axes[:, 0]
        return self.semi_axes.min(axis=1)


def _frame_with_axis(rng: np.random.Generator, axis: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) whose column 2 is the unit ``axis`` (N, 3), random spin about it."""
    z = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    helper = rng.normal(size=z.shape)
    x = helper - np.einsum("ij,ij->i", helper, z)[:, None] * z
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=2)


def _unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def random_shapes(kind: str, n: int, rng: np.random.Generator, *, hard: float = 0.35) -> _Raw:
    """Random shapes of one kind, with shape-level hard modifiers mixed in.

    Parameters
    ----------
    kind : str
    n : int
    rng : numpy.random.Generator
    hard : float
        Probability that a shape gets one of its kind's hard modifiers.

    Returns
    -------
    _Raw
        Parameters with per-shape ``tags`` naming the modifiers applied.
    """
    center = rng.uniform(-0.6, 0.6, size=(n, 3))
    rotation = random_rotations(rng, n)
    axes = np.exp(rng.uniform(np.log(SIZE_MIN), np.log(SIZE_MAX), size=(n, 3)))
    half = 0.5 * rng.uniform(LENGTH_MIN, LENGTH_MAX, size=n)
    tags = [[] for _ in range(n)]
    if kind in ("sphere", "ellipsoid"):
        half[:] = 0.0
    if kind in ("sphere", "capsule"):
        axes[:, 1:] = axes[:, :1]
    mods = {
        "sphere": [],
        "capsule": ["zero_length"],
        "ellipsoid": ["a_eq_b", "a_eq_b_eq_c", "flat", "flat_disk", "needle"],
        "elliptical_capsule": ["zero_half_length", "a_eq_b", "a_eq_b_eq_c", "flat", "flat_disk", "flat_cap"],
    }[kind]
    if mods:
        pick = rng.random(n) < hard
        choice = rng.integers(0, len(mods), size=n)
        for i in np.nonzero(pick)[0]:
            m = mods[choice[i]]
            big = max(axes[i].max(), 20 * SIZE_MIN)
            if m in ("zero_length", "zero_half_length"):
                half[i] = 0.0
            elif m == "a_eq_b":
                axes[i, 1] = axes[i, 0]
            elif m == "a_eq_b_eq_c":
                axes[i, :] = axes[i, 0]
            elif m == "flat":  # one semi-axis 1/20 of the largest (a random one of x, y)
                axes[i] = big
                axes[i, rng.integers(0, 2)] = big / 20.0
                axes[i, 2] = rng.uniform(big / 20.0, big)
            elif m == "flat_disk":  # an oblate 20:1 ellipsoid, short along z
                axes[i] = [big, big * rng.uniform(0.5, 1.0), big / 20.0]
            elif m == "needle":  # a prolate 20:1 ellipsoid
                axes[i] = [big / 20.0, big / 20.0, big]
            elif m == "flat_cap":  # elliptical capsule with a 20:1 flat cap height
                axes[i, 2] = axes[i, :2].max() / 20.0
            tags[i].append(m)
    return _Raw(kind, center, rotation, axes, half, tags)


def build_shape(raw: _Raw):
    """The ``reference_impl`` batch for raw parameters."""
    if raw.kind == "sphere":
        return ri.Sphere(raw.center, raw.semi_axes[:, 0])
    if raw.kind == "capsule":
        z = raw.rotation[:, :, 2]
        return ri.Capsule(raw.center - raw.half_length[:, None] * z, raw.center + raw.half_length[:, None] * z,
                          raw.semi_axes[:, 0])
    if raw.kind == "ellipsoid":
        return ri.Ellipsoid(raw.center, raw.rotation, raw.semi_axes)
    return ri.EllipticalCapsule(raw.center, raw.rotation, raw.semi_axes, raw.half_length)


def translate(shape, t):
    """A copy of a shape (or batch) translated by ``t`` (shape (3,) or (N, 3))."""
    arr = shape.arrays()
    t = np.broadcast_to(np.asarray(t, dtype=np.float64), arr[next(iter(arr))].shape[:1] + (3,))
    keep = (lambda x: x) if shape.batched else (lambda x: x[0])
    if shape.kind == "sphere":
        return ri.Sphere(keep(arr["center"] + t), keep(arr["radius"]))
    if shape.kind == "capsule":
        return ri.Capsule(keep(arr["a"] + t), keep(arr["b"] + t), keep(arr["radius"]))
    if shape.kind == "ellipsoid":
        return ri.Ellipsoid(keep(arr["center"] + t), keep(arr["rotation"]), keep(arr["semi_axes"]))
    return ri.EllipticalCapsule(keep(arr["center"] + t), keep(arr["rotation"]), keep(arr["semi_axes"]),
                                keep(arr["half_length"]))


# ----------------------------------------------------------------------------------------------
# Pair recipes
# ----------------------------------------------------------------------------------------------


def _recipes(kind_a: str, kind_b: str, category: str) -> list[str]:
    out = ["random", "random"]
    if kind_a in _AXIAL and kind_b in _AXIAL:
        out += ["parallel", "coaxial"]
    if kind_a in _ELLIPSOIDAL or kind_b in _ELLIPSOIDAL:
        out += ["on_axis", "on_axis"]
    if category == "deep":
        out += ["inside", "contains"]
        if kind_a in _AXIAL and kind_b in _AXIAL:
            out += ["intersecting"]
    return out


def _place(rng: np.random.Generator, A: _Raw, B: _Raw, recipes: np.ndarray, category: str) -> np.ndarray:
    """Position B relative to A according to each pair's recipe (in place).

    Returns the preferred move direction per pair (zeros: use the oracle's normal).
    """
    n = len(A.center)
    snap = np.zeros((n, 3))
    reach = A.size() + B.size()
    if category == "deep":
        scale = rng.uniform(0.0, 0.6, n) * reach
    else:
        scale = rng.uniform(0.4, 1.6, n) * reach
    for i in range(n):
        rec = recipes[i]
        za = A.rotation[i, :, 2]
        if rec == "random":
            B.center[i] = A.center[i] + scale[i] * _unit_vectors(rng, 1)[0]
        elif rec in ("parallel", "coaxial"):
            if rng.random() < 0.5:
                B.rotation[i] = A.rotation[i]  # identical frames (also aligned cross-sections)
            else:
                B.rotation[i] = _frame_with_axis(rng, (za * rng.choice([-1.0, 1.0]))[None])[0]
            if rec == "parallel":
                side = _unit_vectors(rng, 1)[0]
                side -= (side @ za) * za
                side /= np.linalg.norm(side)
                B.center[i] = A.center[i] + scale[i] * side + rng.uniform(-0.5, 0.5) * A.half_length[i] * za
                snap[i] = side
            else:
                sgn = rng.choice([-1.0, 1.0])
                B.center[i] = A.center[i] + sgn * (scale[i] + A.half_length[i] + B.half_length[i]) * za
                snap[i] = sgn * za
        elif rec == "on_axis":
            host_is_a = A.kind in _ELLIPSOIDAL and (B.kind not in _ELLIPSOIDAL or rng.random() < 0.5)
            host, guest = (A, B) if host_is_a else (B, A)
            k = rng.integers(0, 3)
            line = host.rotation[i, :, k] * rng.choice([-1.0, 1.0])
            offset = scale[i] + (host.half_length[i] if k == 2 else 0.0)
            if guest.kind in _AXIAL:  # guest axis collinear with the host's principal axis
                guest.rotation[i] = _frame_with_axis(rng, line[None])[0]
                offset += guest.half_length[i]
            guest.center[i] = host.center[i] + offset * line
            snap[i] = line if host_is_a else -line
        elif rec in ("inside", "contains"):
            host, guest = (A, B) if rec == "inside" else (B, A)
            room = host.inradius()[i]
            if room < 4.0 * SIZE_MIN:  # too thin to hold a >= 1 cm body: thicken the host
                grow = 4.0 * SIZE_MIN / room
                host.semi_axes[i] = np.minimum(host.semi_axes[i] * grow, np.maximum(host.semi_axes[i], SIZE_MAX))
                room = host.inradius()[i]
            shrink = 0.3 * room / guest.size()[i]
            if shrink < 1.0:
                guest.semi_axes[i] *= shrink
                guest.half_length[i] *= shrink
            guest.center[i] = host.center[i] + 0.3 * room * rng.random() * _unit_vectors(rng, 1)[0]
        elif rec == "intersecting":
            zb = _unit_vectors(rng, 1)[0]
            if abs(zb @ za) > 0.99:
                zb = np.cross(za, [1.0, 0.0, 0.0]) if abs(za[0]) < 0.9 else np.cross(za, [0.0, 1.0, 0.0])
                zb /= np.linalg.norm(zb)
            B.rotation[i] = _frame_with_axis(rng, zb[None])[0]
            p = A.center[i] + rng.uniform(-1, 1) * A.half_length[i] * za
            B.center[i] = p - rng.uniform(-1, 1) * B.half_length[i] * zb
        else:  # pragma: no cover
            raise ValueError(rec)
    return snap


def _target(rng: np.random.Generator, category: str, n: int) -> np.ndarray:
    if category == "far":
        return rng.uniform(0.05, 0.5, n)
    if category == "near":
        return 10.0 ** rng.uniform(-8, -2, n)
    if category == "touching":
        return np.zeros(n)
    if category == "shallow":
        return -(10.0 ** rng.uniform(-8, -2, n))
    raise ValueError(category)


def _in_category(category: str, d: np.ndarray, loose: bool = False) -> np.ndarray:
    """Whether distances fall in a category (``loose``: widened for a cheap pre-selection)."""
    w = 1e-4 if loose else 0.0
    if category == "far":
        return d > 0.05 - w
    if category == "near":
        return (d > -w) & (d < 0.01 + w)
    if category == "touching":
        return np.abs(d) < (1e-4 if loose else TOUCH_TOL)
    if category == "shallow":
        return (d < w) & (d > -0.01 - w)
    if category == "deep":
        return d < -0.01 + w
    raise ValueError(category)


def _move(SA, SB, target: np.ndarray, movable: np.ndarray, snap: np.ndarray, oracle_kw: dict):
    """Translate B along the optimal direction (or the recipe's symmetry axis) by ``target - d``."""
    res = oracle_signed_distance(SA, SB, **oracle_kw)
    u = res.normal.copy()
    has_snap = np.linalg.norm(snap, axis=1) > 0
    align = np.einsum("ij,ij->i", u, snap)
    use = has_snap & (np.abs(align) > 1.0 - 1e-6)
    u[use] = np.sign(align[use])[:, None] * snap[use]
    step = np.where(movable, target - res.distance, 0.0)
    return translate(SB, step[:, None] * u)


# ----------------------------------------------------------------------------------------------
# Public generator
# ----------------------------------------------------------------------------------------------


@dataclass
class PairSet:
    """A batch of pairs with the oracle's answers.

    Attributes
    ----------
    kinds : (str, str)
    category : str
    A, B : reference_impl shape batches of length N
    distance : ndarray, shape (N,)
        Oracle signed distance at the final placement.
    normal : ndarray, shape (N, 3)
        Oracle optimal direction.
    recipe : ndarray of str, shape (N,)
        Pair recipe plus shape modifiers, e.g. ``"coaxial|A:zero_length|B:flat"``.
    """

    kinds: tuple
    category: str
    A: object
    B: object
    distance: np.ndarray
    normal: np.ndarray
    recipe: np.ndarray

    def __len__(self) -> int:
        return len(self.distance)

    def pair(self, i: int):
        """The i-th pair as two single shapes."""
        return self.A[i], self.B[i]


def _seed(seed: int, kind_a: str, kind_b: str, category: str) -> list[int]:
    return [int(seed), KINDS.index(kind_a), KINDS.index(kind_b), CATEGORIES.index(category)]


def generate_pairs(kind_a: str, kind_b: str, category: str, n: int, seed: int = 0, **oracle_kw) -> PairSet:
    """Seeded pairs of one pair type whose oracle distance falls in ``category``.

    Parameters
    ----------
    kind_a, kind_b : str
        Shape kinds (any order; ``(kind_a, kind_b)`` is the order of the returned pairs).
    category : {"far", "near", "touching", "shallow", "deep"}
    n : int
        Number of pairs.
    seed : int
    **oracle_kw
        Passed to :func:`oracle.oracle_signed_distance` for the final measurement.

    Returns
    -------
    PairSet
    """
    if category not in CATEGORIES:
        raise ValueError(f"unknown category {category!r}")
    rng = np.random.default_rng(_seed(seed, kind_a, kind_b, category))
    kept: list[tuple] = []
    total = 0
    for _attempt in range(12):
        m = max(8, int(1.5 * (n - total)) + 4)
        A, B = random_shapes(kind_a, m, rng), random_shapes(kind_b, m, rng)
        choices = _recipes(kind_a, kind_b, category)
        recipes = np.array(choices)[rng.integers(0, len(choices), size=m)]
        snap = _place(rng, A, B, recipes, category)
        SA, SB = build_shape(A), build_shape(B)
        movable = ~np.isin(recipes, ["inside", "contains", "intersecting"])
        if category != "deep":
            target = _target(rng, category, m)
            for _ in range(3 if category == "touching" else 2):  # cheap moves towards the target
                SB = _move(SA, SB, target, movable, snap, _LIGHT)
        # pre-select with the cheap oracle, then measure (and for touching: finish moving) with the full one
        rough = oracle_signed_distance(SA, SB, **_LIGHT).distance
        pre = _in_category(category, rough, loose=True) & (movable if category != "deep" else True)
        sel = np.nonzero(pre)[0][: int(1.25 * (n - total)) + 2]
        if len(sel) == 0:
            continue
        SA, SB, snap, recipes = SA[sel], SB[sel], snap[sel], recipes[sel]
        tags = [(A.tags[i], B.tags[i]) for i in sel]
        if category == "touching":
            for _ in range(2):
                SB = _move(SA, SB, np.zeros(len(sel)), np.ones(len(sel), dtype=bool), snap, oracle_kw)
        res = oracle_signed_distance(SA, SB, **oracle_kw)
        ok = _in_category(category, res.distance) & np.isfinite(res.distance)
        idx = np.nonzero(ok)[0][: n - total]
        if len(idx):
            labels = np.array(
                ["|".join([recipes[i]] + [f"A:{t}" for t in tags[i][0]] + [f"B:{t}" for t in tags[i][1]]) for i in idx]
            )
            kept.append((SA[idx], SB[idx], res.distance[idx], res.normal[idx], labels))
        total += len(idx)
        if total >= n:
            break
    if total < n:
        raise RuntimeError(f"could only generate {total} of {n} {kind_a}/{kind_b} pairs in category {category}")
    return PairSet(
        (kind_a, kind_b),
        category,
        concatenate([k[0] for k in kept]),
        concatenate([k[1] for k in kept]),
        np.concatenate([k[2] for k in kept]),
        np.concatenate([k[3] for k in kept]),
        np.concatenate([k[4] for k in kept]),
    )


def concatenate(shapes: list):
    """One batch from a list of shapes or batches of the same kind."""
    first = shapes[0]
    fields = {k: np.concatenate([s.arrays()[k] for s in shapes]) for k in first.arrays()}
    return type(first)(**fields)


@lru_cache(maxsize=256)
def cached_pairs(kind_a: str, kind_b: str, category: str, n: int, seed: int = 0) -> PairSet:
    """:func:`generate_pairs` memoised for the whole pytest run (several test modules share the sets).

    The returned arrays are read-only; do not modify the PairSet.
    """
    ps = generate_pairs(kind_a, kind_b, category, n, seed)
    for array in (ps.distance, ps.normal, ps.recipe):
        array.setflags(write=False)
    return ps


def all_pair_sets(n: int, seed: int = 0, categories=CATEGORIES):
    """Every pair type x category (a generator of PairSet)."""
    for kinds in PAIR_KINDS:
        for category in categories:
            yield generate_pairs(*kinds, category, n, seed)
