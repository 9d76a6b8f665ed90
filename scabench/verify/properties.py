"""Property conformance of any backend, through the backend protocol.

Six properties every signed-distance implementation should satisfy (:data:`PROPERTIES`), each
checked over every pair type the backend supports with hypothesis (``target()`` steers the search to
the largest violation; ``hypothesis.find`` shrinks it to a minimal counterexample, saved with
:func:`scabench.verify.found.save_found_case` so the accuracy suite replays it).

Violations are in metres, each a maximum over named components judged against ``rtol`` or
``witness_rtol`` times ``max(LENGTH_SCALE_M, size)`` (:class:`Tolerances`, :data:`EXACT_TOLERANCES`,
:data:`SOLVER_TOLERANCES`); a tessellated backend's Hausdorff errors are added where a property
refers to the exact shapes. Marker outcomes are skipped and counted, never read as 0. By default each
check runs in a worker watched per call (:mod:`scabench.verify.watchdog`): a query that never returns is saved
as a counterexample, counted as ``hung``, and the check is run again without it.

Details (each property's components, the tolerances, hung queries): docs/verification.md#property-conformance
"""

from __future__ import annotations

import itertools
import math
import random
import zlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from hypothesis import HealthCheck, Phase, find, given, settings, target
from hypothesis import seed as hypothesis_seed
from hypothesis import strategies as st
from hypothesis.errors import NoSuchExample

import reference_impl as ri
from reference_impl.shapes import SHAPE_KINDS
from scabench.backends import get_backend
from scabench.backends.base import NoSignedDistance, Unsupported
from scabench.verify.defaults import DEFAULT_BUDGET, DEFAULT_CALL_TIMEOUT_S, PROPERTIES, WARM_UP_TIMEOUT_S
from scabench.verify.found import save_found_case
from scabench.verify.overlap import bounding_ball, overlap, support, surface_residual
from scabench.verify.strategies import pairs as pair_strategy
from scabench.verify.strategies import rotations, source_independent_draws
from scabench.verify.watchdog import KnownHang, Watchdog, check_call_timeout

__all__ = [
    "PROPERTIES",
    "COLUMNS",
    "EXACT_BACKENDS",
    "EXACT_RTOL",
    "SOLVER_RTOL",
    "EXACT_TOLERANCES",
    "SOLVER_TOLERANCES",
    "Tolerances",
    "default_tolerances",
    "applies",
    "evaluate",
    "LENGTH_SCALE_M",
    "SIGN_GATE_M",
    "DEFAULT_BUDGET",
    "DEFAULT_CALL_TIMEOUT_S",
    "Check",
    "check_property",
    "run_properties",
    "conformance_summary",
]


#: Backends whose answers are exact up to rounding: judged with :data:`EXACT_TOLERANCES`.
EXACT_BACKENDS = ("reference", "paper")


