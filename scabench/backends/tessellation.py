"""Inscribed tessellations of the four primitives, with their measured Hausdorff error.

Neither FCL nor coal has an elliptical capsule, and their mesh (BVH) and convex-hull paths are
compared on every pair type, so each shape is tessellated here - once per size and level, in its
local frame (:func:`scabench.backends._geometry.local_frame`), and posed per query.

The mesh is a latitude-longitude grid of the swept ellipsoid whose vertices all lie on the exact
surface: a closed convex polytope inscribed in the shape, so the same vertex set serves the BVH and
the convex-hull backends. Its Hausdorff error ``H`` (from support functions, refined by
Nelder-Mead) bounds what the tessellation alone can change:
``|sd(P_A, P_B) - sd(K_A, K_B)| <= H_A + H_B``. A cylinder band shorter than
:attr:`TessellationSettings.merge_band_rel` times ``c`` is merged and its ``h`` added to ``H``.
:meth:`Tessellation.signed_distance` is negative inside (trimesh's is positive inside).

Details (construction, the Hausdorff computation and its validation): docs/peers.md#tessellation
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from reference_impl.shapes import Shape
from scabench.backends._geometry import Frame, local_frame, support_local
from scabench.backends.base import NoSignedDistance
from scabench.geometry import tangent_basis

__all__ = [
    "Level",
    "LEVELS",
    "LEVEL_ORDER",
    "DEFAULT_LEVEL",
    "LocalMesh",
    "Tessellation",
    "TessellationSettings",
    "SETTINGS",
    "check_level",
    "local_mesh",
    "tessellate",
    "sampled_hausdorff",
    "overlapping_soups",
    "bvh_marker",
    "TessellatedMixin",
]


@dataclass(frozen=True)
class Level:
    """A tessellation resolution.

    Attributes
    ----------
    name : str
    n_around : int
        Vertices per ring (longitude steps).
    n_lat : int
        Latitude rings per half-ellipsoid cap, the rim included and the pole excluded.
    """

    name: str
    n_around: int
    n_lat: int


LEVELS = {
    "coarse": Level("coarse", 12, 3),
    "medium": Level("medium", 24, 6),
    "fine": Level("fine", 48, 12),
    "xfine": Level("xfine", 96, 24),
}
LEVEL_ORDER = ("coarse", "medium", "fine", "xfine")
# Each level doubles n_around and n_lat, so its vertices contain the coarser level's: the
# polytopes are nested (coarse inside medium inside fine inside the shape) and a hull distance can
# only decrease, towards the exact one, as the level refines.
DEFAULT_LEVEL = "medium"


@dataclass(frozen=True)
class TessellationSettings:
    """Knobs of the tessellation module (no magic numbers in the code).

    Attributes
    ----------
    cache_size : int
        Local meshes kept (an LRU cache keyed by size and level).
    refine_starts : int
        Candidate directions refined by Nelder-Mead when measuring the Hausdorff error.
    refine_xatol, refine_fatol : float
        Nelder-Mead tolerances (radians in the tangent plane, metres relative to the shape size).
    refine_step : float
        Initial simplex size (radians) for the refinement, relative to the angular grid step.
    validation_samples : int
        Surface samples used by :func:`sampled_hausdorff` by default.
    validation_rtol : float
        Documented agreement of the two Hausdorff estimates (used by the tests).
    candidate_faces : int
        Triangles measured exactly per point before the bound check when ``rtree`` is missing.
    bound_chunk_pairs : int
        Point-triangle lower bounds held in memory at once in that case.
    merge_band_rel : float
        A cylinder band with ``h < merge_band_rel * c`` is merged (see the module docstring).
    """

    cache_size: int = 1024
    refine_starts: int = 4
    refine_xatol: float = 1e-10
    refine_fatol: float = 1e-15
    refine_step: float = 0.5
    validation_samples: int = 20000
    validation_rtol: float = 1e-2
    candidate_faces: int = 32
    bound_chunk_pairs: int = 4_000_000
    merge_band_rel: float = 1e-9


SETTINGS = TessellationSettings()


def check_level(level: str) -> Level:
    """Validate a level name and return the :class:`Level`."""
    if isinstance(level, Level):
        return level
    if level not in LEVELS:
        raise ValueError(f"level: must be one of {LEVEL_ORDER}, got {level!r}")
    return LEVELS[level]


@dataclass(frozen=True, eq=False)
class LocalMesh:
    """A tessellation in the shape's local frame (cached; arrays are read-only).

    Attributes
    ----------
    key : tuple
        ``(a, b, c, h, level_name)``, the cache key (and the key adapters cache library geometry by).
    vertices : array, shape (V, 3)
        On the exact surface.
    faces : array of int64, shape (F, 3)
        Counter-clockwise seen from outside.
    plane_normals : array, shape (F, 3)
        Unit outward facet normals.
    plane_offsets : array, shape (F,)
        ``plane_normals . x <= plane_offsets`` inside.
    hausdorff : float
        Hausdorff distance (metres) between the polytope and the exact body.
    """

    key: tuple
    vertices: np.ndarray
    faces: np.ndarray
    plane_normals: np.ndarray
    plane_offsets: np.ndarray
    hausdorff: float

    def __hash__(self) -> int:  # identity of content is the key (adapters cache models by it)
        return hash(self.key)

    def __eq__(self, other) -> bool:
        return isinstance(other, LocalMesh) and self.key == other.key

    @property
    def level(self) -> str:
        return self.key[4]

    @property
    def semi_axes(self) -> np.ndarray:
        return np.array(self.key[:3])

    @property
    def half_length(self) -> float:
        return self.key[3]


def _rings(a: float, b: float, c: float, h: float, level: Level) -> list[np.ndarray]:
    """Vertex rings from the south pole to the north pole (poles as rings of one vertex)."""
    theta = 2.0 * np.pi * np.arange(level.n_around) / level.n_around
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    phis = 0.5 * np.pi * np.arange(level.n_lat) / level.n_lat

    def ring(phi: float, z_shift: float, sign: float) -> np.ndarray:
        return np.column_stack([a * np.cos(phi) * cos_t, b * np.cos(phi) * sin_t,
                                np.full_like(theta, sign * c * np.sin(phi) + z_shift)])

    lower = [ring(p, -h, -1.0) for p in phis[::-1]]  # from near the south pole to the lower rim
    upper = [ring(p, h, 1.0) for p in phis]  # from the upper rim to near the north pole
    if h == 0.0:
        upper = upper[1:]  # the rims coincide
    south = np.array([[0.0, 0.0, -c - h]])
    north = np.array([[0.0, 0.0, c + h]])
    return [south, *lower, *upper, north]


def _triangulate(rings: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    sizes = [len(r) for r in rings]
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    vertices = np.concatenate(rings)
    faces = []
    n = sizes[1]
    j = np.arange(n)
    k = (j + 1) % n
    for i in range(len(rings) - 1):
        s0, s1 = starts[i], starts[i + 1]
        if sizes[i] == 1:  # fan around the south pole
            faces.append(np.column_stack([np.full(n, s0), s1 + k, s1 + j]))
        elif sizes[i + 1] == 1:  # fan around the north pole
            faces.append(np.column_stack([s0 + j, s0 + k, np.full(n, s1)]))
        else:
            faces.append(np.column_stack([s0 + j, s0 + k, s1 + k]))
            faces.append(np.column_stack([s0 + j, s1 + k, s1 + j]))
    faces = np.concatenate(faces).astype(np.int64)
    # Orient outward: the origin is inside the convex polytope, so each outward facet normal
    # points away from it.
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, tri.sum(axis=1)) < 0
    faces[flip] = faces[flip][:, ::-1]
    return vertices, faces


def _planes(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return normal, np.einsum("ij,ij->i", normal, tri[:, 0])


def _gap(semi_axes, h, vertices, u):
    """h_K(u) - h_P(u) for unit directions u, shape (M, 3)."""
    return support_local(semi_axes, h, u) - (u @ vertices.T).max(axis=1)


def _hausdorff(semi_axes: np.ndarray, h: float, vertices: np.ndarray, faces: np.ndarray,
               normals: np.ndarray, offsets: np.ndarray, level: Level) -> float:
    from scipy.optimize import minimize

    # Candidate directions: the facet normals, where h_P(n_F) is the facet's own offset, and
    # the bisectors of adjacent facets' normals, where h_P is attained on the shared edge (both
    # exact because P is convex), so no vertex scan is needed before the refinement.
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    owner = np.tile(np.arange(len(faces)), 3)
    key = np.sort(edges, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, owner = key[order], owner[order]
    same = np.all(key[1:] == key[:-1], axis=1)
    f1, f2, edge_vertex = owner[:-1][same], owner[1:][same], key[:-1][same][:, 0]
    bis = normals[f1] + normals[f2]
    keep = np.linalg.norm(bis, axis=1) > 0
    bis, edge_vertex = bis[keep], edge_vertex[keep]
    bis /= np.linalg.norm(bis, axis=1, keepdims=True)
    cand = np.concatenate([normals, bis])
    gaps = support_local(semi_axes, h, cand) - np.concatenate(
        [offsets, np.einsum("ij,ij->i", bis, vertices[edge_vertex])])
    best = float(gaps.max())
    step = SETTINGS.refine_step * 2.0 * np.pi / level.n_around
    for idx in np.argsort(gaps)[::-1][: SETTINGS.refine_starts]:
        u0 = cand[idx]
        e1, e2 = tangent_basis(u0)

        def neg(x, u0=u0, e1=e1, e2=e2):
            u = u0 + x[0] * e1 + x[1] * e2
            u = u / np.linalg.norm(u)
            return -_gap(semi_axes, h, vertices, u[None, :])[0]

        res = minimize(neg, np.zeros(2), method="Nelder-Mead",
                       options={"xatol": SETTINGS.refine_xatol,
                                "fatol": SETTINGS.refine_fatol * float(semi_axes.max()),
                                "initial_simplex": np.array([[0.0, 0.0], [step, 0.0], [0.0, step]])})
        best = max(best, -float(res.fun))
    return best


@functools.lru_cache(maxsize=SETTINGS.cache_size)
def _local_mesh_cached(a: float, b: float, c: float, h: float, level_name: str) -> LocalMesh:
    level = LEVELS[level_name]
    band = 0.0 if h < SETTINGS.merge_band_rel * c else h  # a sliver band: merged, its h added to the error
    vertices, faces = _triangulate(_rings(a, b, c, band, level))
    normals, offsets = _planes(vertices, faces)
    semi = np.array([a, b, c])
    hd = _hausdorff(semi, band, vertices, faces, normals, offsets, level) + (h - band)
    for arr in (vertices, faces, normals, offsets):
        arr.setflags(write=False)
    return LocalMesh((a, b, c, h, level_name), vertices, faces, normals, offsets, hd)


def local_mesh(semi_axes, half_length: float, level: str = DEFAULT_LEVEL) -> LocalMesh:
    """The (cached) local tessellation of the swept ellipsoid ``(semi_axes, half_length)``.

    Parameters
    ----------
    semi_axes : array-like, shape (3,)
        Each > 0.
    half_length : float
        >= 0.
    level : str
        One of :data:`LEVEL_ORDER`.

    Returns
    -------
    mesh : LocalMesh
    """
    lv = check_level(level)
    s = np.asarray(semi_axes, dtype=np.float64).reshape(-1)
    if s.shape != (3,) or not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise ValueError(f"semi_axes: expected three finite values > 0, got {semi_axes!r}")
    if not np.isfinite(half_length) or half_length < 0:
        raise ValueError(f"half_length: must be finite and >= 0, got {half_length!r}")
    return _local_mesh_cached(float(s[0]), float(s[1]), float(s[2]), float(half_length), lv.name)


@dataclass(frozen=True)
class Tessellation:
    """A posed tessellation of one shape.

    Attributes
    ----------
    mesh : LocalMesh
        The cached local mesh (shared by every pose of the same size).
    frame : Frame
        The shape's pose.
    """

    mesh: LocalMesh
    frame: Frame

    @property
    def level(self) -> str:
        return self.mesh.level

    @property
    def hausdorff(self) -> float:
        """Hausdorff distance (metres) to the exact shape."""
        return self.mesh.hausdorff

    @property
    def vertices(self) -> np.ndarray:
        """World-frame vertices, shape (V, 3)."""
        return self.frame.to_world(self.mesh.vertices)

    @property
    def faces(self) -> np.ndarray:
        """Triangles, shape (F, 3), outward (counter-clockwise seen from outside)."""
        return self.mesh.faces

    def to_trimesh(self):
        """The world-frame mesh as a ``trimesh.Trimesh`` (not re-processed)."""
        import trimesh

        return trimesh.Trimesh(vertices=self.vertices, faces=np.array(self.faces), process=False)

    def contains(self, points) -> np.ndarray:
        """Whether world points, shape (M, 3), lie inside the (convex) polytope; shape (M,)."""
        p = self.frame.to_local(np.atleast_2d(np.asarray(points, dtype=np.float64)))
        return np.all(p @ self.mesh.plane_normals.T <= self.mesh.plane_offsets, axis=1)

    def signed_distance(self, points) -> np.ndarray:
        """Signed distance from the mesh surface to world points, **negative inside**; shape (M,).

        The suite's convention. ``trimesh.proximity.signed_distance`` returns the opposite sign
        (positive inside) and needs ``rtree``; this computes the unsigned distance with trimesh
        (see :func:`_distance_to_mesh`) and takes the sign from the convex containment test.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        unsigned = _distance_to_mesh(self.to_trimesh(), pts)
        return np.where(self.contains(pts), -unsigned, unsigned)


