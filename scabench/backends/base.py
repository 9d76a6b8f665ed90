"""The backend protocol, its marker results and the shared machinery behind the adapters.

A backend answers one question - the signed distance between two shapes of the body model -
in the convention of :class:`reference_impl.DistanceResult`: ``distance > 0`` is the gap,
``distance < 0`` is minus the penetration depth, ``point_b - point_a = distance * normal`` and
``normal`` is the unit vector from A towards B. When it cannot answer it says so with a marker
result, never with a silent number:

- :class:`Unsupported` - the backend has no model of this pair of shapes (for example FCL has no
  elliptical capsule primitive);
- :class:`NoSignedDistance` - the library ran but its number is not a signed distance (a BVH-BVH
  query returning 0 on penetration, an unsigned request's ``-1`` sentinel, an EPA failure
  returning ``-1.797e308``, a mesh fully inside another mesh reported as separated).

Library quirks belong in the adapter modules (docs/peers.md); this module knows none of them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from reference_impl.result import DistanceResult
from reference_impl.shapes import SHAPE_KINDS, Shape
from scabench.backends._geometry import bounding_sphere, outward_normal

__all__ = [
    "SHAPE_KINDS",
    "Backend",
    "BackendBase",
    "BatchResult",
    "NoSignedDistance",
    "Outcome",
    "OutputChecks",
    "Unsupported",
    "check_kind",
    "check_pair",
    "distance_batch",
    "distribution_version",
    "finish_result",
    "reject_options",
    "seconds_per_call",
    "NO_SIGNED_CODES",
    "OUTPUT_CHECKS",
]

#: Reason codes of :class:`NoSignedDistance`.
NO_SIGNED_CODES = (
    "bvh_penetration",  # BVH-BVH distance is 0 (unsigned) when the meshes intersect
    "contained",  # one mesh inside the other: triangle-soup distance is positive but they overlap
    "unsigned_sentinel",  # unsigned request on penetrating primitives: an implementation-defined value
    "solver_failure",  # the solver returned a non-finite or absurd value (e.g. EPA's -DBL_MAX)
    "out_of_range",  # the library stops at a maximum distance and the pair is beyond it
    "invalid_output",  # the numbers returned are inconsistent (NaN, witness far from the shapes)
)


@dataclass(frozen=True)
class Unsupported:
    """The backend has no model of this pair of shapes.

    Attributes
    ----------
    reason : str
        Human-readable explanation, e.g. "no elliptical capsule primitive in FCL; see fcl-mesh / fcl-hull".
    backend : str
        Name of the backend that declined.
    """

    reason: str
    backend: str = ""


@dataclass(frozen=True)
class NoSignedDistance:
    """The library ran, but what it returned is not a signed distance.

    Attributes
    ----------
    reason : str
        Human-readable explanation naming the library behaviour.
    code : str
        One of :data:`NO_SIGNED_CODES`.
    raw_distance : float or None
        The number the library returned, for the record (never to be used as a distance).
    backend : str
    """

    reason: str
    code: str
    raw_distance: float | None = None
    backend: str = ""

    def __post_init__(self):
        if self.code not in NO_SIGNED_CODES:
            raise ValueError(f"code: must be one of {NO_SIGNED_CODES}, got {self.code!r}")


Outcome = DistanceResult | Unsupported | NoSignedDistance


@runtime_checkable
class Backend(Protocol):
    """What the harness needs from a backend (built-in adapters and user backends alike).

    Attributes
    ----------
    name : str
        The name ``get_backend`` accepts to build this backend again (e.g. ``"coal-hull@fine"``).
    version : str
        The library and its version, e.g. ``"coal 3.0.3"``.
    info : dict or None
        Static description (request settings, tessellation level and resolution), or None.

    Methods
    -------
    supports(kind_a, kind_b) -> bool
        Whether the backend has a model of this ordered pair of shape kinds.
    distance(A, B) -> DistanceResult | Unsupported | NoSignedDistance
        Signed distance of two single shapes.

    A backend may also define ``distance_batch(A, B) -> BatchResult`` for two batches of equal
    size and ``pair_info(A, B) -> dict | None`` (per-pair details such as the tessellations'
    Hausdorff errors); :func:`distance_batch` falls back to a loop when the former is missing.
    """

    name: str
    version: str

    @property
    def info(self) -> dict | None: ...

    def supports(self, kind_a: str, kind_b: str) -> bool: ...

    def distance(self, A: Shape, B: Shape) -> Outcome: ...


@dataclass
class BatchResult:
    """Results of a batch of N pairs.

    Entries whose status is not ``"ok"`` hold NaN in the numeric arrays and their marker in
    ``markers``; no entry is ever a silent 0.

    Attributes
    ----------
    distance : array, shape (N,)
    point_a, point_b, normal : array, shape (N, 3)
    status : array of str, shape (N,)
        ``"ok"``, ``"unsupported"`` or ``"no_signed_distance"``.
    markers : list of (Unsupported or NoSignedDistance or None), length N
    """

    distance: np.ndarray
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray
    status: np.ndarray
    markers: list = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.distance)

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask, shape (N,), of entries with a signed distance."""
        return self.status == "ok"

    def outcome(self, index: int) -> Outcome:
        """The outcome of entry ``index`` as a scalar result or its marker."""
        if self.status[index] != "ok":
            return self.markers[index]
        return DistanceResult(float(self.distance[index]), self.point_a[index].copy(),
                              self.point_b[index].copy(), self.normal[index].copy())

    @classmethod
    def from_outcomes(cls, outcomes: list) -> BatchResult:
        """Assemble a batch from a list of scalar outcomes."""
        n = len(outcomes)
        out = cls(np.full(n, np.nan), np.full((n, 3), np.nan), np.full((n, 3), np.nan),
                  np.full((n, 3), np.nan), np.empty(n, dtype=object), [None] * n)
        for i, o in enumerate(outcomes):
            if isinstance(o, DistanceResult):
                out.distance[i], out.point_a[i], out.point_b[i], out.normal[i] = o
                out.status[i] = "ok"
            elif isinstance(o, Unsupported):
                out.status[i], out.markers[i] = "unsupported", o
            elif isinstance(o, NoSignedDistance):
                out.status[i], out.markers[i] = "no_signed_distance", o
            else:
                raise TypeError(f"outcome {i}: expected a DistanceResult or a marker, got {type(o).__name__}")
        out.status = out.status.astype(str)
        return out

    @classmethod
    def from_result(cls, result: DistanceResult) -> BatchResult:
        """Wrap a batched :class:`DistanceResult` (all entries ok)."""
        d = np.asarray(result.distance, dtype=np.float64).reshape(-1)
        n = len(d)
        return cls(d, np.asarray(result.point_a, dtype=np.float64).reshape(n, 3),
                   np.asarray(result.point_b, dtype=np.float64).reshape(n, 3),
                   np.asarray(result.normal, dtype=np.float64).reshape(n, 3),
                   np.full(n, "ok"), [None] * n)

    @classmethod
    def all_marked(cls, n: int, marker) -> BatchResult:
        """A batch of ``n`` entries that all carry the same marker."""
        return cls.from_outcomes([marker] * n)


