"""The property runner (scabench.verify.properties) and its independent overlap test (scabench.verify.overlap).

- the exact reference passes every property on every pair type;
- a peer's known asymmetry (FCL's signed GJK/EPA path on capsule-ellipsoid) is detected, and the
  minimal counterexample is saved as a regression case that loads and still fails;
- marker outcomes are skipped and counted, never read as 0; a backend that raises, returns NaN,
  never returns or kills its process is reported, and the run goes on;
- the overlap test agrees with the exact sign and certifies its answers.
"""

from __future__ import annotations

import functools
import json
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings

import reference_impl as ri
from scabench.backends import BackendUnavailable, get_backend
from scabench.backends.base import NoSignedDistance
from scabench.cli import main
from scabench.geometry import quaternion_to_matrix
from scabench.verify.cases import load_family
from scabench.verify.overlap import implicit, overlap, support, surface_residual
from scabench.verify.properties import (
    COLUMNS,
    EXACT_TOLERANCES,
    PROPERTIES,
    SOLVER_TOLERANCES,
    Tolerances,
    applies,
    check_property,
    conformance_summary,
    evaluate,
    run_properties,
)
from scabench.verify.strategies import pairs

#: Examples per property and pair type for the reference (10 pair types, 54 checks; about 10 s).
REFERENCE_BUDGET = 10
#: Examples for the FCL asymmetry search on capsule-ellipsoid. Measured on 2026-12-12 at budget 40
#: (3 queries hung each time): seed 0 finds 1.5e-5 m, seed 1 3e-6 m, seed 2 3.1e-4 m;
#: the search is seeded (and a hung query is avoided on the rerun), so the run is reproducible.
FCL_BUDGET = 40
FCL_SEED = 2
#: FCL's GJK/EPA does not return on concentric equal spheres and similar pairs (the first example
#: hypothesis draws); the watchdog abandons such a query after this long (seconds).
FCL_CALL_TIMEOUT_S = 1.0
#: The same for coal on ellipsoid-ellipsoid (measured: 4.1e-4 m at budget 50, seed 4).
COAL_BUDGET = 50
COAL_SEED = 4
#: Asymmetries of up to ~5e-4 m (FCL, ellipsoid-capsule) and ~7e-5 m (coal,
#: ellipsoid-ellipsoid); the search must find at least this, twice the solver tolerance (1e-5 m).
PEER_ASYMMETRY_M = 2e-5
#: Budget of the tests with a fake backend.
SMALL_BUDGET = 10
#: A watched call that has not returned after this long is hung (seconds; short for the test).
TEST_CALL_TIMEOUT_S = 1.0
#: How long the fake backend sleeps when it "hangs" (seconds).
HANG_S = 60.0
#: Sign agreement of the overlap test is checked beyond this gap (metres).
SIGN_GATE_M = 1e-6
#: Exact witness points lie on the surfaces to rounding.
ON_SURFACE_M = 1e-12
OVERLAP_EXAMPLES = 40
OVERLAP_PAIRS = list(ri.PAIR_KINDS)


def _available(name: str):
    try:
        return get_backend(name)
    except BackendUnavailable as exc:
        pytest.skip(str(exc))


def _counterexample(path: str, label_prefix: str):
    family = load_family(path)
    found = [c for c in family.special if c.case_id.rsplit("/", 1)[-1].startswith(label_prefix)]
    assert found, f"{path} has no case labelled {label_prefix!r}"
    return found[0]


# -- the reference passes everything ------------------------------------------------------------


def test_the_reference_passes_every_property(tmp_path):
    table = run_properties("reference", budget=REFERENCE_BUDGET, seed=0, found_dir=tmp_path, isolate=False)
    assert list(table.columns) == COLUMNS
    expected = [(p, f"{a}-{b}") for a, b in ri.PAIR_KINDS for p in PROPERTIES if applies(p, (a, b))]
    assert list(zip(table.property, table.pair, strict=True)) == expected
    failing = table[table.status != "pass"]
    assert failing.empty, "\n" + failing[["property", "pair", "status", "max_violation", "tolerance", "component",
                                           "counterexample", "note"]].to_string()
    assert table.passed.all()
    assert (table.examples == REFERENCE_BUDGET).all()
    assert (table.errors == 0).all() and (table.skipped == 0).all()
    assert (table.checked + table.exempt == table.examples).all()
    assert (table.max_violation <= table.tolerance).all()
    assert (table.rtol == EXACT_TOLERANCES.rtol).all()
    assert not any(tmp_path.iterdir()), "nothing is saved when every property passes"