@dataclass(frozen=True)
class Tolerances:
    """Relative tolerances of the properties (multiplied by ``max(LENGTH_SCALE_M, size)``).

    Attributes
    ----------
    rtol : float
        For distances and for points' distances from their surfaces. A distance is a stationary
        value of the solver's objective, so it is accurate to second order in the solver's error.
    witness_rtol : float
        For directions: the normal against ``point_b - point_a`` and witness points compared between
        two calls. These are first order in the solver's error (a distance converged to ``eps`` has
        a direction converged to about ``sqrt(eps)``), hence a looser tolerance.
    """

    rtol: float
    witness_rtol: float

    def __post_init__(self):
        for name in ("rtol", "witness_rtol"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a positive finite number, got {value!r}")


#: The exact backends: rounding only.
EXACT_TOLERANCES = Tolerances(rtol=1e-9, witness_rtol=1e-6)
#: Every other backend: iterative solvers stop at a tolerance of their own (the GJK/EPA defaults of
#: FCL and coal are 1e-6), so a violation is reported only when it is ten times beyond that.
SOLVER_TOLERANCES = Tolerances(rtol=1e-5, witness_rtol=1e-3)
EXACT_RTOL = EXACT_TOLERANCES.rtol
SOLVER_RTOL = SOLVER_TOLERANCES.rtol
#: Tolerances scale with the shapes' size, but never below this length (metres).
LENGTH_SCALE_M = 1.0
#: The sign of a distance within this of zero (metres) is not judged.
SIGN_GATE_M = 1e-6
#: Separated strictly convex shapes (spheres, ellipsoids) have unique witness points; the symmetry
#: property compares the swapped points only beyond this gap, relative to the size.
UNIQUE_WITNESS_GAP_REL = 1e-3
#: Kinds whose witness points are unique when separated.
STRICTLY_CONVEX = ("sphere", "ellipsoid")
#: Largest component of a drawn rigid-motion translation (metres).
RIGID_TRANSLATION_M = 1.0
#: Largest component of a drawn translation of B for the Lipschitz property (metres).
LIPSCHITZ_STEP_M = 0.1
#: The sign property draws half its pairs with the support planes along the line of centres at
#: most this far apart (metres), i.e. near contact.
NEAR_CONTACT_M = 0.02
#: Centres closer than this (metres) have no line between them.
_CONCENTRIC_M = 1e-12
#: A check whose queries hang more often than this is given up.
MAX_HANGS_PER_CHECK = 8
#: ``hypothesis.find`` looks for the simplest example whose violation ratio is at least this
#: fraction of the worst one found (and above the tolerance).
SHRINK_FRACTION = 0.5
#: Floor of the logarithm handed to ``target()``.
_TARGET_FLOOR = 1e-30
#: What ``target()`` is handed for an infinite ratio (a NaN or infinite violation).
_TARGET_CAP = 300.0
#: Columns of :func:`run_properties`' table.
COLUMNS = [
    "backend", "version", "property", "pair", "status", "passed", "max_violation", "tolerance", "ratio",
    "component", "examples", "checked", "violations", "skipped", "exempt", "errors", "hung", "counterexample",
    "counterexample_violation", "rtol", "witness_rtol", "note",
]


# ------------------------------------------------------------------------------------------
# One example's check
# ------------------------------------------------------------------------------------------


@dataclass
class Check:
    """The verdict on one example.

    Attributes
    ----------
    status : str
        ``"checked"``, ``"skipped"`` (a marker outcome: no distance to judge), ``"exempt"`` (the
        property does not apply, e.g. ``|d|`` below the sign gate), ``"error"`` (the backend raised)
        or ``"hung"`` (a query on this input never returned in an earlier worker; not repeated).
    violation : float
        Metres (0 when not checked): the component with the largest violation/tolerance ratio.
    tolerance : float
        Metres, of that component.
    component : str
        Which part of the property that is (e.g. ``"distance"``, ``"point_a_off_surface"``).
    detail : dict
        Numbers worth keeping with a counterexample (plain floats and lists).
    note : str
        Why the example was skipped or what the backend raised.
    ratios : dict
        Violation/tolerance of every component (each is a separate ``target()`` of the search).
    targets : dict
        Further search objectives that are not violations (e.g. closeness to a sign change).
    """

    status: str
    violation: float = 0.0
    tolerance: float = np.inf
    component: str = ""
    detail: dict = field(default_factory=dict)
    note: str = ""
    ratios: dict = field(default_factory=dict)
    targets: dict = field(default_factory=dict)

    @property
    def ratio(self) -> float:
        """``violation / tolerance`` (0 unless checked; inf for a non-finite violation)."""
        if self.status != "checked":
            return 0.0
        if not np.isfinite(self.violation) or self.tolerance <= 0:
            return math.inf
        return self.violation / self.tolerance


def _checked(parts: dict[str, tuple[float, float]], detail: dict) -> Check:
    """A checked example from its components ``name -> (violation, tolerance)``, all in metres."""
    ratios = {k: (v / t if np.isfinite(v) else math.inf) for k, (v, t) in parts.items()}
    name = max(ratios, key=ratios.get)
    violation, tolerance = parts[name]
    violation = violation if np.isfinite(violation) else math.inf
    detail = {**detail, **{f"{k}_violation": float(v) for k, (v, _) in parts.items()}}
    return Check("checked", float(violation), float(tolerance), name, detail, ratios=ratios)


def _is_marker(out) -> bool:
    return isinstance(out, (Unsupported, NoSignedDistance))


def _size(*shapes) -> float:
    return max(bounding_ball(s)[1] for s in shapes)


def _scale(*shapes) -> float:
    """The length tolerances are relative to: ``max(LENGTH_SCALE_M, size)``."""
    return max(LENGTH_SCALE_M, _size(*shapes))


def _model_error(backend, A, B) -> float:
    """Hausdorff errors of a tessellated backend's meshes of A and B (0 for exact primitives)."""
    fn = getattr(backend, "pair_info", None)
    info = fn(A, B) if callable(fn) else None
    if not info:
        return 0.0
    total = 0.0
    for key in ("hausdorff_a", "hausdorff_b"):
        value = info.get(key)
        if value is not None and np.isfinite(value):
            total += float(value)
    return total


def _skip(out) -> Check:
    return Check("skipped", note=f"{type(out).__name__}: {out.reason}")


def _not_a_distance(outs, tolerance: float) -> Check | None:
    """A marker outcome is skipped; a non-finite number is an infinite violation; else None."""
    for out in outs:
        if _is_marker(out):
            return _skip(out)
    values = [float(out.distance) for out in outs]
    if not all(np.isfinite(values)):
        return Check("checked", math.inf, tolerance, "non_finite_distance", {"distances": values},
                     f"the backend returned a non-finite distance: {values}", {"non_finite_distance": math.inf})
    return None


def _record(record: dict) -> dict:
    """A found-case record with non-finite numbers as strings ("inf", "nan").

    Case files are hashed as strict JSON, which has no NaN or infinity; a record holding one
    would make the saved regression file unloadable.
    """

    def clean(value):
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(v) for v in value]
        if isinstance(value, (float, np.floating)):
            return float(value) if np.isfinite(value) else str(float(value))
        if isinstance(value, np.bool_):
            return bool(value)
        if isinstance(value, np.integer):
            return int(value)
        return value

    return clean(record)


