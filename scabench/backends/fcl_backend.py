"""python-fcl adapters: ``fcl`` (signed request), ``fcl-unsigned``, ``fcl-mesh`` and ``fcl-hull``.

Sphere, capsule and ellipsoid map to FCL primitives posed by :func:`._geometry.local_frame`; FCL has
no elliptical capsule, so the primitive backends return :class:`~.base.Unsupported` for it and
``fcl-mesh`` / ``fcl-hull`` use a :mod:`.tessellation`. What a caller must know:

- ``fcl`` (GJK/EPA, libccd, tolerance not settable) errs by about 1e-6 to 1e-5 m; the solver
  cannot be chosen from python-fcl, so a ``gjk_solver_type`` option is rejected.
- Answers that are not a signed distance come back as :class:`~.base.NoSignedDistance`:
  ``unsigned_sentinel`` (``fcl-unsigned`` on a penetrating non capsule-capsule pair),
  ``bvh_penetration`` and ``contained`` (``fcl-mesh``), ``solver_failure`` (nearly concentric
  spheres, on which the query would never return).

Details (shape mapping and the python-fcl 0.7 quirks handled here): docs/peers.md#fcl
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import fcl  # noqa: E402  (the registry imports this module only when python-fcl is installed)
import numpy as np

from reference_impl.shapes import Shape
from scabench.backends._geometry import Frame, primitive_size
from scabench.backends.base import BackendBase, NoSignedDistance, Outcome
from scabench.backends.tessellation import DEFAULT_LEVEL, LocalMesh, TessellatedMixin, bvh_marker

__all__ = ["FCLSettings", "SETTINGS", "FCLPrimitiveBackend", "FCLMeshBackend", "library_version"]

NO_ELLIPTICAL_CAPSULE = "no elliptical capsule primitive in FCL; see fcl-mesh / fcl-hull"
PRIMITIVE_KINDS = frozenset({"sphere", "capsule", "ellipsoid"})


@dataclass(frozen=True)
class FCLSettings:
    """Settings of the FCL adapters.

    Attributes
    ----------
    degenerate_capsule_length : float
        A capsule segment at most this long (metres) is a zero-length capsule.
    contact_distance : float
        A BVH-BVH distance at or below this (metres) triggers the collision check that tells a
        genuine contact from FCL's unsigned 0 on penetration.
    cache_size : int
        BVH / Convex models kept (LRU, keyed by tessellation; read once at import).
    concentric_sphere_ratio : float
        The signed sphere-sphere query is not made when the centres are closer than this times the
        sum of the radii: python-fcl 0.7.0.11's GJK/EPA never returns there (seen: radii 5 and 3 cm,
        centres 1e-4 m apart or closer hang; 1e-3 m returns).
    """

    degenerate_capsule_length: float = 0.0
    contact_distance: float = 0.0
    cache_size: int = 128
    concentric_sphere_ratio: float = 0.01


SETTINGS = FCLSettings()


def library_version() -> str:
    """``"python-fcl <version>"``."""
    from fcl.version import __version__

    return f"python-fcl {__version__}"


def _transform(frame: Frame) -> fcl.Transform:
    return fcl.Transform(np.array(frame.rotation), np.array(frame.translation))


_PRIMITIVES = {"sphere": fcl.Sphere, "capsule": fcl.Capsule, "ellipsoid": fcl.Ellipsoid}


def _primitive(shape: Shape, zero_length_as_sphere: bool) -> tuple[object, Frame]:
    kind, size, frame = primitive_size(shape, "FCL", SETTINGS.degenerate_capsule_length, zero_length_as_sphere)
    return _PRIMITIVES[kind](*size), frame


def _concentric_spheres(g1, f1: Frame, g2, f2: Frame) -> bool:
    """Two spheres so nearly concentric that FCL's signed query (GJK/EPA) would not terminate."""
    if not (isinstance(g1, fcl.Sphere) and isinstance(g2, fcl.Sphere)):
        return False
    gap = float(np.linalg.norm(np.asarray(f2.translation) - np.asarray(f1.translation)))
    return gap < SETTINGS.concentric_sphere_ratio * (g1.radius + g2.radius)


def _query(g1, f1: Frame, g2, f2: Frame, signed: bool):
    """One FCL distance query with a fresh request and result (never reuse a DistanceResult)."""
    o1 = fcl.CollisionObject(g1, _transform(f1))
    o2 = fcl.CollisionObject(g2, _transform(f2))
    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=signed)
    result = fcl.DistanceResult()
    d = fcl.distance(o1, o2, request, result)
    return float(d), result, o1, o2


class _FCLBase(BackendBase):
    def __init__(self, **options):
        if "gjk_solver_type" in options:
            raise ValueError("gjk_solver_type: python-fcl ignores it (the binding passes it as the C++ "
                             "DistanceRequest's rel_err; the solver is always libccd), so it is not offered")
        if options:
            raise ValueError(f"unknown option(s) for an FCL backend: {sorted(options)}")
        self.version = library_version()