# -- a peer's known asymmetry ---------------------------------------------------------------------


def test_fcl_signed_path_asymmetry_is_detected_and_saved(tmp_path):
    _available("fcl")
    table = run_properties("fcl", budget=FCL_BUDGET, seed=FCL_SEED, pairs=[("capsule", "ellipsoid")],
                           properties=["symmetry"], found_dir=tmp_path, call_timeout_s=FCL_CALL_TIMEOUT_S)
    row = table.iloc[0]
    # the queries FCL never returned from were skipped, counted and saved, not read as numbers
    assert row.hung > 0 and "never returned" in row.note
    assert not row.passed, row.to_dict()
    hung = _counterexample(row.counterexample, "property symmetry: query did not return")
    assert hung.extra["hung_after_s"] == FCL_CALL_TIMEOUT_S
    if row.status == "hung":
        # FCL's answers depend on the process's query history (tests/backends/test_fcl_history.py), so
        # the search path, and whether this budget reaches the asymmetry before the hangs stop it, can
        # change from run to run; the asymmetry itself is shown on a fixed pair below.
        return
    assert row.status == "fail", row.to_dict()
    assert row.tolerance == pytest.approx(SOLVER_TOLERANCES.rtol, rel=1e-12, abs=0)  # shapes under 1 m
    assert row.max_violation > PEER_ASYMMETRY_M
    assert row.component == "distance"
    assert row.counterexample_violation > row.tolerance
    # the minimal counterexample is a regression case: it loads and still shows the asymmetry
    case = _counterexample(row.counterexample, "property symmetry: minimal")
    assert case.extra["property"] == "symmetry" and case.extra["backend"] == "fcl"
    again = evaluate(get_backend("fcl"), "symmetry", (case.a, case.b), SOLVER_TOLERANCES)
    assert again.violation == pytest.approx(case.extra["violation"], rel=1e-3, abs=0)
    assert again.ratio > 1.0


def test_fcl_signed_path_asymmetry_on_a_pair_the_runner_found():
    """The minimal counterexample of a seed-2 run (python-fcl 0.7.0.11): d(A, B) = 0.268045 m,
    d(B, A) = 0.268353 m."""
    _available("fcl")
    capsule = ri.Capsule([0.0, 0.07847611026381855, 0.18311092394890996],
                         [0.0, -0.07847611026381855, -0.18311092394890996], 0.25)
    rotation = [[-0.9999999999999996, 0.0, 0.0], [0.0, 2.220446049250313e-16, 0.9999999999999998],
                [0.0, 0.9999999999999998, 2.220446049250313e-16]]
    ellipsoid = ri.Ellipsoid([0.3671875, 0.59375, 0.5], rotation, [0.20703125, 0.171875, 0.1875])
    check = evaluate(get_backend("fcl"), "symmetry", (capsule, ellipsoid), SOLVER_TOLERANCES)
    assert check.violation > 10 * PEER_ASYMMETRY_M and check.ratio > 1.0 and check.component == "distance"


def test_coal_ellipsoid_asymmetry_is_detected(tmp_path):
    _available("coal")
    table = run_properties("coal", budget=COAL_BUDGET, seed=COAL_SEED, pairs=[("ellipsoid", "ellipsoid")],
                           properties=["symmetry"], found_dir=tmp_path, isolate=False)
    row = table.iloc[0]
    assert row.status == "fail" and row.component == "distance", row.to_dict()
    assert row.max_violation > PEER_ASYMMETRY_M
    case = _counterexample(row.counterexample, "property symmetry: minimal")
    assert evaluate(get_backend("coal"), "symmetry", (case.a, case.b), SOLVER_TOLERANCES).ratio > 1.0


def test_unsupported_pairs_are_reported_not_skipped_silently(tmp_path):
    _available("fcl")
    table = run_properties("fcl", budget=SMALL_BUDGET, seed=0, pairs=["sphere-elliptical_capsule"],
                           properties=["symmetry", "sign"], found_dir=tmp_path, isolate=False)
    assert list(table.status) == ["unsupported", "unsupported"]
    assert table.passed.isna().all() and (table.examples == 0).all()
    assert table.note.str.contains("elliptical_capsule").all()