def _vec(x) -> list:
    return [float(v) for v in np.asarray(x, dtype=np.float64).reshape(-1)]


def _symmetry(backend, example, tol: Tolerances) -> Check:
    A, B = example
    ab, ba = backend.distance(A, B), backend.distance(B, A)
    scale = _scale(A, B)
    bad = _not_a_distance((ab, ba), tol.rtol * scale)
    if bad is not None:
        return bad
    d_ab, d_ba = float(ab.distance), float(ba.distance)
    parts = {"distance": (abs(d_ab - d_ba), tol.rtol * scale)}
    if (A.kind in STRICTLY_CONVEX and B.kind in STRICTLY_CONVEX
            and min(d_ab, d_ba) > UNIQUE_WITNESS_GAP_REL * _size(A, B)):
        points = max(float(np.linalg.norm(np.asarray(ba.point_a) - ab.point_b)),
                     float(np.linalg.norm(np.asarray(ba.point_b) - ab.point_a)))
        normal = abs(d_ab) * float(np.linalg.norm(np.asarray(ba.normal) + ab.normal))
        parts["swapped_points"] = (points, tol.witness_rtol * scale)
        parts["negated_normal"] = (normal, tol.witness_rtol * scale)
    return _checked(parts, {"distance_ab": d_ab, "distance_ba": d_ba})


def _sign(backend, example, tol: Tolerances) -> Check:
    A, B = example
    out = backend.distance(A, B)
    gate = SIGN_GATE_M + _model_error(backend, A, B)
    bad = _not_a_distance((out,), gate)
    if bad is not None:
        return bad
    d = float(out.distance)
    if abs(d) <= gate:
        return Check("exempt", note=f"|d| = {abs(d):.3g} m is within the sign gate {gate:.3g} m")
    verdict = overlap(A, B)
    if verdict.overlapping is None:
        return Check("exempt", note="the overlap test is undecided (the shapes touch to within rounding)")
    disagrees = verdict.overlapping != (d < 0.0)
    check = _checked({"sign": (abs(d) if disagrees else 0.0, gate)},
                     {"distance": d, "overlapping": bool(verdict.overlapping), "overlap_value": verdict.value})
    # A sign verdict is binary; steer the search by how close the backend's distance and the overlap
    # test's certificate (a separating gap, or a depth in the shapes' metric) are to disagreeing.
    scale = _scale(A, B)
    margin = verdict.value * _size(A, B) if verdict.overlapping else verdict.plane_gap
    check.targets["sign agreement margin"] = -(d * margin) / scale**2
    return check


def _rigid_motion(backend, example, tol: Tolerances) -> Check:
    (A, B), R, t = example
    before, after = backend.distance(A, B), backend.distance(A.transformed(R, t), B.transformed(R, t))
    bad = _not_a_distance((before, after), tol.rtol * _scale(A, B))
    if bad is not None:
        return bad
    d0, d1 = float(before.distance), float(after.distance)
    return _checked({"distance": (abs(d1 - d0), tol.rtol * _scale(A, B))},
                    {"distance": d0, "moved_distance": d1, "rotation": [_vec(row) for row in R],
                     "translation": _vec(t)})


def _lipschitz(backend, example, tol: Tolerances) -> Check:
    (A, B), step = example
    before, after = backend.distance(A, B), backend.distance(A, B.translated(step))
    bad = _not_a_distance((before, after), tol.rtol * _scale(A, B))
    if bad is not None:
        return bad
    d0, d1 = float(before.distance), float(after.distance)
    length = float(np.linalg.norm(step))
    return _checked({"excess_change": (max(0.0, abs(d1 - d0) - length), tol.rtol * _scale(A, B))},
                    {"distance": d0, "moved_distance": d1, "translation_of_b": _vec(step), "step_m": length})


