"""The accuracy runner: per-case rows, the summary, executors (local pool and Dask), resume, bad case
files, and the inscribed-hull bound.

Small families are written to a temporary folder so the tests stay fast and independent of the
embedded ``cases/families``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, assume, given, settings

import reference_impl as ri
from scabench.backends import BackendUnavailable, get_backend
from scabench.backends.tessellation import tessellate
from scabench.runs.units import Unit, run_units, unit_paths
from scabench.verify.accuracy import TIMING_COLUMNS, accuracy_unit, accuracy_units, summarize
from scabench.verify.cases import load_family
from scabench.verify.overlap import bounding_ball, surface_residual
from scabench.verify.strategies import pairs

#: Generated pairs per distance category in the small families (5 categories).
PER_CATEGORY = 2
#: Expected columns of an accuracy unit, in order.
EXPECTED_COLUMNS = [
    "case_id", "family", "pair", "category", "reference_category", "backend", "version", "status", "reason",
    "distance", "reference_distance", "error", "abs_error", "sign_agrees", "witness_error", "tessellation",
    "hausdorff_a", "hausdorff_b", "time_s",
]
#: Numeric columns that must be NaN (never 0) when a backend gives no signed distance.
RESULT_COLUMNS = ["distance", "error", "abs_error", "sign_agrees", "witness_error"]
#: |d| below this is a touching case (cases.categorize).
TOUCHING_M = 1e-12
#: A separation reported by an inscribed hull may fall below the exact one by rounding only.
HULL_SLACK_M = 1e-9
#: Hypothesis examples per pair type and backend of the hull property (each new shape is tessellated).
HULL_EXAMPLES = 8
#: The convex-hull backends, at the coarsest level (the largest gap between hull and shape).
HULL_BACKENDS = ["fcl-hull@coarse", "coal-hull@coarse", "mujoco-hull@coarse"]
#: Tessellation vertices lie on the exact surface to rounding (relative to the shape's size), or within
#: a merged sliver band's half-length (below 1e-9 of the size, see scabench.backends.tessellation).
ON_SURFACE_REL = 1e-8
HULL_PAIRS = [("capsule", "ellipsoid"), ("sphere", "elliptical_capsule"), ("ellipsoid", "elliptical_capsule")]

FAMILY = """\
schema_version = 1
name = "{name}"
pair = ["{a}", "{b}"]
description = "a small family for the runner tests"

[generator]
seed = 5
per_category = {per_category}