@dataclass(frozen=True)
class OutputChecks:
    """Plausibility checks applied to every number a library returns.

    Attributes
    ----------
    bound_slack : float
        Relative slack on the a-priori bound ``|d| <= |c_A - c_B| + R_A + R_B`` (bounding balls).
    bound_atol : float
        Absolute slack (metres) on the same bound.
    witness_slack_rel, witness_slack_abs : float
        A witness point may lie outside its shape's bounding ball by at most
        ``witness_slack_rel * R + witness_slack_abs`` (iterative solvers stop a little off the
        surface; garbage such as 6.9e307 or a point left in a local frame is caught).
    min_witness_separation : float
        Below this witness-point separation (metres) the normal is not taken from the points
        (the direction of a near-zero vector is noise) but from the library or the exact surface.
    unit_tolerance : float
        A library normal is accepted if its norm is within this of 1.
    """

    bound_slack: float = 1e-6
    bound_atol: float = 1e-9
    witness_slack_rel: float = 1e-2
    witness_slack_abs: float = 1e-5
    min_witness_separation: float = 1e-9
    unit_tolerance: float = 1e-6


OUTPUT_CHECKS = OutputChecks()


def check_kind(kind: str) -> str:
    """Validate a shape-kind string."""
    if kind not in SHAPE_KINDS:
        raise ValueError(f"kind: must be one of {SHAPE_KINDS}, got {kind!r}")
    return kind