# -- fake backends: markers, exceptions, NaN, hangs, crashes --------------------------------------


class ReferenceWithout:
    """The reference, except that it answers NoSignedDistance for penetrating pairs."""

    name = "reference-no-penetration"
    version = "test"

    def supports(self, kind_a, kind_b):
        return True

    def distance(self, A, B):
        res = ri.signed_distance(A, B)
        if res.distance < 0:
            return NoSignedDistance("penetration not modelled (test)", "bvh_penetration", 0.0, self.name)
        return res


class Misbehaving:
    """A backend that raises, returns NaN, sleeps or exits on concentric spheres, else the reference."""

    version = "test"

    def __init__(self, mode: str):
        self.mode = mode
        self.name = f"misbehaving-{mode}"

    def supports(self, kind_a, kind_b):
        return True

    def distance(self, A, B):
        res = ri.signed_distance(A, B)
        if float(np.linalg.norm(A.center - B.center)) > 0.0:
            return res
        if self.mode == "raise":
            raise ZeroDivisionError("float division by zero (test)")
        if self.mode == "nan":
            return ri.DistanceResult(float("nan"), res.point_a, res.point_b, res.normal)
        if self.mode == "hang":
            time.sleep(HANG_S)
        if self.mode == "exit":
            os._exit(3)
        return res


make_reference_without_penetration = ReferenceWithout
make_raising = functools.partial(Misbehaving, "raise")
make_nan = functools.partial(Misbehaving, "nan")
make_hanging = functools.partial(Misbehaving, "hang")
make_exiting = functools.partial(Misbehaving, "exit")


HERE = __name__  # importable by this name in the watched worker: pytest put its root on sys.path


def test_marker_outcomes_are_skipped_and_counted_never_zero(tmp_path):
    table = run_properties(f"{HERE}:make_reference_without_penetration", budget=REFERENCE_BUDGET, seed=0,
                           pairs=[("sphere", "capsule")], properties=["symmetry", "sign", "witness"],
                           found_dir=tmp_path, isolate=False)
    assert (table.skipped > 0).all(), table.to_string()
    assert (table.checked + table.skipped + table.exempt == table.examples).all()
    assert (table.status == "pass").all(), table.to_string()  # a marker is not a 0 that fails the sign
    assert table.note.str.contains("NoSignedDistance").all()


@pytest.mark.parametrize(("factory", "message"), [("make_raising", "ZeroDivisionError"), ("make_nan", "non-finite")])
def test_a_backend_that_raises_or_returns_nan_is_an_error(tmp_path, factory, message):
    # the first example hypothesis draws has both shapes at the origin; a user backend's NaN is
    # refused by the registry's validating wrapper, which raises
    table = run_properties(f"{HERE}:{factory}", budget=SMALL_BUDGET, seed=0, pairs=[("sphere", "sphere")],
                           properties=["lipschitz"], found_dir=tmp_path, isolate=False)
    row = table.iloc[0]
    assert row.status == "error" and not row.passed, row.to_dict()
    assert row.errors > 0 and message in row.note
    case = _counterexample(row.counterexample, "property lipschitz: backend raised")
    assert message in case.extra["error"]


def test_a_non_finite_distance_is_an_infinite_violation(tmp_path):
    table_row = check_property("misbehaving-nan", "lipschitz", ("sphere", "sphere"), SMALL_BUDGET, seed=0,
                               found_dir=tmp_path, backend=Misbehaving("nan"))
    assert table_row["status"] == "fail" and table_row["component"] == "non_finite_distance"
    assert table_row["max_violation"] == np.inf
    # the saved record keeps the non-finite numbers as text, so the case file still loads
    case = _counterexample(table_row["counterexample"], "property lipschitz: minimal")
    assert case.extra["violation"] == "inf"


def test_a_query_that_never_returns_is_reported_and_the_run_goes_on(tmp_path):
    started = time.monotonic()
    table = run_properties(f"{HERE}:make_hanging", budget=SMALL_BUDGET, seed=0, pairs=[("sphere", "sphere")],
                           properties=["symmetry", "lipschitz"], found_dir=tmp_path,
                           call_timeout_s=TEST_CALL_TIMEOUT_S)
    assert time.monotonic() - started < HANG_S, "the hung worker was not abandoned"
    assert list(table.status) == ["hung", "hung"]
    assert not table.passed.any()
    case = _counterexample(table.counterexample.iloc[0], "property symmetry: query did not return")
    assert np.array_equal(case.a.center, case.b.center)  # the concentric spheres it hung on