def _witness(backend, example, tol: Tolerances) -> Check:
    A, B = example
    out = backend.distance(A, B)
    scale = _scale(A, B)
    bad = _not_a_distance((out,), tol.rtol * scale)
    if bad is not None:
        return bad
    d = float(out.distance)
    pa, pb, n = (np.asarray(x, dtype=np.float64).reshape(3) for x in (out.point_a, out.point_b, out.normal))
    on_surface = tol.rtol * scale + _model_error(backend, A, B)
    parts = {
        "gap_vs_distance": (abs(float(np.linalg.norm(pb - pa)) - abs(d)), tol.rtol * scale),
        "point_a_off_surface": (float(surface_residual(A, pa)[0]), on_surface),
        "point_b_off_surface": (float(surface_residual(B, pb)[0]), on_surface),
        "normal_vs_points": (float(np.linalg.norm(pb - pa - d * n)), tol.witness_rtol * scale),
        "normal_not_unit": (scale * abs(float(np.linalg.norm(n)) - 1.0), tol.rtol * scale),
    }
    return _checked(parts, {"distance": d})


_COLLAPSE = {"a": (0,), "b": (1,), "both": (0, 1)}


def _collapse(shape):
    c = 0.5 * (np.asarray(shape.a) + np.asarray(shape.b))
    return ri.Capsule(c, c, shape.radius), ri.Sphere(c, shape.radius)


def _zero_length(backend, example, tol: Tolerances) -> Check:
    (A, B), which = example
    capsules, spheres = [A, B], [A, B]
    for i in _COLLAPSE[which]:
        capsules[i], spheres[i] = _collapse((A, B)[i])
    as_capsule, as_sphere = backend.distance(*capsules), backend.distance(*spheres)
    if any(_is_marker(out) for out in (as_capsule, as_sphere)):
        return _not_a_distance((as_capsule, as_sphere), 0.0)
    allowed = tol.rtol * _scale(A, B) + _model_error(backend, *capsules) + _model_error(backend, *spheres)
    bad = _not_a_distance((as_capsule, as_sphere), allowed)
    if bad is not None:
        return bad
    dc, ds = float(as_capsule.distance), float(as_sphere.distance)
    return _checked({"distance": (abs(dc - ds), allowed)},
                    {"capsule_distance": dc, "sphere_distance": ds, "collapsed": which})


def _vectors(scale: float):
    return st.lists(st.floats(-scale, scale, allow_nan=False), min_size=3, max_size=3).map(np.array)


def _place_near_contact(ab, offset: float):
    """B moved along the line of centres until the support planes of A and B in that direction are
    ``offset`` metres apart: the pair is then within a few centimetres of contact, where sign
    errors live (a cheap placement from the support functions, not from any distance solver)."""
    A, B = ab
    u = bounding_ball(B)[0] - bounding_ball(A)[0]
    norm = float(np.linalg.norm(u))
    u = u / norm if norm > _CONCENTRIC_M else np.array([1.0, 0.0, 0.0])
    gap = -float(support(A, u)[0] + support(B, -u)[0])
    return A, B.translated((offset - gap) * u)


def _near_contact(pair: tuple[str, str]):
    offsets = st.floats(-NEAR_CONTACT_M, NEAR_CONTACT_M, allow_nan=False)
    return st.tuples(pair_strategy(*pair), offsets).map(lambda x: _place_near_contact(*x))


def _strategy(prop: str, pair: tuple[str, str]):
    base = pair_strategy(*pair)
    if prop == "sign":  # half the examples anywhere, half near contact
        return st.one_of(base, _near_contact(pair))
    if prop in ("symmetry", "witness"):
        return base
    if prop == "rigid_motion":
        return st.tuples(base, rotations(), _vectors(RIGID_TRANSLATION_M))
    if prop == "lipschitz":
        return st.tuples(base, _vectors(LIPSCHITZ_STEP_M))
    sides = [s for s, idx in _COLLAPSE.items() if all(pair[i] == "capsule" for i in idx)]
    return st.tuples(base, st.sampled_from(sides))


def _shapes_of(prop: str, example):
    """The (a, b) saved for a counterexample: the drawn pair (collapsed capsules for zero length)."""
    if prop in ("symmetry", "sign", "witness"):
        return example
    if prop == "zero_length_capsule":
        (A, B), which = example
        shapes = [A, B]
        for i in _COLLAPSE[which]:
            shapes[i] = _collapse(shapes[i])[0]
        return tuple(shapes)
    return example[0]


_EVALUATE: dict[str, Callable] = {
    "symmetry": _symmetry,
    "sign": _sign,
    "rigid_motion": _rigid_motion,
    "lipschitz": _lipschitz,
    "witness": _witness,
    "zero_length_capsule": _zero_length,
}


def applies(prop: str, pair: tuple[str, str]) -> bool:
    """Whether a property is checked on a pair type (zero length: pairs with a capsule only)."""
    return prop != "zero_length_capsule" or "capsule" in pair