class FCLPrimitiveBackend(_FCLBase):
    """FCL primitives (sphere, capsule, ellipsoid).

    Parameters
    ----------
    signed : bool
        ``enable_signed_distance`` of the request: True is backend ``fcl`` (GJK/EPA), False is
        ``fcl-unsigned`` (analytic capsule-capsule; other penetrating pairs have no signed value).
    """

    unsupported_kinds = {"elliptical_capsule": NO_ELLIPTICAL_CAPSULE}

    def __init__(self, signed: bool = True, **options):
        super().__init__(**options)
        self.signed = bool(signed)
        self.name = "fcl" if self.signed else "fcl-unsigned"

    @property
    def info(self) -> dict:
        return {"enable_signed_distance": self.signed, "gjk_solver": "libccd (not selectable from python-fcl)",
                "distance_tolerance": "FCL default (not settable from python-fcl)"}

    def time_library_call(self, pairs, repeats: int = 1) -> float:
        prepared = []
        for A, B in pairs:
            (g1, f1), (g2, f2) = (_primitive(S, zero_length_as_sphere=self.signed) for S in (A, B))
            if self.signed and _concentric_spheres(g1, f1, g2, f2):
                continue  # a query the adapter never makes: it would not return
            prepared.append((fcl.CollisionObject(g1, _transform(f1)), fcl.CollisionObject(g2, _transform(f2))))
        request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=self.signed)
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            for o1, o2 in prepared:
                fcl.distance(o1, o2, request, fcl.DistanceResult())
            best = min(best, time.perf_counter() - t0)
        return best / max(len(prepared), 1)

    def _distance(self, A: Shape, B: Shape) -> Outcome:
        ga, fa = _primitive(A, zero_length_as_sphere=self.signed)
        gb, fb = _primitive(B, zero_length_as_sphere=self.signed)
        if self.signed and _concentric_spheres(ga, fa, gb, fb):
            gap = float(np.linalg.norm(np.asarray(fb.translation) - np.asarray(fa.translation)))
            return NoSignedDistance(
                f"FCL's signed sphere-sphere query (GJK/EPA) does not terminate for nearly concentric "
                f"spheres (centres {gap:.3g} m apart); not called", "solver_failure", None, self.name)
        d, result, _, _ = _query(ga, fa, gb, fb, self.signed)
        if not self.signed and d < 0 and not (isinstance(ga, fcl.Capsule) and isinstance(gb, fcl.Capsule)):
            return NoSignedDistance(
                f"python-fcl with enable_signed_distance=False returned {d!r} for penetrating "
                f"{A.kind}-{B.kind}: an implementation-defined value; only capsule-capsule is analytic "
                "and signed on this path (use backend 'fcl')", "unsigned_sentinel", d, self.name)
        pa, pb = result.nearest_points
        return self._finish(A, B, d, pa, pb)


@functools.lru_cache(maxsize=SETTINGS.cache_size)
def _bvh(mesh: LocalMesh):
    model = fcl.BVHModel()
    model.beginModel(len(mesh.faces), len(mesh.vertices))
    model.addSubModel(np.array(mesh.vertices), np.array(mesh.faces))
    model.endModel()
    return model


@functools.lru_cache(maxsize=SETTINGS.cache_size)
def _convex(mesh: LocalMesh):
    faces = np.column_stack([np.full(len(mesh.faces), 3), mesh.faces]).ravel()
    return fcl.Convex(np.array(mesh.vertices), len(mesh.faces), faces.tolist())


class FCLMeshBackend(TessellatedMixin, _FCLBase):
    """FCL on tessellations: ``fcl-mesh`` (BVHModel, OBBRSS) or ``fcl-hull`` (Convex).

    Both shapes are tessellated (:func:`.tessellation.tessellate`) at ``level``; the models are
    built once per size and level and posed per query.

    Parameters
    ----------
    level : str
        Tessellation level, one of :data:`.tessellation.LEVEL_ORDER`.
    hull : bool
        False for the BVH triangle mesh, True for the convex hull (``fcl.Convex``, GJK/EPA).
    """

    def __init__(self, level: str = DEFAULT_LEVEL, hull: bool = False, **options):
        self.hull = bool(hull)
        self.family = f"fcl-{'hull' if self.hull else 'mesh'}"
        super().__init__(level, **options)

    @property
    def info(self) -> dict:
        return {**self.tessellation_info(), "geometry": "fcl.Convex" if self.hull else "fcl.BVHModel (OBBRSS)", "enable_signed_distance": True}

    def _distance(self, A: Shape, B: Shape) -> Outcome:
        ta, tb = self.tessellations(A, B)
        build = _convex if self.hull else _bvh
        d, result, o1, o2 = _query(build(ta.mesh), ta.frame, build(tb.mesh), tb.frame, signed=True)
        if not self.hull:
            marker = bvh_marker(d, ta, tb, SETTINGS.contact_distance,
                                lambda: fcl.collide(o1, o2, fcl.CollisionRequest(), fcl.CollisionResult()) > 0,
                                "FCL", self.name, penetration_note="0 on penetration, fcl #221 / #491")
            if marker is not None:
                return marker
        pa, pb = result.nearest_points
        return self._finish(A, B, d, pa, pb)
