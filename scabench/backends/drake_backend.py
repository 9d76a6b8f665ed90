"""Drake adapters (optional extra ``scabench[drake]``): ``drake`` and ``drake-hull``.

Each query is ``QueryObject.ComputeSignedDistancePairClosestPoints(id_A, id_B)`` on a
``SceneGraph`` holding the two shapes, each on its own dynamic frame with proximity properties.
Drake reports ``distance`` (negative on penetration), the witness points ``p_ACa`` / ``p_BCb`` in
the frames of A / B, and ``nhat_BA_W``, the unit normal pointing out of B towards A; the adapter
returns the world witnesses ``X_WA p_ACa`` / ``X_WB p_BCb`` and the normal ``-nhat_BA_W`` (from A
towards B). Drake's own statement of the convention: ``p_WCa - p_WCb = distance * nhat_BA_W``.

- ``drake``: ``Sphere(r)``, ``Capsule(r, length)`` (axis along local z, ``length = |b - a|`` the
  cylinder's length), ``Ellipsoid(a, b, c)``; a zero-length capsule is a sphere. No elliptical
  capsule shape: :class:`~.base.Unsupported`, see ``drake-hull``.
- ``drake-hull@<level>``: both shapes as ``Convex`` shapes built from the vertices of a
  :mod:`.tessellation` (Drake takes their convex hull).

Drake throws for shape pairs its signed-distance query does not support (the set depends on the
version and scalar type). Such a refusal is returned as :class:`~.base.Unsupported` carrying
Drake's message, and listed in ``info["refused"]``; it is never a number.

Cost: one ``SceneGraph`` and context per pair of Drake shape types (built once per process), so
that a query only changes what differs from the previous one - ``ChangeShape`` (about 1 ms per
shape, measured with Drake 1.51) when a size changes, then the frame poses (``FixValue`` of a
``FramePoseVector``) and the query (microseconds).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np
import pydrake
from pydrake.geometry import (  # noqa: E402  (the registry imports this module only when drake is installed)
    Capsule,
    Convex,
    Ellipsoid,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    ProximityProperties,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix

from reference_impl.shapes import Shape
from scabench.backends._geometry import Frame, primitive_size
from scabench.backends.base import (
    BackendBase,
    Outcome,
    Unsupported,
    distribution_version,
    reject_options,
    seconds_per_call,
)
from scabench.backends.tessellation import LocalMesh, TessellatedMixin

__all__ = ["DrakePrimitiveBackend", "DrakeHullBackend", "library_version", "refused_pairs", "time_raw_distance"]

NO_ELLIPTICAL_CAPSULE = "no elliptical capsule shape in Drake; see drake-hull"

#: Drake's refusals seen in this process: (drake shape type A, type B) -> Drake's message.
_REFUSED: dict[tuple[str, str], str] = {}


def library_version() -> str:
    """``"drake <version>"``."""
    return distribution_version("drake", lambda: getattr(pydrake, "__version__", "unknown"))


def refused_pairs() -> dict[str, str]:
    """The shape-type pairs Drake refused in this process, ``"typeA-typeB" -> message``."""
    return {f"{a}-{b}": msg for (a, b), msg in sorted(_REFUSED.items())}


@dataclass(frozen=True)
class _Geometry:
    """A Drake shape to build and the pose of its frame."""

    kind: str  # Drake shape type: sphere, capsule, ellipsoid, convex
    key: tuple  # identifies the size (and mesh) of the shape
    frame: Frame
    mesh: LocalMesh | None = field(default=None, compare=False)  # the tessellation of a convex shape


def _primitive(shape: Shape) -> _Geometry:
    return _Geometry(*primitive_size(shape, "Drake"))


def _hull(mesh: LocalMesh, frame: Frame) -> _Geometry:
    return _Geometry("convex", mesh.key, frame, mesh)


def _build(geom: _Geometry):
    if geom.kind == "sphere":
        return Sphere(geom.key[0])
    if geom.kind == "capsule":
        return Capsule(geom.key[0], geom.key[1])
    if geom.kind == "ellipsoid":
        return Ellipsoid(*geom.key)
    return Convex(np.ascontiguousarray(np.asarray(geom.mesh.vertices, dtype=np.float64).T), "scabench-tessellation")


def _transform(frame: Frame) -> RigidTransform:
    return RigidTransform(RotationMatrix(np.asarray(frame.rotation, dtype=np.float64)),
                          np.asarray(frame.translation, dtype=np.float64))


class _Scene:
    """A SceneGraph with two geometries (one per dynamic frame) and its context."""

    def __init__(self, geoms: tuple[_Geometry, _Geometry]):
        self.graph = SceneGraph()
        self.source = self.graph.RegisterSource("scabench")
        self.frames = [self.graph.RegisterFrame(self.source, GeometryFrame(f"frame{i}")) for i in range(2)]
        self.ids = []
        for i, (frame, geom) in enumerate(zip(self.frames, geoms, strict=True)):
            instance = GeometryInstance(RigidTransform(), _build(geom), f"shape{i}")
            instance.set_proximity_properties(ProximityProperties())
            self.ids.append(self.graph.RegisterGeometry(self.source, frame, instance))
        self.keys = [g.key for g in geoms]
        self.context = self.graph.CreateDefaultContext()
        self.pose_port = self.graph.get_source_pose_port(self.source)
        self.query_port = self.graph.get_query_output_port()

    def prepare(self, geoms: tuple[_Geometry, _Geometry]):
        """Set both shapes and poses; return the QueryObject."""
        for i, geom in enumerate(geoms):
            if self.keys[i] != geom.key:
                self.graph.ChangeShape(self.context, self.source, self.ids[i], _build(geom))
                self.keys[i] = geom.key
        poses = FramePoseVector()
        for frame_id, geom in zip(self.frames, geoms, strict=True):
            poses.set_value(frame_id, _transform(geom.frame))
        self.pose_port.FixValue(self.context, poses)
        return self.query_port.Eval(self.context)


_SCENES: dict[tuple, _Scene] = {}


def _scene(geoms: tuple[_Geometry, _Geometry]) -> _Scene:
    key = (os.getpid(), geoms[0].kind, geoms[1].kind)
    if key not in _SCENES:
        _SCENES[key] = _Scene(geoms)
    return _SCENES[key]


class _DrakeBase(BackendBase):
    def __init__(self, **options):
        reject_options(options, "Drake")
        self.version = library_version()

    def _run(self, A: Shape, B: Shape, ga: _Geometry, gb: _Geometry) -> Outcome:
        pair = (ga.kind, gb.kind)
        if pair in _REFUSED:
            return Unsupported(f"Drake refuses {pair[0]}-{pair[1]}: {_REFUSED[pair]}", self.name)
        scene = _scene((ga, gb))
        query = scene.prepare((ga, gb))
        try:
            result = query.ComputeSignedDistancePairClosestPoints(scene.ids[0], scene.ids[1])
        except RuntimeError as exc:  # Drake throws for a shape pair it does not support
            message = " ".join(str(exc).split())
            _REFUSED[pair] = message
            return Unsupported(f"Drake refuses {pair[0]}-{pair[1]}: {message}", self.name)
        pa = ga.frame.to_world(np.asarray(result.p_ACa, dtype=np.float64).reshape(1, 3))[0]
        pb = gb.frame.to_world(np.asarray(result.p_BCb, dtype=np.float64).reshape(1, 3))[0]
        normal = -np.asarray(result.nhat_BA_W, dtype=np.float64)
        return self._finish(A, B, float(result.distance), pa, pb, normal)

    def _info(self) -> dict:
        return {"query": "QueryObject.ComputeSignedDistancePairClosestPoints", "refused": refused_pairs()}


class DrakePrimitiveBackend(_DrakeBase):
    """Drake Sphere / Capsule / Ellipsoid shapes."""

    name = "drake"
    unsupported_kinds = {"elliptical_capsule": NO_ELLIPTICAL_CAPSULE}

    def time_library_call(self, pairs, repeats: int = 1) -> float:
        return min(time_raw_distance(pairs) for _ in range(repeats))

    @property
    def info(self) -> dict:
        return {**self._info(), "capsule": "Capsule(radius, length), local z, length = |b - a|"}

    def _distance(self, A: Shape, B: Shape) -> Outcome:
        return self._run(A, B, _primitive(A), _primitive(B))


class DrakeHullBackend(TessellatedMixin, _DrakeBase):
    """Drake ``Convex`` shapes of a tessellation: ``drake-hull@<level>``.

    Parameters
    ----------
    level : str
        Tessellation level, one of :data:`.tessellation.LEVEL_ORDER`.
    """

    family = "drake-hull"

    @property
    def info(self) -> dict:
        return {**self.tessellation_info(), **self._info(), "geometry": "Convex (hull of the tessellation's vertices)"}

    def _distance(self, A: Shape, B: Shape) -> Outcome:
        ta, tb = self.tessellations(A, B)
        return self._run(A, B, _hull(ta.mesh, ta.frame), _hull(tb.mesh, tb.frame))


def time_raw_distance(pairs, repeats: int = 1) -> float:
    """Seconds per Drake signed-distance query on ``pairs`` of primitives (the peer figure of the
    performance summary): shapes changed and poses fixed beforehand; the timed call is the query
    port's ``Eval`` (which updates the poses) and ``ComputeSignedDistancePairClosestPoints``.

    Parameters
    ----------
    pairs : list of (Shape, Shape)
        Single shapes that Drake has primitives for.
    repeats : int
        Timed calls per pair (only the first updates the poses).
    """
    def queries():
        for A, B in pairs:
            geoms = (_primitive(A), _primitive(B))
            scene = _scene(geoms)
            scene.prepare(geoms)  # shapes and fixed poses; the poses reach the engine at the first query
            yield lambda scene=scene: scene.query_port.Eval(scene.context).ComputeSignedDistancePairClosestPoints(
                scene.ids[0], scene.ids[1])

    return seconds_per_call(queries(), repeats)