def evaluate(backend, prop: str, example, tolerances: Tolerances) -> Check:
    """One example's :class:`Check`; an exception from the backend becomes status ``"error"``."""
    try:
        return _EVALUATE[prop](backend, example, tolerances)
    except KnownHang as exc:
        return Check("hung", note=str(exc))
    except Exception as exc:  # the backend under test may raise anything; that is a finding
        return Check("error", note=f"{type(exc).__name__}: {exc}")


# ------------------------------------------------------------------------------------------
# One (property, pair type): search, shrink, save
# ------------------------------------------------------------------------------------------


def default_tolerances(backend_name: str) -> Tolerances:
    """:data:`EXACT_TOLERANCES` for the exact backends, :data:`SOLVER_TOLERANCES` for every other one."""
    return EXACT_TOLERANCES if backend_name in EXACT_BACKENDS else SOLVER_TOLERANCES


def _tolerances(backend_name: str, rtol, witness_rtol) -> Tolerances:
    base = default_tolerances(backend_name)
    return Tolerances(base.rtol if rtol is None else rtol,
                      base.witness_rtol if witness_rtol is None else witness_rtol)


def _derived_seed(seed: int, prop: str, pair: tuple[str, str]) -> int:
    return zlib.crc32(f"{seed}:{prop}:{pair[0]}-{pair[1]}".encode())


def _quiet_settings(**kw):
    return settings(database=None, deadline=None, derandomize=False, print_blob=False,
                    suppress_health_check=list(HealthCheck), **kw)


def _empty_row(backend_name: str, backend, prop: str, pair, tol: Tolerances) -> dict:
    row = dict.fromkeys(COLUMNS, "")
    row.update(backend=backend.name, version=backend.version, property=prop, pair=f"{pair[0]}-{pair[1]}",
               passed=pd.NA, max_violation=np.nan, tolerance=np.nan, ratio=np.nan, examples=0, checked=0,
               violations=0, skipped=0, exempt=0, errors=0, hung=0, counterexample_violation=np.nan, rtol=tol.rtol,
               witness_rtol=tol.witness_rtol)
    return row


def check_property(backend_name: str, prop: str, pair: tuple[str, str], budget: int = DEFAULT_BUDGET,
                   seed: int = 0, rtol: float | None = None, witness_rtol: float | None = None,
                   save: bool = True, found_dir=None, backend=None) -> dict:
    """Check one property on one pair type; the row of :func:`run_properties`' table.

    Parameters
    ----------
    backend_name : str
        A built-in name or ``package.module:factory``.
    prop : str
        One of :data:`PROPERTIES`.
    pair : (str, str)
        Shape kinds.
    budget : int
        Hypothesis examples of the search (the shrink gets at most as many again).
    seed : int
    rtol, witness_rtol : float, optional
        See :class:`Tolerances`; defaults from :func:`default_tolerances`.
    save : bool
        Save a failing property's minimal counterexample under ``found_dir`` (default ``cases/found``).
    backend : Backend, optional
        An already built backend (else ``get_backend(backend_name)``).

    Returns
    -------
    row : dict
        Keys :data:`COLUMNS`.
    """
    if prop not in PROPERTIES:
        raise ValueError(f"prop: unknown property {prop!r}; known: {', '.join(PROPERTIES)}")
    pair = _check_pairs([pair])[0]
    if not applies(prop, pair):
        raise ValueError(f"pair: {prop} applies to pair types with a capsule, got {pair[0]}-{pair[1]}")
    backend = backend if backend is not None else get_backend(backend_name)
    tol = _tolerances(backend_name, rtol, witness_rtol)
    row = _empty_row(backend_name, backend, prop, pair, tol)
    missing = [p for p in (pair, pair[::-1]) if not backend.supports(*p)]
    if missing and (prop == "symmetry" or pair in missing):
        row.update(status="unsupported", note=f"{backend.name} does not support {missing[0][0]}-{missing[0][1]}")
        return row
    tally = _Tally()
    strategy = _strategy(prop, pair)
    sub_seed = _derived_seed(seed, prop, pair)

    @_quiet_settings(max_examples=budget, phases=[Phase.generate, Phase.target])
    @hypothesis_seed(sub_seed)
    @given(strategy)
    def search(example):
        check = evaluate(backend, prop, example, tol)
        tally.record(check, example)
        if check.status == "checked":
            _steer(check)

    with source_independent_draws():
        search()
        row.update(tally.counts)
        _apply_verdict(row, tally)
        if save:
            _save_findings(row, backend, prop, pair, strategy, tally, tol, budget, sub_seed, found_dir)
    return row