def test_a_backend_that_kills_its_process_is_reported(tmp_path):
    table = run_properties(f"{HERE}:make_exiting", budget=SMALL_BUDGET, seed=0, pairs=[("sphere", "sphere")],
                           properties=["witness"], found_dir=tmp_path)
    assert list(table.status) == ["crashed"]
    assert "exit code 3" in table.note.iloc[0]


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"budget": 0}, "budget"),
    ({"seed": -1}, "seed"),
    ({"pairs": ["sphere-cube"]}, "pairs[0]"),
    ({"pairs": [("sphere",)]}, "pairs[0]"),
    ({"properties": ["convexity"]}, "properties[0]"),
    ({"rtol": -1.0}, "rtol"),
    ({"witness_rtol": float("nan")}, "witness_rtol"),
    ({"call_timeout_s": 0}, "call_timeout_s"),
])
def test_bad_arguments_name_the_field(kwargs, field):
    args = {"budget": SMALL_BUDGET, "seed": 0, **kwargs}
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        run_properties("reference", **args)


def test_tolerances_validate():
    with pytest.raises(ValueError, match="rtol"):
        Tolerances(0.0, 1e-6)
    assert EXACT_TOLERANCES.rtol < SOLVER_TOLERANCES.rtol
    assert EXACT_TOLERANCES.rtol <= EXACT_TOLERANCES.witness_rtol


# -- the command line -----------------------------------------------------------------------------

REPO_ROOT = Path(__file__).resolve().parents[2]
NAIVE = "examples.naive_backend:make_backend"
CLI_BUDGET = 8


def test_cli_passes_a_conforming_backend_and_fails_a_broken_one(tmp_path, capsys, monkeypatch):
    found = tmp_path / "found"
    code = main(["properties", "--backend", "reference", "--pair", "sphere-capsule", "--budget", str(CLI_BUDGET),
                 "--out", str(tmp_path / "reference"), "--found-dir", str(found), "--no-progress", "--in-process"])
    assert code == 0
    table = pd.read_csv(tmp_path / "reference" / "properties.csv")
    assert set(table.property) == set(PROPERTIES) and (table.status == "pass").all(), table.to_string()
    assert (table.violations == 0).all() and (table.checked > 0).all()
    written = json.loads((tmp_path / "reference" / "properties.json").read_text())
    assert written["summary"]["passed"] == len(PROPERTIES) and written["summary"]["failed"] == 0
    assert f"{len(PROPERTIES)} passed, 0 failed" in capsys.readouterr().out
    assert not found.exists(), "nothing is saved when every property passes"

    # the naive example (sphere chains, bounding spheres) through the default, watched path
    monkeypatch.syspath_prepend(str(REPO_ROOT))
    code = main(["properties", "--backend", NAIVE, "--pair", "capsule-ellipsoid", "--property", "witness", "symmetry",
                 "--budget", str(CLI_BUDGET), "--out", str(tmp_path / "naive"), "--found-dir", str(found),
                 "--no-progress"])
    assert code == 1, "a failing property is a failing exit status"
    table = pd.read_csv(tmp_path / "naive" / "properties.csv").set_index("property")
    assert table.loc["witness", "status"] == "fail" and table.loc["symmetry", "status"] == "pass"
    assert 0 < table.loc["witness", "violations"] <= table.loc["witness", "checked"]
    assert table.loc["witness", "max_violation"] > table.loc["witness", "tolerance"]
    case = _counterexample(table.loc["witness", "counterexample"], "property witness: minimal")
    assert case.extra["backend"] == "naive-spheres"
    printed = capsys.readouterr().out
    assert "1 passed, 1 failed" in printed and Path(table.loc["witness", "counterexample"]).name in printed


def test_cli_rejects_a_bad_pair_and_an_unknown_backend(capsys):
    assert main(["properties", "--backend", "reference", "--pair", "sphere-cube", "--no-progress"]) == 2
    assert "--pair sphere-cube" in capsys.readouterr().err
    assert main(["properties", "--backend", "no-such-backend", "--no-progress"]) == 2
    assert "--backend no-such-backend: name: unknown backend" in capsys.readouterr().err