def tessellate(shape: Shape, level: str = DEFAULT_LEVEL) -> Tessellation:
    """The tessellation of a single shape at a level.

    Parameters
    ----------
    shape : Sphere, Capsule, Ellipsoid or EllipticalCapsule
        A single shape (a zero-length capsule is tessellated as its sphere).
    level : str
        One of :data:`LEVEL_ORDER`.

    Returns
    -------
    tessellation : Tessellation
    """
    frame = local_frame(shape)
    return Tessellation(local_mesh(frame.semi_axes, frame.half_length, level), frame)


def _surface_samples(semi_axes: np.ndarray, h: float, n: int, rng) -> np.ndarray:
    """Points on the exact local surface: parametric samples of both caps and the band."""
    a, b, c = semi_axes
    theta = rng.uniform(0.0, 2.0 * np.pi, n)
    phi = rng.uniform(-0.5 * np.pi, 0.5 * np.pi, n)
    z = c * np.sin(phi) + np.sign(phi) * h
    pts = np.column_stack([a * np.cos(phi) * np.cos(theta), b * np.cos(phi) * np.sin(theta), z])
    if h > 0:
        m = n // 4
        t = rng.uniform(-h, h, m)
        th = rng.uniform(0.0, 2.0 * np.pi, m)
        pts = np.concatenate([pts, np.column_stack([a * np.cos(th), b * np.sin(th), t])])
    return pts