class _Tally:
    """What a property search saw: counts per status, the worst checked example, the first error."""

    _COUNT_KEY = {"checked": "checked", "skipped": "skipped", "exempt": "exempt", "error": "errors", "hung": "hung"}

    def __init__(self):
        self.counts = dict.fromkeys(("examples", "checked", "violations", "skipped", "exempt", "errors", "hung"), 0)
        self.worst = {"ratio": -1.0, "check": None, "example": None}
        self.first_error = None
        self.first_skip = ""

    def record(self, check, example) -> None:
        self.counts["examples"] += 1
        self.counts[self._COUNT_KEY[check.status]] += 1
        if check.status == "error" and self.first_error is None:
            self.first_error = (check, example)
        if check.status == "skipped" and not self.first_skip:
            self.first_skip = check.note
        if check.status != "checked":
            return
        if check.ratio > 1.0:
            self.counts["violations"] += 1
        if check.ratio > self.worst["ratio"]:
            self.worst.update(ratio=check.ratio, check=check, example=example)

    @property
    def failed(self) -> bool:
        return self.worst["ratio"] > 1.0


def _steer(check) -> None:
    """Hypothesis targets of a checked example: one per component, so each is searched."""
    for component, ratio in check.ratios.items():
        score = np.log10(ratio + _TARGET_FLOOR) if np.isfinite(ratio) else _TARGET_CAP
        target(float(score), label=f"log10 {component} violation/tolerance")
    for label, value in check.targets.items():
        if np.isfinite(value):
            target(float(value), label=label)


def _apply_verdict(row: dict, tally: _Tally) -> None:
    """Status, pass flag, worst violation and notes of a finished search."""
    counts, worst = tally.counts, tally.worst
    notes = []
    if tally.first_error is not None:
        notes.append(f"backend raised: {tally.first_error[0].note}")
    if tally.first_skip:
        notes.append(f"skipped e.g. {tally.first_skip}")
    if worst["check"] is not None:
        c = worst["check"]
        row.update(max_violation=c.violation, tolerance=c.tolerance, ratio=worst["ratio"], component=c.component)
    if counts["hung"]:
        notes.append(f"{counts['hung']} example(s) not checked: a query on them never returned")
    if counts["errors"]:
        row.update(status="error", passed=False)
    elif counts["hung"] and not tally.failed:
        row.update(status="hung", passed=False)
    elif worst["check"] is None:
        row.update(status="no data")
    else:
        row.update(status="fail" if tally.failed else "pass", passed=not tally.failed)
    row["note"] = "; ".join(notes)


def _save_findings(row, backend, prop, pair, strategy, tally: _Tally, tol, budget, sub_seed, found_dir) -> None:
    """Save the shrunk counterexample of a failed search, or the first example a backend raised on."""
    if tally.failed:
        path, minimal = _save_minimal(backend, prop, pair, strategy, tally.worst, tol, budget, sub_seed,
                                      tally.counts, found_dir)
        row.update(counterexample=str(path), counterexample_violation=minimal.violation)
        if minimal.ratio > tally.worst["ratio"]:  # the shrink met a worse example than the search
            row.update(max_violation=minimal.violation, tolerance=minimal.tolerance, ratio=minimal.ratio,
                       component=minimal.component)
    elif tally.counts["errors"]:
        check, example = tally.first_error
        a, b = _shapes_of(prop, example)
        path = save_found_case(backend.name, backend.version, pair, f"property {prop}: backend raised", a, b,
                               _record({"kind": "property", "property": prop, "error": check.note}), found_dir)
        row.update(counterexample=str(path))


def _save_minimal(backend, prop, pair, strategy, worst, tol, budget, sub_seed, counts, found_dir):
    threshold = max(1.0, SHRINK_FRACTION * worst["ratio"])

    def violates(example) -> bool:
        return evaluate(backend, prop, example, tol).ratio >= threshold

    try:
        example = find(strategy, violates, settings=_quiet_settings(max_examples=budget),
                       random=random.Random(sub_seed))
    except NoSuchExample:
        example = worst["example"]
    minimal = evaluate(backend, prop, example, tol)
    if minimal.status != "checked":  # the shrunk example must still be a counterexample
        example = worst["example"]
        minimal = evaluate(backend, prop, example, tol)
    a, b = _shapes_of(prop, example)
    record = {"kind": "property", "property": prop, "component": minimal.component,
              "violation": minimal.violation, "tolerance": minimal.tolerance, "rtol": tol.rtol,
              "witness_rtol": tol.witness_rtol, "worst_violation_seen": worst["check"].violation,
              "examples": counts["examples"], **minimal.detail}
    path = save_found_case(backend.name, backend.version, pair, f"property {prop}: minimal counterexample", a, b,
                           _record(record), found_dir)
    return path, minimal


# ------------------------------------------------------------------------------------------
# The table
# ------------------------------------------------------------------------------------------


