"""MuJoCo adapters (optional extra ``scabench[mujoco]``): ``mujoco`` and ``mujoco-hull``.

Both query ``mj_geomDistance``, whose ``fromto`` segment (point on geom1, point on geom2) is the
suite's convention; each geom sits on its own mocap body, posed through ``mj_kinematics``.

- ``mujoco``: sphere, capsule and ellipsoid geoms, one model per pair of geom types, sizes written
  per query; no elliptical capsule geom (:class:`~.base.Unsupported`, see ``mujoco-hull``).
- ``mujoco-hull@<level>``: both shapes as mesh geoms of a :mod:`.tessellation`, collided through
  their convex hulls; one compiled model per pair of meshes (cached).

``mj_geomDistance`` returns ``distmax`` beyond its range: ``distmax`` is set from the bounding balls
so that every pair is in range, and a returned ``distmax`` is :class:`~.base.NoSignedDistance`
(``out_of_range``). Details: docs/peers.md#mujoco
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import mujoco  # noqa: E402  (the registry imports this module only when mujoco is installed)
import numpy as np

from reference_impl.shapes import Shape
from scabench.backends._geometry import Frame, bounding_reach, local_frame, primitive_kind
from scabench.backends.base import BackendBase, NoSignedDistance, Outcome
from scabench.backends.tessellation import LocalMesh, TessellatedMixin

__all__ = ["MujocoSettings", "SETTINGS", "MujocoPrimitiveBackend", "MujocoMeshBackend", "library_version"]

NO_ELLIPTICAL_CAPSULE = "no elliptical capsule geom in MuJoCo; see mujoco-hull"

#: Model options a backend accepts (None keeps MuJoCo's default).
MODEL_OPTIONS = ("ccd_tolerance", "ccd_iterations")


@dataclass(frozen=True)
class MujocoSettings:
    """Settings of the MuJoCo adapters.

    Attributes
    ----------
    distmax_factor, distmax_margin : float
        ``distmax = distmax_factor * (|c_A - c_B| + R_A + R_B) + distmax_margin`` (metres), safely
        beyond any possible distance of the pair.
    cache_size : int
        Compiled mesh-pair models kept (LRU; read once at import).
    """

    distmax_factor: float = 2.0
    distmax_margin: float = 1.0
    cache_size: int = 64


SETTINGS = MujocoSettings()


def library_version() -> str:
    """``"mujoco <version>"``."""
    return f"mujoco {mujoco.__version__}"


def _quat(rotation: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rotation, dtype=np.float64).ravel())
    return q


_GEOM = {"sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
         "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID}


def _size(kind: str, frame: Frame) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo ``geom_size`` and the local ``geom_aabb`` half-extents of a primitive."""
    a, b, c = frame.semi_axes
    h = frame.half_length
    if kind == "sphere":
        return np.array([a, 0.0, 0.0]), np.array([a, a, a])
    if kind == "capsule":
        return np.array([a, h, 0.0]), np.array([a, a, a + h])
    return np.array([a, b, c]), np.array([a, b, c])


@functools.lru_cache(maxsize=16)
def _primitive_model(kind_a: str, kind_b: str):
    spec = mujoco.MjSpec()
    for kind in (kind_a, kind_b):
        body = spec.worldbody.add_body()
        body.mocap = True
        geom = body.add_geom()
        geom.type = _GEOM[kind]
        geom.size = [0.1, 0.1, 0.1]  # overwritten per query
    model = spec.compile()
    return model, mujoco.MjData(model)


@functools.lru_cache(maxsize=SETTINGS.cache_size)
def _mesh_model(mesh_a: LocalMesh, mesh_b: LocalMesh):
    spec = mujoco.MjSpec()
    for i, mesh in enumerate((mesh_a, mesh_b)):
        m = spec.add_mesh()
        m.name = f"mesh{i}"
        m.uservert = np.asarray(mesh.vertices, dtype=np.float64).ravel().tolist()
        m.userface = np.asarray(mesh.faces, dtype=np.int64).ravel().tolist()
        body = spec.worldbody.add_body()
        body.mocap = True
        geom = body.add_geom()
        geom.type = mujoco.mjtGeom.mjGEOM_MESH
        geom.meshname = f"mesh{i}"
    model = spec.compile()
    return model, mujoco.MjData(model)


def _check_options(options: dict) -> dict:
    unknown = sorted(set(options) - set(MODEL_OPTIONS))
    if unknown:
        raise ValueError(f"unknown option(s) for a MuJoCo backend: {unknown}; accepted: {MODEL_OPTIONS}")
    out = {k: v for k, v in options.items() if v is not None}
    if "ccd_tolerance" in out and not (math.isfinite(out["ccd_tolerance"]) and out["ccd_tolerance"] > 0):
        raise ValueError(f"ccd_tolerance: must be a finite number > 0, got {out['ccd_tolerance']!r}")
    if "ccd_iterations" in out and not (isinstance(out["ccd_iterations"], int) and out["ccd_iterations"] > 0):
        raise ValueError(f"ccd_iterations: must be an integer > 0, got {out['ccd_iterations']!r}")
    return out