def sampled_hausdorff(mesh: LocalMesh, n_samples: int | None = None, seed: int = 0) -> float:
    """An independent (lower) estimate of :attr:`LocalMesh.hausdorff` by surface sampling.

    Samples the exact surface parametrically and measures each sample's distance to the mesh
    with ``trimesh.proximity.closest_point``; the maximum is a lower bound of the Hausdorff
    distance that tends to it as the sampling densifies.

    Parameters
    ----------
    mesh : LocalMesh
    n_samples : int, optional
        Defaults to :attr:`TessellationSettings.validation_samples`.
    seed : int

    Returns
    -------
    hausdorff : float
    """
    import trimesh

    rng = np.random.default_rng(seed)
    pts = _surface_samples(mesh.semi_axes, mesh.half_length, n_samples or SETTINGS.validation_samples, rng)
    tm = trimesh.Trimesh(vertices=np.array(mesh.vertices), faces=np.array(mesh.faces), process=False)
    return float(np.max(_distance_to_mesh(tm, pts)))


def _distance_to_mesh(tm, points: np.ndarray) -> np.ndarray:
    """Unsigned distance from points, shape (M, 3), to a trimesh surface; shape (M,).

    ``trimesh.proximity.closest_point`` needs the optional ``rtree`` package. Without it the same
    exact point-triangle distances (``trimesh.triangles.closest_point``) are evaluated by branch
    and bound: each triangle's bounding ball and plane give lower bounds, the ``SETTINGS.candidate_faces``
    most promising triangles are measured exactly, and a point whose best exact distance is not
    below the next lower bound is measured against every triangle. The result is exact either way.
    """
    import trimesh

    try:
        import rtree  # noqa: F401
    except ImportError:
        pass
    else:
        return trimesh.proximity.closest_point(tm, points)[1]

    tri = tm.triangles
    centers = tri.mean(axis=1)
    radii = np.linalg.norm(tri - centers[:, None, :], axis=2).max(axis=1)
    normals = np.asarray(tm.face_normals)
    offsets = np.einsum("ij,ij->i", normals, tri[:, 0])
    k = min(SETTINGS.candidate_faces, len(tri) - 1)
    out = np.empty(len(points))
    chunk = max(1, SETTINGS.bound_chunk_pairs // len(tri))

    def exact(p, faces):
        """Distances, shape faces.shape, from points p (M, 3) to triangles faces (M, j)."""
        q = np.repeat(p, faces.shape[1], axis=0)
        closest = trimesh.triangles.closest_point(tri[faces.ravel()], q)
        return np.linalg.norm(closest - q, axis=1).reshape(faces.shape)

    for start in range(0, len(points), chunk):
        pts = points[start:start + chunk]
        # lower bounds of the point-triangle distance: the bounding ball and the triangle's plane
        lower = np.maximum(np.linalg.norm(pts[:, None, :] - centers[None], axis=2) - radii,
                           np.abs(pts @ normals.T - offsets))
        cand = np.argpartition(lower, k, axis=1)[:, : k + 1]
        cand = np.take_along_axis(cand, np.argsort(np.take_along_axis(lower, cand, axis=1), axis=1), axis=1)
        best = exact(pts, cand[:, :k]).min(axis=1)
        doubt = best > np.take_along_axis(lower, cand[:, k:], axis=1)[:, 0]  # not certified
        doubtful = np.flatnonzero(doubt)
        if len(doubtful):
            every = np.broadcast_to(np.arange(len(tri)), (len(doubtful), len(tri)))
            best[doubtful] = exact(pts[doubtful], every).min(axis=1)
        out[start:start + len(pts)] = best
    return out


def overlapping_soups(ta: Tessellation, tb: Tessellation) -> bool:
    """Whether one (convex) tessellation has a vertex inside the other: a BVH-BVH distance, which sees
    two triangle soups with no inside, reports such a pair as separated."""
    return bool(tb.contains(ta.vertices[:1])[0] or ta.contains(tb.vertices[:1])[0])


def bvh_marker(d: float, ta: Tessellation, tb: Tessellation, contact_distance: float, colliding,
               library: str, backend: str, penetration_note: str = "0 on penetration") -> NoSignedDistance | None:
    """The marker for a BVH-BVH distance that is not a signed distance, or None if it is one.

    Parameters
    ----------
    d : float
        The library's BVH-BVH distance of the two posed tessellations.
    ta, tb : Tessellation
    contact_distance : float
        At or below this (metres) ``colliding()`` tells a genuine contact from the unsigned 0 on penetration.
    colliding : callable
        Takes no argument; whether the library's collision check finds the two meshes intersecting.
    library, backend : str
        The library's name for the message, and the backend's name.
    penetration_note : str
        What the message says, in brackets, about the unsigned distance.
    """
    if d <= contact_distance and math.isfinite(d):
        if colliding():
            return NoSignedDistance(
                f"{library} BVH-BVH distance returned {d!r} for intersecting meshes: it is unsigned "
                f"({penetration_note})", "bvh_penetration", d, backend)
    elif d > 0 and overlapping_soups(ta, tb):
        return NoSignedDistance(
            f"{library} BVH-BVH distance returned {d!r} but one mesh lies inside the other: a BVH is "
            "a triangle soup with no inside", "contained", d, backend)
    return None


class TessellatedMixin:
    """The tessellated adapters' shared part: their level and name, each pair's tessellations, the level's
    description and each pair's Hausdorff errors.

    Listed first among an adapter's bases, so that its :meth:`__init__` and :meth:`pair_info` are the ones
    used; the adapter names its :attr:`family`.

    Parameters
    ----------
    level : str
        Tessellation level, one of :data:`LEVEL_ORDER`.
    **options
        Passed on to the adapter's library base.
    """

    #: The backend's name without its ``@level``, e.g. ``"coal-hull"``.
    family: str
    level: str

    def __init__(self, level: str = DEFAULT_LEVEL, **options):
        super().__init__(**options)
        self.level = check_level(level).name
        self.name = f"{self.family}@{self.level}"

    def tessellations(self, A: Shape, B: Shape) -> tuple[Tessellation, Tessellation]:
        """The two shapes' tessellations at the backend's level."""
        return tessellate(A, self.level), tessellate(B, self.level)

    def tessellation_info(self) -> dict:
        """The level's entries of the adapter's ``info``."""
        lv = check_level(self.level)
        return {"tessellation": self.level, "n_around": lv.n_around, "n_lat": lv.n_lat,
                "hausdorff": "per shape: see pair_info"}

    def pair_info(self, A: Shape, B: Shape) -> dict:
        """The two tessellations' Hausdorff errors (m) and face counts."""
        ta, tb = self.tessellations(A, B)
        return {"tessellation": self.level, "hausdorff_a": ta.hausdorff, "hausdorff_b": tb.hausdorff,
                "n_faces_a": len(ta.faces), "n_faces_b": len(tb.faces)}