def check_pair(A, B, *, batched: bool = False) -> None:
    """Validate the two shapes of a query.

    Parameters
    ----------
    A, B : Shape
    batched : bool
        Whether the query is a batch query (both batches of equal N) or a single one.
    """
    for name, s in (("A", A), ("B", B)):
        if not isinstance(s, Shape):
            raise ValueError(f"{name}: expected a reference_impl shape (Sphere, Capsule, Ellipsoid, "
                             f"EllipticalCapsule), got {type(s).__name__}")
        if not batched and s.batched:
            raise ValueError(f"{name}: is a batch of {len(s)}; use distance_batch for batches")
    if batched:
        na, nb = len(A), len(B)
        if na != nb:
            raise ValueError(f"A and B: mismatched batch sizes (A has N={na}, B has N={nb})")


def finish_result(A: Shape, B: Shape, distance, point_a, point_b, normal=None, *,
                  backend: str = "", checks: OutputChecks = OUTPUT_CHECKS) -> Outcome:
    """Turn a library's raw numbers into a :class:`DistanceResult` in our convention, or a marker.

    The library's ``distance`` is kept as is. The normal is, in order of preference: the
    library's ``normal`` if given and unit; else ``(point_b - point_a) / distance`` when the
    witness points are separated by more than ``checks.min_witness_separation``; else the exact
    outward normal of A at ``point_a``.

    Parameters
    ----------
    A, B : Shape
        The two single shapes.
    distance : float
    point_a, point_b : array-like, shape (3,)
        Witness points on A and B, world frame.
    normal : array-like, shape (3,), optional
        The library's normal, already in our convention (from A towards B).

    Returns
    -------
    outcome : DistanceResult or NoSignedDistance
        ``NoSignedDistance(code="solver_failure")`` when the distance is not finite or violates
        the a-priori bound; ``code="invalid_output"`` when the witness points are unusable.
    """
    d = float(distance)
    ca, ra = bounding_sphere(A)
    cb, rb = bounding_sphere(B)
    bound = (float(np.linalg.norm(cb - ca)) + ra + rb) * (1.0 + checks.bound_slack) + checks.bound_atol
    if not np.isfinite(d) or abs(d) > bound:
        return NoSignedDistance(f"library returned distance {d!r}, outside the a-priori bound "
                                f"|d| <= {bound:.6g} (a solver failure, not a distance)",
                                "solver_failure", d, backend)
    pa = np.asarray(point_a, dtype=np.float64).reshape(3).copy()
    pb = np.asarray(point_b, dtype=np.float64).reshape(3).copy()
    slack_a = checks.witness_slack_rel * ra + checks.witness_slack_abs
    slack_b = checks.witness_slack_rel * rb + checks.witness_slack_abs
    if not (_within(pa, ca, ra + slack_a) and _within(pb, cb, rb + slack_b)):
        return NoSignedDistance(f"witness points {pa} / {pb} are not on the shapes (distance {d!r})",
                                "invalid_output", d, backend)
    n = None
    if normal is not None:
        n = np.asarray(normal, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(n)) or abs(np.linalg.norm(n) - 1.0) > checks.unit_tolerance:
            n = None
        else:
            n = n / np.linalg.norm(n)
    if n is None:
        gap = pb - pa
        sep = float(np.linalg.norm(gap))
        if sep > checks.min_witness_separation and d != 0.0:
            n = np.sign(d) * gap / sep
        else:
            n = outward_normal(A, pa)
    return DistanceResult(d, pa, pb, n)


def _within(p: np.ndarray, c: np.ndarray, r: float) -> bool:
    """Whether p is finite and within distance r of c (no overflow on garbage such as 1e307)."""
    offset = p - c
    if not np.all(np.isfinite(offset)) or np.max(np.abs(offset)) > r:
        return False
    return float(np.sqrt(offset @ offset)) <= r


def distance_batch(backend: Backend, A: Shape, B: Shape) -> BatchResult:
    """Distances of two batches of equal size through any backend.

    Uses the backend's own ``distance_batch`` when it has one, else loops over ``distance``.

    Parameters
    ----------
    backend : Backend
    A, B : Shape
        Batches of equal N (a single shape is broadcast to the other's N).

    Returns
    -------
    result : BatchResult
    """
    if isinstance(A, Shape) and isinstance(B, Shape) and not (A.batched and B.batched):
        n = len(A) if A.batched else len(B) if B.batched else 1
        A, B = A.as_batch(n), B.as_batch(n)
    check_pair(A, B, batched=True)
    native = getattr(backend, "distance_batch", None)
    if callable(native):
        return native(A, B)
    return BatchResult.from_outcomes([backend.distance(A[i], B[i]) for i in range(len(A))])


