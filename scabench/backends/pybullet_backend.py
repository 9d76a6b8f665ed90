"""pybullet adapters (optional extra ``scabench[pybullet]``): ``pybullet`` and ``pybullet-hull``.

Every query runs ``p.getClosestPoints(bodyA, bodyB, distance)`` in a ``DIRECT`` client (no GUI,
no server process) between two static multibodies (``baseMass = 0``) posed with
``resetBasePositionAndOrientation``. ``distance`` is the largest separation reported; it is set
from the bounding balls so that every pair is in range, and pybullet then reports penetration as
a negative ``contactDistance``. An empty answer (pair beyond ``distance``) is
:class:`~.base.NoSignedDistance` (``out_of_range``).

Conventions (checked in ``tests/backends/test_backend_pybullet.py``): ``positionOnA`` /
``positionOnB`` are world points on A / B; ``contactNormalOnB`` points from B towards A, so the
suite's normal (from A towards B) is its negation; ``positionOnB - positionOnA =
contactDistance * normal``. Quaternions are ``(x, y, z, w)``.

- ``pybullet``: ``GEOM_SPHERE(radius)`` and ``GEOM_CAPSULE(radius, height)``, whose axis is the
  local z axis and whose ``height`` is the full segment length ``|b - a|`` (the distance between
  the two cap centres, not the overall length); a zero-length capsule is a sphere. Bullet has no
  ellipsoid (nor elliptical capsule) collision primitive: :class:`~.base.Unsupported`, see
  ``pybullet-hull``.
- ``pybullet-hull@<level>``: both shapes as ``GEOM_MESH`` shapes from the vertices of a
  :mod:`.tessellation`, which pybullet turns into a ``btConvexHullShape`` (its convex hull).
  Bullet collides convex shapes with a *collision margin* (pybullet's default for a mesh is
  1 mm, ``getDynamicsInfo(...)[-1]``); the adapter keeps the library's default, so the margin is
  part of what is measured (recorded in ``info``); the witness points lie on the inflated hulls, so
  the plausibility check allows them that much beyond the shapes. Sphere and capsule primitives carry their whole
  radius as margin, so the margin is exact for them.

Collision shapes and bodies are created once per size and level and cached (the client's world
is reset when the cache is full). The client belongs to the process that connected it: a forked worker connects
its own.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import os
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from reference_impl.shapes import Shape
from scabench.backends._geometry import Frame, bounding_reach, primitive_size
from scabench.backends.base import (
    OUTPUT_CHECKS,
    BackendBase,
    NoSignedDistance,
    Outcome,
    distribution_version,
    finish_result,
    reject_options,
    seconds_per_call,
)
from scabench.backends.tessellation import LocalMesh, TessellatedMixin


@contextlib.contextmanager
def _quiet_stderr():
    """Silence file descriptor 2 (pybullet's C module prints its build time there on import)."""
    try:
        saved = os.dup(2)
    except OSError:  # no stderr to protect
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


with _quiet_stderr():
    import pybullet  # noqa: E402  (the registry imports this module only when pybullet is installed)

__all__ = ["PybulletSettings", "SETTINGS", "PybulletPrimitiveBackend", "PybulletHullBackend", "library_version",
           "time_raw_distance"]

NO_ELLIPSOID = "no ellipsoid collision primitive in pybullet (Bullet); see pybullet-hull"
NO_ELLIPTICAL_CAPSULE = "no elliptical capsule primitive in pybullet (Bullet); see pybullet-hull"
PRIMITIVE_KINDS = frozenset({"sphere", "capsule"})


@dataclass(frozen=True)
class PybulletSettings:
    """Settings of the pybullet adapters.

    Attributes
    ----------
    query_factor, query_margin : float
        ``distance = query_factor * (|c_A - c_B| + R_A + R_B) + query_margin`` (metres), the
        ``getClosestPoints`` range: beyond any possible distance of the pair.
    cache_size : int
        Bodies kept per client; when full, the client's world is reset and the cache starts afresh.
    """

    query_factor: float = 2.0
    query_margin: float = 1.0
    cache_size: int = 256


SETTINGS = PybulletSettings()


def library_version() -> str:
    """``"pybullet <version>"`` (the distribution's version; the module has no ``__version__``)."""
    return distribution_version("pybullet", lambda: f"API {pybullet.getAPIVersion()}")


def _quaternion(rotation: np.ndarray) -> list[float]:
    """Unit quaternion ``(x, y, z, w)`` of a rotation matrix (Shepperd's method)."""
    m = np.asarray(rotation, dtype=np.float64)
    t = m[0, 0] + m[1, 1] + m[2, 2]
    if t > 0.0:
        s = 2.0 * math.sqrt(t + 1.0)
        q = (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = ((m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s)
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return [x / n, y / n, z / n, w / n]


class _Client:
    """One ``DIRECT`` connection of this process and its cached bodies."""

    def __init__(self):
        self.pid = os.getpid()
        self.id = pybullet.connect(pybullet.DIRECT)
        if self.id < 0:  # pragma: no cover - DIRECT never fails short of a broken install
            raise RuntimeError("pybullet.connect(DIRECT) failed")
        self.bodies: OrderedDict = OrderedDict()

    def body(self, slot: int, key: tuple, make_shape) -> int:
        """The body for ``(slot, key)``, created with ``make_shape(client_id)`` if not cached."""
        k = (slot, key)
        if k in self.bodies:
            self.bodies.move_to_end(k)
            return self.bodies[k][0]
        if len(self.bodies) >= SETTINGS.cache_size:
            # removeBody / removeCollisionShape of single bodies fail in pybullet 3.2.7 once shapes are
            # shared ("Remove body failed", "Don't remove collision shape: it is used"): start afresh
            pybullet.resetSimulation(physicsClientId=self.id)
            self.bodies.clear()
        shape = make_shape(self.id)
        body = pybullet.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=shape, physicsClientId=self.id)
        self.bodies[k] = (body, shape)
        return body

    def pose(self, body: int, frame: Frame) -> None:
        pybullet.resetBasePositionAndOrientation(body, np.asarray(frame.translation, dtype=np.float64).tolist(),
                                                 _quaternion(frame.rotation), physicsClientId=self.id)


_CLIENT: _Client | None = None


def _client() -> _Client:
    """This process's client (a forked worker does not share its parent's)."""
    global _CLIENT
    if _CLIENT is None or _CLIENT.pid != os.getpid():
        _CLIENT = _Client()
    return _CLIENT


def _primitive_key(shape: Shape) -> tuple[tuple, Frame]:
    kind, size, frame = primitive_size(shape, "pybullet")
    return (kind, *size), frame


def _make_primitive(key: tuple):
    def make(client: int) -> int:
        if key[0] == "sphere":
            return pybullet.createCollisionShape(pybullet.GEOM_SPHERE, radius=key[1], physicsClientId=client)
        return pybullet.createCollisionShape(pybullet.GEOM_CAPSULE, radius=key[1], height=key[2],
                                             physicsClientId=client)
    return make


def _make_hull(mesh: LocalMesh):
    def make(client: int) -> int:
        return pybullet.createCollisionShape(pybullet.GEOM_MESH, vertices=np.asarray(mesh.vertices).tolist(),
                                             physicsClientId=client)
    return make


def _query_distance(A: Shape, B: Shape) -> float:
    return SETTINGS.query_factor * bounding_reach(A, B) + SETTINGS.query_margin


class _PybulletBase(BackendBase):
    def __init__(self, **options):
        reject_options(options, "pybullet")
        self.version = library_version()

    def _run(self, A: Shape, B: Shape, key_a, make_a, fa: Frame, key_b, make_b, fb: Frame) -> Outcome:
        client = _client()
        body_a = client.body(0, key_a, make_a)
        body_b = client.body(1, key_b, make_b)
        client.pose(body_a, fa)
        client.pose(body_b, fb)
        reach = _query_distance(A, B)
        points = pybullet.getClosestPoints(body_a, body_b, reach, physicsClientId=client.id)
        if not points:
            return NoSignedDistance(f"getClosestPoints returned no point within distance={reach:g}: pair beyond "
                                    "its range", "out_of_range", None, self.name)
        best = min(points, key=lambda c: c[8])
        normal = -np.asarray(best[7], dtype=np.float64)  # contactNormalOnB points from B towards A
        return self._finish(A, B, float(best[8]), best[5], best[6], normal)


class PybulletPrimitiveBackend(_PybulletBase):
    """pybullet sphere and capsule primitives (``GEOM_SPHERE``, ``GEOM_CAPSULE`` along local z)."""

    name = "pybullet"
    unsupported_kinds = {"elliptical_capsule": NO_ELLIPTICAL_CAPSULE, "ellipsoid": NO_ELLIPSOID}

    def time_library_call(self, pairs, repeats: int = 1) -> float:
        return min(time_raw_distance(pairs) for _ in range(repeats))

    @property
    def info(self) -> dict:
        return {"query": "getClosestPoints (DIRECT client)", "capsule": "GEOM_CAPSULE, local z, height = |b - a|",
                "query_distance": f"{SETTINGS.query_factor:g} * (|c_A - c_B| + R_A + R_B) + "
                                  f"{SETTINGS.query_margin:g} m"}

    def _distance(self, A: Shape, B: Shape) -> Outcome:
        key_a, fa = _primitive_key(A)
        key_b, fb = _primitive_key(B)
        return self._run(A, B, key_a, _make_primitive(key_a), fa, key_b, _make_primitive(key_b), fb)


class PybulletHullBackend(TessellatedMixin, _PybulletBase):
    """pybullet convex hulls (``GEOM_MESH``) of a tessellation: ``pybullet-hull@<level>``.

    Parameters
    ----------
    level : str
        Tessellation level, one of :data:`.tessellation.LEVEL_ORDER`.
    """

    family = "pybullet-hull"

    @property
    def info(self) -> dict:
        return {**self.tessellation_info(), "geometry": "GEOM_MESH (btConvexHullShape)", "collision_margin_m": hull_margin()}

    def _finish(self, A, B, d, pa, pb, normal=None) -> Outcome:
        # the witnesses lie on the hulls inflated by the margin: that much farther out is allowed
        checks = dataclasses.replace(OUTPUT_CHECKS, witness_slack_abs=OUTPUT_CHECKS.witness_slack_abs + hull_margin())
        return finish_result(A, B, d, pa, pb, normal, backend=self.name, checks=checks)

    def _distance(self, A: Shape, B: Shape) -> Outcome:
        ta, tb = self.tessellations(A, B)
        return self._run(A, B, ("hull", ta.mesh.key), _make_hull(ta.mesh), ta.frame,
                         ("hull", tb.mesh.key), _make_hull(tb.mesh), tb.frame)


@functools.lru_cache(maxsize=1)
def hull_margin() -> float:
    """The collision margin (metres) pybullet gives a ``GEOM_MESH`` convex hull by default (read once)."""
    client = _client()
    body = client.body(0, ("margin-probe",), _make_hull(tessellate_probe()))
    return float(pybullet.getDynamicsInfo(body, -1, physicsClientId=client.id)[-1])


def tessellate_probe() -> LocalMesh:
    """A small coarse mesh (a 0.1 m sphere) used to read library defaults."""
    from scabench.backends.tessellation import local_mesh

    return local_mesh([0.1, 0.1, 0.1], 0.0, "coarse")


def time_raw_distance(pairs, repeats: int = 1) -> float:
    """Seconds per raw ``getClosestPoints`` call on ``pairs`` of spheres and capsules (the peer figure
    of the performance summary: bodies created and posed beforehand).

    Parameters
    ----------
    pairs : list of (Shape, Shape)
        Single shapes that pybullet has primitives for.
    """
    client = _client()

    def queries():
        for A, B in pairs:
            key_a, fa = _primitive_key(A)
            key_b, fb = _primitive_key(B)
            body_a = client.body(0, key_a, _make_primitive(key_a))
            body_b = client.body(1, key_b, _make_primitive(key_b))
            client.pose(body_a, fa)
            client.pose(body_b, fb)
            yield functools.partial(pybullet.getClosestPoints, body_a, body_b, _query_distance(A, B),
                                    physicsClientId=client.id)

    return seconds_per_call(queries(), repeats)