def _check_pairs(pairs) -> list[tuple[str, str]]:
    if pairs is None:
        return list(ri.PAIR_KINDS)
    out = []
    for i, p in enumerate(pairs):
        try:
            kinds = tuple(p.split("-")) if isinstance(p, str) else tuple(p)
        except TypeError:
            raise ValueError(f"pairs[{i}]: expected 'kind_a-kind_b' or (kind_a, kind_b), got {p!r}") from None
        if isinstance(p, str) and len(kinds) != 2:  # kind names contain "_", never "-"
            raise ValueError(f"pairs[{i}]: expected 'kind_a-kind_b', got {p!r}")
        if len(kinds) != 2 or any(k not in SHAPE_KINDS for k in kinds):
            raise ValueError(f"pairs[{i}]: expected two of {', '.join(SHAPE_KINDS)}, got {p!r}")
        out.append(kinds)
    return out


def _check_properties(properties) -> list[str]:
    if properties is None:
        return list(PROPERTIES)
    props = [properties] if isinstance(properties, str) else list(properties)
    for i, p in enumerate(props):
        if p not in PROPERTIES:
            raise ValueError(f"properties[{i}]: unknown property {p!r}; known: {', '.join(PROPERTIES)}")
    return props


def _failed_row(task: dict, backend, status: str, note: str, path: str = "") -> dict:
    tol = _tolerances(task["backend_name"], task["rtol"], task["witness_rtol"])
    row = _empty_row(task["backend_name"], backend, task["prop"], task["pair"], tol)
    row.update(status=status, passed=False, examples=np.nan, checked=np.nan, violations=np.nan, skipped=np.nan,
               exempt=np.nan,
               errors=np.nan, hung=np.nan, counterexample=path, note=note)
    return row


def run_properties(backend_name: str, budget: int = DEFAULT_BUDGET, seed: int = 0,
                   pairs: Iterable | None = None, found_dir=None, *, properties: Iterable[str] | None = None,
                   rtol: float | None = None, witness_rtol: float | None = None, save: bool = True,
                   isolate: bool = True, call_timeout_s: float = DEFAULT_CALL_TIMEOUT_S,
                   warm_up_timeout_s: float = WARM_UP_TIMEOUT_S, progress: bool = False) -> pd.DataFrame:
    """Property conformance of one backend: one row per property x pair type.

    Parameters
    ----------
    backend_name : str
        A built-in name (``"fcl"``, ``"coal-hull@fine"``, ...) or ``package.module:factory``.
    budget : int
        Hypothesis examples per property and pair type.
    seed : int
        Makes the run reproducible (each property and pair type derives its own seed from it).
    pairs : iterable of (str, str) or "kind_a-kind_b", optional
        Pair types (default :data:`reference_impl.PAIR_KINDS`).
    found_dir : path, optional
        Where counterexamples go (default ``cases/found``).
    properties : iterable of str, optional
        A subset of :data:`PROPERTIES` (default all).
    rtol, witness_rtol : float, optional
        Relative tolerances of distances and of directions (see :class:`Tolerances`; defaults
        from :func:`default_tolerances` of the backend).
    save : bool
        Save each failing property's minimal counterexample.
    isolate : bool
        Run the checks in a watched worker process (see the module docstring); False runs them in
        this process, with no protection against a query that never returns. The worker is forked
        where the platform allows it (it then inherits compiled kernels and imported user modules);
        elsewhere it is spawned, which needs the usual ``if __name__ == "__main__":`` guard in scripts.
    call_timeout_s : float
        With ``isolate``, a single backend query running longer than this is reported as hung.
    warm_up_timeout_s : float
        With ``isolate``, the same for the warm-up queries of each pair type.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    table : DataFrame
        Columns :data:`COLUMNS`: ``property``, ``pair``, ``status`` (``pass``, ``fail``, ``error``,
        ``unsupported``, ``no data``, ``hung``, ``crashed``), ``passed`` (NA when not judged),
        ``max_violation`` and ``tolerance`` (metres, of the example with the largest
        violation/tolerance ``ratio``; ``component`` names the part of the property), ``examples``
        drawn, of which ``checked`` (``violations`` of them beyond the tolerance), ``skipped``
        (marker outcomes), ``exempt`` (property not applicable), ``errors`` (the backend raised) and
        ``hung`` (a query never returned),
        ``counterexample`` (file written, or ""), ``counterexample_violation`` (of the minimal one).
    """
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
        raise ValueError(f"budget: expected a positive integer, got {budget!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
    _tolerances(backend_name, rtol, witness_rtol)  # validates both
    check_call_timeout(call_timeout_s)
    pair_list = _check_pairs(pairs)
    props = _check_properties(properties)
    backend = get_backend(backend_name)  # fails early on an unknown or unavailable backend
    found = None if found_dir is None else str(found_dir)
    tasks = [{"backend_name": backend_name, "prop": prop, "pair": pair, "budget": budget, "seed": seed,
              "rtol": rtol, "witness_rtol": witness_rtol, "save": save, "found_dir": found}
             for pair, prop in itertools.product(pair_list, props) if applies(prop, pair)]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), desc=f"properties {backend_name}", unit="check", dynamic_ncols=True)
    rows = []
    watchdog = Watchdog(call_timeout_s, warm_up_timeout_s) if isolate else None
    known_hangs: list = []  # inputs on which a query never returned, avoided by later checks
    try:
        for task in tasks:
            if watchdog is None:
                rows.append(check_property(**task, backend=backend))
            else:
                rows.append(_watched_row(watchdog, task, backend, call_timeout_s, known_hangs))
            if bar is not None:
                bar.update(1)
    finally:
        if watchdog is not None:
            watchdog.close()
        if bar is not None:
            bar.close()
    table = pd.DataFrame(rows, columns=COLUMNS)
    table["passed"] = table["passed"].astype("boolean")
    return table


