"""coal adapters: ``coal`` (primitives), ``coal-mesh`` (BVHModelOBBRSS) and ``coal-hull`` (Convex).

Shapes map as for FCL (:mod:`.fcl_backend`); coal has no elliptical capsule primitive
(:class:`~.base.Unsupported`; ``coal-mesh`` / ``coal-hull`` use a :mod:`.tessellation`). Options
are ``coal.DistanceRequest`` attributes (:data:`REQUEST_OPTIONS`). What a caller must know:

- coal's witness points and normal follow the suite's convention and are used as they are
  (BVH-BVH queries return a zero normal; it then comes from the witness points).
- EPA failures (``-DBL_MAX``, seen with ``epa_tolerance <= 1e-8``) are
  :class:`~.base.NoSignedDistance` (``solver_failure``); BVH-BVH penetration and containment are
  ``bvh_penetration`` and ``contained``.

Details (shape mapping, conventions, the coal 3.0 quirks handled here): docs/peers.md#coal
"""

from __future__ import annotations

import functools
import math
import sys
from dataclasses import dataclass

import coal  # noqa: E402  (the registry imports this module only when coal is installed)
import numpy as np

from reference_impl.shapes import Shape
from scabench.backends._geometry import Frame, primitive_size
from scabench.backends.base import BackendBase, NoSignedDistance, Outcome
from scabench.backends.tessellation import DEFAULT_LEVEL, LocalMesh, TessellatedMixin, bvh_marker

__all__ = ["CoalSettings", "SETTINGS", "CoalPrimitiveBackend", "CoalMeshBackend", "library_version",
           "REQUEST_OPTIONS"]

NO_ELLIPTICAL_CAPSULE = "no elliptical capsule primitive in coal; see coal-mesh / coal-hull"

#: ``coal.DistanceRequest`` attributes a backend accepts as options (None keeps coal's default).
REQUEST_OPTIONS = ("gjk_tolerance", "epa_tolerance", "gjk_max_iterations", "epa_max_iterations",
                   "gjk_variant", "gjk_convergence_criterion", "gjk_initial_guess")


@dataclass(frozen=True)
class CoalSettings:
    """Settings of the coal adapters.

    Attributes
    ----------
    degenerate_capsule_length : float
        A capsule segment at most this long (metres) becomes a sphere.
    contact_distance : float
        A BVH-BVH distance at or below this (metres) triggers the collision check.
    epa_failure_fraction : float
        A distance at or below ``-epa_failure_fraction * DBL_MAX`` is EPA's failure value.
    cache_size : int
        BVH / Convex models kept (LRU, keyed by tessellation; read once at import).
    """

    degenerate_capsule_length: float = 0.0
    contact_distance: float = 0.0
    epa_failure_fraction: float = 0.5
    cache_size: int = 128


SETTINGS = CoalSettings()


def library_version() -> str:
    """``"coal <version>"``."""
    return f"coal {coal.__version__}"


def _transform(frame: Frame) -> coal.Transform3s:
    return coal.Transform3s(np.array(frame.rotation), np.array(frame.translation))


_PRIMITIVES = {"sphere": coal.Sphere, "capsule": coal.Capsule, "ellipsoid": coal.Ellipsoid}


def _primitive(shape: Shape):
    kind, size, frame = primitive_size(shape, "coal", SETTINGS.degenerate_capsule_length)
    return _PRIMITIVES[kind](*size), frame


def _check_options(options: dict) -> dict:
    unknown = sorted(set(options) - set(REQUEST_OPTIONS))
    if unknown:
        raise ValueError(f"unknown option(s) for a coal backend: {unknown}; accepted: {REQUEST_OPTIONS}")
    out = {}
    for key, value in options.items():
        if value is None:
            continue
        if key in ("gjk_tolerance", "epa_tolerance"):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{key}: must be a finite number > 0, got {value!r}")
            value = float(value)
        elif key in ("gjk_max_iterations", "epa_max_iterations"):
            if not (isinstance(value, int) and value > 0):
                raise ValueError(f"{key}: must be an integer > 0, got {value!r}")
        elif key == "gjk_variant" and isinstance(value, str):
            value = getattr(coal.GJKVariant, value)
        out[key] = value
    return out


class _CoalBase(BackendBase):
    def __init__(self, **options):
        self.options = _check_options(options)
        self.version = library_version()

    def _request(self) -> coal.DistanceRequest:
        request = coal.DistanceRequest()
        for key, value in self.options.items():
            setattr(request, key, value)
        return request

    def _query(self, g1, f1: Frame, g2, f2: Frame):
        """One coal distance query with a fresh request and result (never reuse a DistanceResult)."""
        result = coal.DistanceResult()
        coal.distance(g1, _transform(f1), g2, _transform(f2), self._request(), result)
        return float(result.min_distance), result

    def _epa_failure(self, d: float) -> NoSignedDistance | None:
        if d <= -SETTINGS.epa_failure_fraction * sys.float_info.max:
            tol = self.options.get("epa_tolerance", coal.DistanceRequest().epa_tolerance)
            return NoSignedDistance(
                f"coal EPA failed and returned {d:.4g} (-DBL_MAX) with epa_tolerance={tol:g}; a known "
                "failure for penetrating pairs when epa_tolerance <= 1e-8", "solver_failure", d, self.name)
        return None

    def _request_info(self) -> dict:
        request = self._request()
        return {key: (str(getattr(request, key)) if key in ("gjk_variant", "gjk_convergence_criterion",
                                                            "gjk_initial_guess") else getattr(request, key))
                for key in REQUEST_OPTIONS}