def _distmax(A: Shape, B: Shape) -> float:
    """The query range: beyond the bounding balls' gap, so that no answer is cut off."""
    return SETTINGS.distmax_factor * bounding_reach(A, B) + SETTINGS.distmax_margin


class _MujocoBase(BackendBase):
    def __init__(self, **options):
        self.options = _check_options(options)
        self.version = library_version()

    def _pose(self, model, data, fa: Frame, fb: Frame) -> None:
        # models are shared between backends: set every option, this adapter's or MuJoCo's default
        defaults = mujoco.MjOption()
        for key in MODEL_OPTIONS:
            setattr(model.opt, key, self.options.get(key, getattr(defaults, key)))
        for i, f in enumerate((fa, fb)):
            data.mocap_pos[i] = f.translation
            data.mocap_quat[i] = _quat(f.rotation)
        mujoco.mj_kinematics(model, data)

    def _run(self, A: Shape, B: Shape, model, data, fa: Frame, fb: Frame) -> Outcome:
        self._pose(model, data, fa, fb)
        distmax = _distmax(A, B)
        fromto = np.zeros(6)
        d = float(mujoco.mj_geomDistance(model, data, 0, 1, distmax, fromto))
        if d >= distmax:
            return NoSignedDistance(f"mj_geomDistance returned distmax={distmax:g}: pair beyond its range",
                                    "out_of_range", d, self.name)
        return self._finish(A, B, d, fromto[:3], fromto[3:])

    def _options_info(self) -> dict:
        defaults = mujoco.MjOption()
        return {k: self.options.get(k, getattr(defaults, k)) for k in MODEL_OPTIONS}


class MujocoPrimitiveBackend(_MujocoBase):
    """MuJoCo sphere / capsule / ellipsoid geoms.

    Parameters
    ----------
    **options
        ``ccd_tolerance``, ``ccd_iterations`` (``model.opt``); unset ones keep MuJoCo's defaults.
    """

    name = "mujoco"
    unsupported_kinds = {"elliptical_capsule": NO_ELLIPTICAL_CAPSULE}

    @property
    def info(self) -> dict:
        return {"opt": self._options_info()}

    def time_library_call(self, pairs, repeats: int = 1) -> float:
        # one shared model per pair type: each pair is sized and posed before its timed call
        fromto = np.zeros(6)
        best = float("inf")
        for _ in range(repeats):
            total = 0.0
            for A, B in pairs:
                model, data, fa, fb = self._sized(A, B)
                self._pose(model, data, fa, fb)
                distmax = _distmax(A, B)
                t0 = time.perf_counter()
                mujoco.mj_geomDistance(model, data, 0, 1, distmax, fromto)
                total += time.perf_counter() - t0
            best = min(best, total)
        return best / max(len(pairs), 1)

    def _sized(self, A: Shape, B: Shape):
        """The shared two-geom model of the pair's kinds, with A's and B's sizes; and their frames."""
        fa, fb = local_frame(A), local_frame(B)
        ka, kb = primitive_kind(A, fa), primitive_kind(B, fb)
        model, data = _primitive_model(ka, kb)
        for i, (kind, f) in enumerate(((ka, fa), (kb, fb))):
            size, half = _size(kind, f)
            model.geom_size[i] = size
            model.geom_aabb[i] = np.concatenate([np.zeros(3), half])
            model.geom_rbound[i] = float(f.semi_axes.max() + f.half_length)
        return model, data, fa, fb

    def _distance(self, A: Shape, B: Shape) -> Outcome:
        model, data, fa, fb = self._sized(A, B)
        return self._run(A, B, model, data, fa, fb)


class MujocoMeshBackend(TessellatedMixin, _MujocoBase):
    """MuJoCo mesh geoms (collided as convex hulls) of a tessellation: ``mujoco-hull@<level>``.

    Parameters
    ----------
    level : str
        Tessellation level, one of :data:`.tessellation.LEVEL_ORDER`.
    **options
        As for :class:`MujocoPrimitiveBackend`.
    """

    family = "mujoco-hull"

    @property
    def info(self) -> dict:
        return {**self.tessellation_info(), "geometry": "mesh geom (convex hull)", "opt": self._options_info()}

    def _distance(self, A: Shape, B: Shape) -> Outcome:
        ta, tb = self.tessellations(A, B)
        model, data = _mesh_model(ta.mesh, tb.mesh)
        return self._run(A, B, model, data, ta.frame, tb.frame)