def test_conformance_summary_counts_and_grid():
    table = pd.DataFrame({"property": ["symmetry", "symmetry", "sign"], "pair": ["a-b", "c-d", "a-b"],
                          "status": ["pass", "unsupported", "hung"]})
    summary = conformance_summary(table)
    assert (summary["passed"], summary["failed"], summary["not_judged"]) == (1, 1, 1)
    assert summary["grid"] == {"symmetry": {"a-b": "pass", "c-d": "unsupported"}, "sign": {"a-b": "hung"}}
    assert summary["by_property"]["sign"] == {"passed": 0, "failed": 1, "not_judged": 0}
    with pytest.raises(ValueError, match="status"):
        conformance_summary(table.drop(columns="status"))


# -- the overlap test -----------------------------------------------------------------------------


@pytest.mark.parametrize("kinds", OVERLAP_PAIRS, ids=["-".join(k) for k in OVERLAP_PAIRS])
def test_overlap_test_agrees_with_the_exact_sign_and_certifies(kinds):
    @settings(max_examples=OVERLAP_EXAMPLES, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(pairs(*kinds))
    def check(ab):
        A, B = ab
        exact = ri.signed_distance(A, B)
        if not np.isfinite(exact.distance) or abs(exact.distance) <= SIGN_GATE_M:
            return
        verdict = overlap(A, B)
        assert verdict.decided, f"undecided at d = {exact.distance!r}"
        assert verdict.overlapping == (exact.distance < 0)
        if verdict.overlapping:  # certificate: a point inside both
            assert max(implicit(A, verdict.point)[0], implicit(B, verdict.point)[0]) < 0
        else:  # certificate: a separating plane; its gap is a lower bound of the distance
            assert 0 < verdict.plane_gap <= exact.distance + SIGN_GATE_M

    check()


def test_implicit_functions_and_surface_residuals():
    q = np.array([0.9, 0.1, -0.3, 0.2])
    R = quaternion_to_matrix(q / np.linalg.norm(q))
    shapes = [ri.Sphere([0.1, 0.2, 0.3], 0.2), ri.Capsule([0, 0, 0], [0.4, 0, 0], 0.1),
              ri.Ellipsoid([0.1, 0, 0], R, [0.1, 0.2, 0.3]),
              ri.EllipticalCapsule([0, 0.1, 0], R, [0.1, 0.2, 0.3], 0.5)]
    rng = np.random.default_rng(7)
    u = rng.normal(size=(50, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    for shape in shapes:
        # the support point in direction u is on the surface: phi = 0, residual 0
        points = _support_points(shape, u)
        assert np.max(np.abs(implicit(shape, points))) < ON_SURFACE_M
        assert np.all(surface_residual(shape, points) < ON_SURFACE_M)
        # and the support function is the support points' projection
        assert np.allclose(support(shape, u), np.sum(points * u, axis=1), rtol=0, atol=ON_SURFACE_M)
    sphere, capsule = shapes[:2]
    # exact for spheres and capsules: a point 3 cm outside / 4 cm inside
    assert surface_residual(sphere, [0.1, 0.2, 0.53])[0] == pytest.approx(0.03, rel=0, abs=1e-15)
    assert surface_residual(capsule, [0.2, 0.06, 0.0])[0] == pytest.approx(0.04, rel=0, abs=1e-15)
    assert implicit(capsule, [0.2, 0.0, 0.0])[0] == -1.0
    with pytest.raises(ValueError, match="x"):
        implicit(sphere, np.zeros((2, 2)))


def _support_points(shape, u):
    """Support points of a shape in directions u (N, 3), computed from its parameters."""
    if shape.kind == "sphere":
        return shape.center + shape.radius * u
    if shape.kind == "capsule":
        ends = np.where((u @ (shape.b - shape.a))[:, None] >= 0, shape.b, shape.a)
        return ends + shape.radius * u
    R, D = shape.rotation, np.diag(shape.semi_axes)
    local = u @ R
    p = (local * shape.semi_axes**2) / np.linalg.norm(local @ D, axis=1, keepdims=True)
    if shape.kind == "elliptical_capsule":
        p[:, 2] += shape.half_length * np.sign(local[:, 2])
    return shape.center + p @ R.T