class CoalPrimitiveBackend(_CoalBase):
    """coal primitives (sphere, capsule, ellipsoid).

    Parameters
    ----------
    **options
        ``coal.DistanceRequest`` attributes from :data:`REQUEST_OPTIONS` (e.g. ``epa_tolerance``);
        unset ones keep coal's defaults.
    """

    name = "coal"
    unsupported_kinds = {"elliptical_capsule": NO_ELLIPTICAL_CAPSULE}

    @property
    def info(self) -> dict:
        return {"request": self._request_info()}

    def time_library_call(self, pairs, repeats: int = 1) -> float:
        return time_raw_distance(pairs, repeats)

    def _distance(self, A: Shape, B: Shape) -> Outcome:
        ga, fa = _primitive(A)
        gb, fb = _primitive(B)
        d, result = self._query(ga, fa, gb, fb)
        failure = self._epa_failure(d)
        if failure is not None:
            return failure
        return self._finish(A, B, d, result.getNearestPoint1(), result.getNearestPoint2(), result.normal)


@functools.lru_cache(maxsize=SETTINGS.cache_size)
def _bvh(mesh: LocalMesh):
    model = coal.BVHModelOBBRSS()
    model.beginModel(len(mesh.faces), len(mesh.vertices))
    model.addVertices(np.array(mesh.vertices))
    model.addTriangles(np.array(mesh.faces, dtype=np.int64))
    model.endModel()
    return model


@functools.lru_cache(maxsize=SETTINGS.cache_size)
def _convex(mesh: LocalMesh):
    points = coal.StdVec_Vec3s()
    points.extend(list(np.array(mesh.vertices)))
    triangles = coal.StdVec_Triangle()
    triangles.extend([coal.Triangle(int(i), int(j), int(k)) for i, j, k in mesh.faces])
    return coal.Convex(points, triangles)


class CoalMeshBackend(TessellatedMixin, _CoalBase):
    """coal on tessellations: ``coal-mesh`` (BVHModelOBBRSS) or ``coal-hull`` (Convex, GJK/EPA).

    Parameters
    ----------
    level : str
        Tessellation level, one of :data:`.tessellation.LEVEL_ORDER`.
    hull : bool
        False for the BVH triangle mesh, True for ``coal.Convex``.
    **options
        ``coal.DistanceRequest`` attributes, as for :class:`CoalPrimitiveBackend`.
    """

    def __init__(self, level: str = DEFAULT_LEVEL, hull: bool = False, **options):
        self.hull = bool(hull)
        self.family = f"coal-{'hull' if self.hull else 'mesh'}"
        super().__init__(level, **options)

    @property
    def info(self) -> dict:
        return {**self.tessellation_info(), "geometry": "coal.Convex" if self.hull else "coal.BVHModelOBBRSS", "request": self._request_info()}

    def _distance(self, A: Shape, B: Shape) -> Outcome:
        ta, tb = self.tessellations(A, B)
        build = _convex if self.hull else _bvh
        ga, gb = build(ta.mesh), build(tb.mesh)
        d, result = self._query(ga, ta.frame, gb, tb.frame)
        failure = self._epa_failure(d)
        if failure is not None:
            return failure
        if not self.hull:
            marker = bvh_marker(d, ta, tb, SETTINGS.contact_distance,
                                lambda: coal.collide(ga, _transform(ta.frame), gb, _transform(tb.frame),
                                                     coal.CollisionRequest(), coal.CollisionResult()) > 0,
                                "coal", self.name)
            if marker is not None:
                return marker
        normal = None if not self.hull else result.normal
        return self._finish(A, B, d, result.getNearestPoint1(), result.getNearestPoint2(), normal)


def time_raw_distance(pairs, repeats: int = 1) -> float:
    """Seconds per raw ``coal.distance`` call on ``pairs`` of primitives, best of ``repeats`` passes (the
    peer figure of the performance summary: geometry and transforms built beforehand, a fresh result
    per call).

    Parameters
    ----------
    pairs : list of (Shape, Shape)
        Single shapes that coal has primitives for.
    """
    import time

    prepared = []
    for A, B in pairs:
        ga, fa = _primitive(A)
        gb, fb = _primitive(B)
        prepared.append((ga, _transform(fa), gb, _transform(fb)))
    request = coal.DistanceRequest()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for ga, ta, gb, tb in prepared:
            coal.distance(ga, ta, gb, tb, request, coal.DistanceResult())
        best = min(best, time.perf_counter() - t0)
    return best / max(len(prepared), 1)
