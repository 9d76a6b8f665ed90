"""distance3d adapters (optional extra ``scabench[distance3d]``): one backend per solver.

Colliders (world frame, poses as 4x4 matrices): ``colliders.Sphere(center, r)``,
``colliders.Capsule(pose, r, height)`` with its axis along the pose's z and ``height = |b - a|``
the segment length, ``colliders.Ellipsoid(pose, radii)``; a zero-length capsule is a sphere. No
elliptical capsule collider: :class:`~.base.Unsupported`, see ``distance3d-hull``, whose shapes
are ``colliders.ConvexHullVertices`` of a :mod:`.tessellation`'s world vertices.

Solvers, each its own backend:

- ``distance3d-gjk``: ``gjk.gjk`` (the Jolt-style GJK, distance3d's default) alone. GJK computes
  the distance of *separated* shapes and returns 0 for intersecting ones: a 0 is
  :class:`~.base.NoSignedDistance` (``unsigned_sentinel``), never a depth of 0.
- ``distance3d-gjk-epa``: GJK, then on 0 ``epa.epa(simplex, ...)``, whose minimum translation
  vector ``mtv`` moves B out of A: depth ``|mtv|``, normal ``mtv / |mtv|`` (from A towards B).
  EPA reports no witness points, so they are the colliders' own support points along the normal
  (``A.support_function(n)``, ``B.support_function(-n)``), which are the exact penetration
  witnesses when the normal is exact and the supports unique (on a flat side - a capsule's
  cylinder, a hull's facet - the support function picks one end, so ``|p_B - p_A|`` can exceed
  the depth: the property runner's ``witness`` check sees it). An EPA that does not converge, or whose
  polytope outgrows ``max_faces`` (an ``assert`` in distance3d), is ``solver_failure``.
- ``distance3d-gjk-mpr``: GJK, then on 0 ``mpr.mpr_penetration``, which returns a depth, a
  direction (from A towards B) and a contact position; the witnesses are the contact position
  moved by half the depth either way. MPR's depth is measured along the portal it refines, not
  minimised over directions, so it is an upper bound of the true depth.
- ``distance3d-hull@<level>``: GJK then EPA on the hulls.

distance3d compiles its kernels with numba (``cache=True``: the first import in an environment
compiles for minutes and writes numba's cache into the installed package; later imports load it).
Some kernels compile on their first call; :func:`warm_up` makes one call of every solver on small
shapes, and the backends call it once per process when they are built (outside any timing, and
before a watched worker is forked).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

with warnings.catch_warnings():  # numba's performance hints about non-contiguous arrays in distance3d
    warnings.simplefilter("ignore")
    import distance3d  # noqa: E402  (imported only when installed)
    from distance3d import colliders, epa, gjk, mpr  # noqa: E402

from reference_impl.shapes import Shape
from scabench.backends._geometry import Frame, local_frame, primitive_kind
from scabench.backends.base import BackendBase, NoSignedDistance, Outcome, distribution_version, reject_options
from scabench.backends.tessellation import DEFAULT_LEVEL, TessellatedMixin, tessellate

__all__ = ["SOLVERS", "Distance3dSettings", "SETTINGS", "Distance3dPrimitiveBackend", "Distance3dHullBackend",
           "library_version", "time_raw_distance", "warm_up"]

#: Solver names: the part after ``distance3d-``.
SOLVERS = ("gjk", "gjk-epa", "gjk-mpr")
NO_ELLIPTICAL_CAPSULE = "no elliptical capsule collider in distance3d; see distance3d-hull"


@dataclass(frozen=True)
class Distance3dSettings:
    """Settings of the distance3d adapters (the library's defaults where it has one).

    Attributes
    ----------
    gjk_tolerance : float
        ``tolerance`` of ``gjk.gjk`` (distance3d's default 1e-10).
    epa_max_iterations : int
        ``max_iter`` of ``epa.epa`` (distance3d's default 64).
    mpr_tolerance : float
        ``mpr_tolerance`` of ``mpr.mpr_penetration`` (distance3d's default 1e-4).
    mpr_max_iterations : int
        ``max_iterations`` of ``mpr.mpr_penetration`` (distance3d's default 100).
    """

    gjk_tolerance: float = 1e-10
    epa_max_iterations: int = 64
    mpr_tolerance: float = 1e-4
    mpr_max_iterations: int = 100


SETTINGS = Distance3dSettings()


def library_version() -> str:
    """``"distance3d <version>"``."""
    return distribution_version("distance3d", lambda: getattr(distance3d, "__version__", "unknown"))


def _pose(frame: Frame) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = frame.rotation
    pose[:3, 3] = frame.translation
    return pose


def _collider(shape: Shape):
    frame = local_frame(shape)
    a = float(frame.semi_axes[0])
    kind = primitive_kind(shape, frame)
    if kind == "sphere":
        return colliders.Sphere(np.ascontiguousarray(frame.translation, dtype=np.float64), a)
    if kind == "capsule":
        return colliders.Capsule(_pose(frame), a, 2.0 * float(frame.half_length))
    if kind == "ellipsoid":
        return colliders.Ellipsoid(_pose(frame), np.ascontiguousarray(frame.semi_axes, dtype=np.float64))
    raise ValueError(f"no distance3d collider for {shape.kind}")  # guarded by _unsupported_reason


def _hull_collider(shape: Shape, level: str):
    return colliders.ConvexHullVertices(np.ascontiguousarray(tessellate(shape, level).vertices))


def _solve(solver: str, ca, cb):
    """(distance, point_a, point_b, normal or None) or a NoSignedDistance marker (without backend).

    distance3d signals a solver's internal failure with ``assert`` (GJK's sanity check, EPA's
    polytope outgrowing ``max_faces``): such an ``AssertionError`` is ``solver_failure``.
    """
    try:
        return _solve_unchecked(solver, ca, cb)
    except AssertionError as exc:
        import traceback

        where = traceback.extract_tb(exc.__traceback__)[-1]
        detail = str(exc) or where.line
        return NoSignedDistance(f"distance3d's {solver} failed an internal check ({detail!r} in "
                                f"{where.name}, {where.filename.rsplit('/', 1)[-1]})", "solver_failure", None)


def _solve_unchecked(solver: str, ca, cb):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d, pa, pb, simplex = gjk.gjk(ca, cb, tolerance=SETTINGS.gjk_tolerance)
        if d > 0.0 or not math.isfinite(d):
            return d, pa, pb, None
        if solver == "gjk":
            return NoSignedDistance(
                "distance3d's GJK returned 0: it computes the distance of separated shapes and has no depth for "
                "intersecting ones (see distance3d-gjk-epa / distance3d-gjk-mpr)", "unsigned_sentinel", 0.0)
        if solver == "gjk-epa":
            mtv, _, converged = epa.epa(simplex, ca, cb, max_iter=SETTINGS.epa_max_iterations)
            depth = float(np.linalg.norm(mtv))
            if not converged or not math.isfinite(depth):
                return NoSignedDistance(f"distance3d's EPA did not converge in {SETTINGS.epa_max_iterations} "
                                        f"iterations (|mtv| = {depth!r})", "solver_failure", -depth)
            if depth == 0.0:  # touching: GJK's point is the contact
                return 0.0, pa, pb, None
            n = np.asarray(mtv, dtype=np.float64) / depth
            return -depth, ca.support_function(n), cb.support_function(-n), n
        hit, depth, direction, contact = mpr.mpr_penetration(ca, cb, mpr_tolerance=SETTINGS.mpr_tolerance,
                                                             max_iterations=SETTINGS.mpr_max_iterations)
    if not hit:
        return NoSignedDistance("distance3d's GJK returned 0 but MPR found no intersection", "solver_failure", 0.0)
    depth = float(depth)
    n = np.asarray(direction, dtype=np.float64)
    if depth == 0.0 or not np.any(n):
        return 0.0, pa, pb, None
    c = np.asarray(contact, dtype=np.float64)
    return -depth, c + 0.5 * depth * n, c - 0.5 * depth * n, n


_WARM = [False]


def warm_up() -> None:
    """Compile (or load from numba's cache) every solver's kernels in this process, once."""
    if _WARM[0]:
        return
    a = colliders.Sphere(np.zeros(3), 0.1)
    for b in (colliders.Capsule(_pose(Frame(np.eye(3), np.array([0.3, 0.0, 0.0]), np.full(3, 0.05), 0.1)), 0.05, 0.2),
              colliders.Ellipsoid(_pose(Frame(np.eye(3), np.array([0.05, 0.0, 0.0]), np.ones(3), 0.0)),
                                  np.array([0.1, 0.07, 0.05])),
              colliders.ConvexHullVertices(np.array([[0.0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]]))):
        for solver in SOLVERS:
            _solve(solver, a, b)
    _WARM[0] = True


class _Distance3dBase(BackendBase):
    def __init__(self, solver: str = "gjk-epa", **options):
        if solver not in SOLVERS:
            raise ValueError(f"solver: must be one of {SOLVERS}, got {solver!r}")
        reject_options(options, "distance3d")
        self.solver = solver
        self.version = library_version()
        warm_up()

    def _run(self, A: Shape, B: Shape, ca, cb) -> Outcome:
        out = _solve(self.solver, ca, cb)
        if isinstance(out, NoSignedDistance):
            return NoSignedDistance(out.reason, out.code, out.raw_distance, self.name)
        d, pa, pb, n = out
        return self._finish(A, B, d, pa, pb, n)

    def _settings_info(self) -> dict:
        info = {"solver": self.solver, "gjk": "gjk.gjk (Jolt)", "gjk_tolerance": SETTINGS.gjk_tolerance}
        if self.solver == "gjk-epa":
            info["epa_max_iterations"] = SETTINGS.epa_max_iterations
        if self.solver == "gjk-mpr":
            info.update(mpr_tolerance=SETTINGS.mpr_tolerance, mpr_max_iterations=SETTINGS.mpr_max_iterations)
        return info


class Distance3dPrimitiveBackend(_Distance3dBase):
    """distance3d Sphere / Capsule / Ellipsoid colliders with one solver: ``distance3d-<solver>``.

    Parameters
    ----------
    solver : str
        One of :data:`SOLVERS`.
    """

    unsupported_kinds = {"elliptical_capsule": NO_ELLIPTICAL_CAPSULE}

    def __init__(self, solver: str = "gjk-epa", **options):
        super().__init__(solver, **options)
        self.name = f"distance3d-{self.solver}"

    def time_library_call(self, pairs, repeats: int = 1) -> float:
        return min(time_raw_distance(pairs, solver=self.solver) for _ in range(repeats))

    @property
    def info(self) -> dict:
        return self._settings_info()

    def _distance(self, A: Shape, B: Shape) -> Outcome:
        return self._run(A, B, _collider(A), _collider(B))


class Distance3dHullBackend(TessellatedMixin, _Distance3dBase):
    """distance3d ``ConvexHullVertices`` of a tessellation with GJK and EPA: ``distance3d-hull@<level>``.

    Parameters
    ----------
    level : str
        Tessellation level, one of :data:`.tessellation.LEVEL_ORDER`.
    solver : str
        ``"gjk-epa"`` (the registry's), or another of :data:`SOLVERS`.
    """

    family = "distance3d-hull"

    def __init__(self, level: str = DEFAULT_LEVEL, solver: str = "gjk-epa", **options):
        super().__init__(level, solver=solver, **options)

    @property
    def info(self) -> dict:
        return {**self.tessellation_info(), **self._settings_info(), "geometry": "colliders.ConvexHullVertices"}

    def _distance(self, A: Shape, B: Shape) -> Outcome:
        return self._run(A, B, _hull_collider(A, self.level), _hull_collider(B, self.level))


def time_raw_distance(pairs, repeats: int = 1, solver: str = "gjk-epa") -> float:
    """Seconds per distance3d solver call on ``pairs`` of primitives (colliders built beforehand).

    Parameters
    ----------
    pairs : list of (Shape, Shape)
        Single shapes that distance3d has colliders for.
    solver : str
        One of :data:`SOLVERS`.
    """
    import time

    warm_up()
    prepared = [(_collider(A), _collider(B)) for A, B in pairs]
    t0 = time.perf_counter()
    for _ in range(repeats):
        for ca, cb in prepared:
            _solve(solver, ca, cb)
    return (time.perf_counter() - t0) / (repeats * max(len(prepared), 1))