def distribution_version(distribution: str, fallback: Callable[[], str]) -> str:
    """``"<distribution> <version>"``, the version read from the installed distribution's metadata.

    Parameters
    ----------
    distribution : str
        The distribution's name, which also labels the version.
    fallback : callable
        Returns the version to show where the metadata is missing (a source build).
    """
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"{distribution} {version(distribution)}"
    except PackageNotFoundError:  # pragma: no cover - a source build
        return f"{distribution} {fallback()}"


def reject_options(options: dict, library: str) -> None:
    """Raise ``ValueError`` if any option is given to a backend of ``library``, which takes none."""
    if options:
        raise ValueError(f"unknown option(s) for a {library} backend: {sorted(options)} (it takes none)")


def seconds_per_call(queries: Iterable[Callable[[], Any]], repeats: int = 1) -> float:
    """Mean seconds per call of prepared library queries, each called ``repeats`` times in a row.

    Parameters
    ----------
    queries : iterable of callables
        Each takes no argument and makes one library query. An iterable that prepares each query
        (builds and poses its library objects) only when it yields it keeps that work out of the timing.
    repeats : int
        Timed calls per query.
    """
    total, calls = 0.0, 0
    for query in queries:
        t0 = time.perf_counter()
        for _ in range(repeats):
            query()
        total += time.perf_counter() - t0
        calls += repeats
    return total / max(calls, 1)


class BackendBase:
    """Shared behaviour of the built-in adapters.

    Subclasses set :attr:`name`, :attr:`version` and implement :meth:`_distance` (and, if their
    pair coverage is partial, list the kinds they do not model in :attr:`unsupported_kinds` or
    override :meth:`_unsupported_reason`). :meth:`distance` validates the input, answers
    :class:`Unsupported` for pairs the backend does not model and passes everything else to
    :meth:`_distance`.
    """

    name: str = ""
    version: str = ""
    #: One line saying what the backend computes, for the report's legend; empty: the legend derives it
    #: from :attr:`info` and the class docstring.
    method: str = ""
    #: Shape kinds the backend has no model of, each with the reason given for a pair holding it (the
    #: first kind listed that the pair holds is the one named).
    unsupported_kinds: Mapping[str, str] = {}

    @property
    def info(self) -> dict | None:
        return None

    def _unsupported_reason(self, kind_a: str, kind_b: str) -> str | None:
        """None if the pair is supported, else the reason it is not."""
        for kind, reason in self.unsupported_kinds.items():
            if kind in (kind_a, kind_b):
                return reason
        return None

    def time_library_call(self, pairs, repeats: int = 1) -> float | None:
        """Seconds per call of the library's own distance query on ``pairs`` (best of ``repeats`` passes),
        or None if not offered.

        The library objects are built before timing, so the figure is the library's per-call cost
        from Python, without this adapter's conversion and checks (what :meth:`distance` adds).

        Parameters
        ----------
        pairs : list of (Shape, Shape)
            Single shapes of a pair type the backend supports.
        repeats : int
            Timed passes over the prepared pairs; the fastest counts (a shared machine's noise only adds).
        """
        return None

    def supports(self, kind_a: str, kind_b: str) -> bool:
        """Whether the backend models the pair of shape kinds ``(kind_a, kind_b)``."""
        return self._unsupported_reason(check_kind(kind_a), check_kind(kind_b)) is None

    def distance(self, A: Shape, B: Shape) -> Outcome:
        """Signed distance between two single shapes.

        Parameters
        ----------
        A, B : Shape
            Single shapes (not batches).

        Returns
        -------
        outcome : DistanceResult or Unsupported or NoSignedDistance
            A fresh result: no library object is reused between queries.
        """
        check_pair(A, B)
        reason = self._unsupported_reason(A.kind, B.kind)
        if reason is not None:
            return Unsupported(reason, self.name)
        return self._distance(A, B)

    def _distance(self, A: Shape, B: Shape) -> Outcome:  # pragma: no cover - abstract
        raise NotImplementedError

    def pair_info(self, A: Shape, B: Shape) -> dict | None:
        """Per-pair details (e.g. tessellation Hausdorff errors); None for exact primitives."""
        return None

    def _finish(self, A, B, d, pa, pb, normal=None) -> Outcome:
        return finish_result(A, B, d, pa, pb, normal, backend=self.name)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} ({self.version})>"


def describe(backend: Any) -> dict:
    """A JSON-ready description of a backend: name, version, info."""
    return {"name": backend.name, "version": backend.version, "info": backend.info}