[[special]]
name = "{special_name}"
a = {special_a}
b = {special_b}
"""

CAPSULE_SPECIAL = dict(
    special_name="crossing capsules",
    special_a='{ kind = "capsule", a = [-0.2, 0.0, 0.0], b = [0.2, 0.0, 0.0], radius = 0.04 }',
    special_b='{ kind = "capsule", a = [0.0, -0.2, 0.1], b = [0.0, 0.2, 0.1], radius = 0.03 }',
)
ELLCAP_SPECIAL = dict(
    special_name="torso and a sphere",
    special_a='{ kind = "sphere", center = [0.3, 0.0, 0.0], radius = 0.05 }',
    special_b=('{ kind = "elliptical_capsule", center = [0.0, 0.0, 0.0], semi_axes = [0.17, 0.12, 0.06], '
               'half_length = 0.2 }'),
)


def write_family(folder: Path, name: str, a: str, b: str, special: dict, per_category: int = PER_CATEGORY) -> Path:
    path = folder / f"{name}.toml"
    path.write_text(FAMILY.format(name=name, a=a, b=b, per_category=per_category, **special))
    return path


@pytest.fixture
def capsule_family(tmp_path) -> Path:
    return write_family(tmp_path, "cc-small", "capsule", "capsule", CAPSULE_SPECIAL)


@pytest.fixture
def ellcap_family(tmp_path) -> Path:
    return write_family(tmp_path, "se-small", "sphere", "elliptical_capsule", ELLCAP_SPECIAL)


def _backend(name: str):
    try:
        return get_backend(name)
    except BackendUnavailable as exc:
        pytest.skip(str(exc))


# -- rows of one unit ----------------------------------------------------------------------------


def test_reference_against_itself_has_zero_error_and_the_expected_columns(capsule_family):
    rows = accuracy_unit(str(capsule_family), "reference", PER_CATEGORY, seed=0)
    assert list(rows.columns) == EXPECTED_COLUMNS
    assert len(rows) == 5 * PER_CATEGORY + 1  # five categories and the special case
    assert (rows.status == "ok").all()
    assert (rows.abs_error == 0.0).all() and (rows.witness_error == 0.0).all()
    assert rows.case_id.is_unique
    judged = rows[rows.category != "touching"]
    assert judged.sign_agrees.astype(bool).all()
    # touching cases carry no sign verdict (NaN, not True or False)
    assert rows[rows.category == "touching"].sign_agrees.isna().all()
    # generated cases land in their intended category
    generated = rows[rows.category != "special"]
    assert (generated.category == generated.reference_category).all()


def test_a_backend_without_the_shape_is_unsupported_never_zero(ellcap_family):
    _backend("coal")
    rows = accuracy_unit(str(ellcap_family), "coal", PER_CATEGORY, seed=0)
    assert (rows.status == "unsupported").all()
    assert rows.reason.str.contains("elliptical capsule").all()
    assert rows[RESULT_COLUMNS].isna().all().all()
    assert rows.reference_distance.notna().all()


def test_no_signed_distance_rows_hold_nan(tmp_path):
    _backend("fcl-unsigned")
    family = write_family(tmp_path, "sc-small", "sphere", "capsule", {
        "special_name": "deep", "special_a": '{ kind = "sphere", center = [0.0, 0.0, 0.05], radius = 0.05 }',
        "special_b": '{ kind = "capsule", a = [-0.2, 0.0, 0.0], b = [0.2, 0.0, 0.0], radius = 0.04 }'})
    rows = accuracy_unit(str(family), "fcl-unsigned", PER_CATEGORY, seed=0)
    marked = rows[rows.status == "no_signed_distance"]
    assert len(marked) > 0, "penetrating sphere-capsule pairs on FCL's unsigned path carry no signed distance"
    assert (marked.reference_distance < TOUCHING_M).all()  # penetrating or touching
    assert marked[RESULT_COLUMNS].isna().all().all()
    assert set(rows.status) <= {"ok", "no_signed_distance"}


# -- the summary ---------------------------------------------------------------------------------


def _row(pair, category, status, abs_error, sign_agrees, time_s, backend="b"):
    return {"pair": pair, "backend": backend, "reference_category": category, "status": status,
            "abs_error": abs_error, "sign_agrees": sign_agrees, "time_s": time_s}


def test_summary_numbers():
    errors = [1e-3, 2e-3, 4e-3, 8e-3]
    rows = pd.DataFrame(
        [_row("p", "near", "ok", e, agrees, t) for e, agrees, t in zip(errors, [True, False, True, np.nan],
                                                                         [1.0, 2.0, 3.0, 4.0], strict=True)]
        + [_row("p", "near", "unsupported", np.nan, np.nan, 5.0),
           _row("p", "near", "no_signed_distance", np.nan, np.nan, 6.0),
           _row("p", "far", "ok", 0.5, True, 1.0)])
    summary = summarize(rows).set_index("category")
    near = summary.loc["near"]
    assert near.n == 6 and near.n_ok == 4 and near.n_unsupported == 1 and near.n_no_signed_distance == 1
    assert near.max_abs_error == pytest.approx(8e-3, rel=0, abs=1e-15)
    assert near.median_abs_error == pytest.approx(3e-3, rel=0, abs=1e-15)
    assert near.p99_abs_error == pytest.approx(np.percentile(errors, 99), rel=0, abs=1e-15)
    # one disagreement among the three judged signs (NaN = not judged); markers are not judged
    assert near.sign_disagreements == 1
    assert near.sign_disagreement_rate == pytest.approx(1 / 3, rel=1e-12, abs=0)
    assert near.median_time_s == pytest.approx(3.5, rel=1e-12, abs=0)
    assert near.iqr_time_s == pytest.approx(np.subtract(*np.percentile([1, 2, 3, 4, 5, 6], [75, 25])), rel=1e-12,
                                            abs=0)
    far = summary.loc["far"]
    assert far.n == 1 and far.max_abs_error == 0.5 and far.sign_disagreements == 0


def test_summary_of_a_real_unit(capsule_family):
    rows = accuracy_unit(str(capsule_family), "reference", PER_CATEGORY, seed=0)
    summary = summarize(rows)
    assert summary.n.sum() == len(rows)
    assert (summary.max_abs_error == 0.0).all()
    assert (summary.sign_disagreements == 0).all()
    assert set(summary.category) <= {"far", "near", "touching", "shallow", "deep"}


# -- executors -----------------------------------------------------------------------------------


def _table(frames: dict) -> pd.DataFrame:
    table = pd.concat([frames[k] for k in sorted(frames)], ignore_index=True)
    return table.drop(columns=list(TIMING_COLUMNS))


def _units(paths, backends):
    return accuracy_units([load_family(p) for p in paths], backends, PER_CATEGORY, seed=3)


def test_dask_path_agrees_with_the_local_pool(tmp_path, capsule_family, ellcap_family):
    distributed = pytest.importorskip("distributed")
    backends = ["reference", "paper"]
    units = _units([capsule_family, ellcap_family], backends)
    local = run_units(units, tmp_path / "local", workers=2, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # distributed's own deprecation and port notices
        with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                      dashboard_address=None) as cluster:
            dask = run_units(units, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
    assert sorted(local) == sorted(dask) == sorted(u.key for u in units)
    pd.testing.assert_frame_equal(_table(local), _table(dask), check_exact=True)
    # the stored files, read back, are the same tables
    for unit in units:
        a = pd.read_csv(unit_paths(tmp_path / "local", unit)[0]).drop(columns=list(TIMING_COLUMNS))
        b = pd.read_csv(unit_paths(tmp_path / "dask", unit)[0]).drop(columns=list(TIMING_COLUMNS))
        pd.testing.assert_frame_equal(a, b, check_exact=True)


CALLS: list[str] = []


def counted_accuracy_unit(**kwargs) -> pd.DataFrame:
    """accuracy_unit that records its calls (units run in this process with workers=1)."""
    CALLS.append(f"{Path(kwargs['family_path']).stem}__{kwargs['backend']}")
    return accuracy_unit(**kwargs)


def test_resume_recomputes_only_the_missing_unit(tmp_path, capsule_family, ellcap_family):
    planned = _units([capsule_family, ellcap_family], ["reference", "paper"])
    units = [Unit(u.kind, u.key, counted_accuracy_unit, u.kwargs) for u in planned]
    out = tmp_path / "run"
    CALLS.clear()
    first = run_units(units, out, workers=1, progress=False)
    assert sorted(CALLS) == sorted(u.key for u in units)
    stamps = {u.key: unit_paths(out, u)[0].stat().st_mtime_ns for u in units}
    victim = units[1]
    for path in unit_paths(out, victim):
        path.unlink()
    CALLS.clear()
    second = run_units(units, out, workers=1, progress=False)
    assert CALLS == [victim.key]
    for u in units:
        if u is not victim:
            assert unit_paths(out, u)[0].stat().st_mtime_ns == stamps[u.key], f"{u.key} was rewritten"
    table = pd.concat(second.values(), ignore_index=True)
    assert not table.duplicated(["case_id", "backend"]).any()
    assert len(table) == sum(len(f) for f in first.values())
    pd.testing.assert_frame_equal(_table(first), _table(second), check_exact=True)
    CALLS.clear()
    run_units(units, out, workers=1, progress=False)
    assert CALLS == [], "a finished run recomputes nothing"


# -- bad case files --------------------------------------------------------------------------------


GOOD = FAMILY.format(name="bad", a="capsule", b="capsule", per_category=1, **CAPSULE_SPECIAL)


@pytest.mark.parametrize(("edit", "field"), [
    (lambda s: s.replace("schema_version = 1", "schema_version = 2"), "schema_version"),
    (lambda s: s.replace('description =', 'colour = "red"\ndescription ='), "colour"),
    (lambda s: s.replace('a = { kind = "capsule", a = [-0.2', 'a = { kind = "cube", a = [-0.2'), "special[0].a.kind"),
    (lambda s: s.replace('pair = ["capsule", "capsule"]', 'pair = ["capsule", "torus"]'), "pair[1]"),
    (lambda s: s.replace("radius = 0.04", "radius = -0.04"), "special[0].a"),
    (lambda s: s.replace("per_category = 1", "per_category = -3"), "generator.per_category"),
    (lambda s: s.replace("radius = 0.04 }", "radius = 0.04, colour = 3 }"), "special[0].a.colour"),
], ids=["schema-version", "unknown-field", "bad-kind", "bad-pair-kind", "negative-radius", "negative-count",
        "unknown-shape-field"])
def test_bad_case_file_names_file_and_field(tmp_path, edit, field):
    path = tmp_path / "bad.toml"
    text = edit(GOOD)
    assert text != GOOD
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        load_family(path)
    message = str(info.value)
    assert str(path) in message and field in message, message
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        accuracy_unit(str(path), "reference", 1, seed=0)


def test_a_case_file_edited_during_a_run_is_an_error(capsule_family):
    planned = load_family(capsule_family).content_hash
    capsule_family.write_text(capsule_family.read_text().replace("radius = 0.04", "radius = 0.05"))
    with pytest.raises(ValueError, match="content hash"):
        accuracy_unit(str(capsule_family), "reference", 1, seed=0, case_hash=planned)


# -- the inscribed hull bound ----------------------------------------------------------------------


@pytest.mark.parametrize("name", HULL_BACKENDS)
@pytest.mark.parametrize("kinds", HULL_PAIRS, ids=["-".join(k) for k in HULL_PAIRS])
def test_an_inscribed_hull_never_reports_a_smaller_separation(kinds, name):
    """P_A inside A and P_B inside B imply dist(P_A, P_B) >= dist(A, B) for separated pairs.

    The premise is checked too, independently of the tessellation module: every vertex of the
    tessellation the hull is built from lies on the exact surface (the shapes' implicit functions).
    """
    hull = _backend(name)
    level = name.partition("@")[2]

    @settings(max_examples=HULL_EXAMPLES, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
    @given(pairs(*kinds))
    def check(ab):
        A, B = ab
        for shape in ab:
            vertices = tessellate(shape, level).vertices
            assert np.max(surface_residual(shape, vertices)) <= ON_SURFACE_REL * bounding_ball(shape)[1]
        exact = ri.signed_distance(A, B).distance
        assume(exact > 0.0)
        out = hull.distance(A, B)
        assume(isinstance(out, ri.DistanceResult))
        assert out.distance >= exact - HULL_SLACK_M, (
            f"{name}: hull separation {out.distance!r} < exact {exact!r} for {A!r} / {B!r}")

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no NaN facet normals from degenerate sizes
        check()