def _watched_row(watchdog: Watchdog, task: dict, backend, call_timeout_s: float, known_hangs: list) -> dict:
    """Run one check in the watched worker; a hung query is added to ``known_hangs`` and the check
    is run again without it (the seeded search repeats itself exactly), at most
    :data:`MAX_HANGS_PER_CHECK` times."""
    pair = tuple(task["pair"])
    saved = ""
    for _ in range(MAX_HANGS_PER_CHECK + 1):
        status, payload = watchdog.run(task["backend_name"], pair, check_property, task, known_hangs)
        if status == "ok":
            if saved and not payload["counterexample"]:
                payload["counterexample"] = saved
            return payload
        if status == "error":
            return _failed_row(task, backend, "error", f"the check raised: {payload}")
        if status == "crashed":
            return _failed_row(task, backend, "crashed", f"the worker process died (exit code {payload}) "
                                                         "inside the backend")
        if payload is None:  # the input could not be read back: nothing to avoid on a rerun
            return _failed_row(task, backend, "hung", f"a {backend.name} query did not return within "
                                                      f"{call_timeout_s:g} s")
        known_hangs.append(payload)
        if task["save"]:
            saved = _save_hang(backend, task, payload, call_timeout_s) or saved
    return _failed_row(task, backend, "hung", f"{MAX_HANGS_PER_CHECK + 1} {backend.name} queries did not return "
                                              f"within {call_timeout_s:g} s; last: {payload[0]!r} vs {payload[1]!r}",
                       saved)


def _save_hang(backend, task: dict, shapes, call_timeout_s: float) -> str:
    """Save a query that never returned as a regression case of its pair type."""
    A, B = shapes
    pair = tuple(task["pair"])
    swapped = (A.kind, B.kind) != pair
    if swapped:  # the d(B, A) call of the symmetry property: saved in the family's order
        A, B = B, A
    if (A.kind, B.kind) != pair:  # the sphere of the zero-length property: not a case of this family
        return ""
    return str(save_found_case(backend.name, backend.version, pair, f"property {task['prop']}: query did not return",
                               A, B, _record({"kind": "property", "property": task["prop"],
                                              "hung_after_s": call_timeout_s, "hung_on_swapped_call": swapped}),
                               task["found_dir"]))


#: Statuses that count as a failed property in :func:`conformance_summary`.
FAILING_STATUSES = ("fail", "error", "hung", "crashed")


def conformance_summary(table: pd.DataFrame) -> dict:
    """Counts of a :func:`run_properties` table and a property x pair type grid of statuses.

    Parameters
    ----------
    table : DataFrame
        Output of :func:`run_properties`.

    Returns
    -------
    summary : dict
        ``passed``, ``failed`` (statuses in :data:`FAILING_STATUSES`) and ``not_judged``
        (``unsupported``, ``no data``) rows; ``by_property``: for each property, those three counts;
        ``grid``: ``{property: {pair: status}}``.
    """
    missing = [c for c in ("property", "pair", "status") if c not in table.columns]
    if missing:
        raise ValueError(f"table: missing columns {missing} (expected the output of run_properties)")

    def counts(frame) -> dict:
        failed = int(frame.status.isin(FAILING_STATUSES).sum())
        passed = int((frame.status == "pass").sum())
        return {"passed": passed, "failed": failed, "not_judged": len(frame) - passed - failed}

    grid: dict = {}
    for prop, pair, status in zip(table.property, table.pair, table.status, strict=True):
        grid.setdefault(prop, {})[pair] = status
    return {**counts(table), "by_property": {p: counts(g) for p, g in table.groupby("property", sort=False)},
            "grid": grid}
