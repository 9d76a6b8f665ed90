"""Validating someone else's implementation: the naive backend of ``examples/naive_backend.py``.

The harness loads it as ``examples.naive_backend:make_backend`` (the ``--backend`` form) and must
report what is wrong with it: centimetre errors and sign disagreements in the accuracy table, and
failing ``sign`` / ``witness`` properties (while the properties it does satisfy pass), with minimal
counterexamples that the accuracy suite replays.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from scabench.backends import get_backend
from scabench.verify.accuracy import accuracy_unit, summarize
from scabench.verify.cases import FAMILY_DIR, load_family
from scabench.verify.properties import run_properties

REPO_ROOT = Path(__file__).resolve().parents[2]
NAIVE = "examples.naive_backend:make_backend"
#: An arm against the shoulder girdle: capsules as sphere chains, ellipsoids as bounding spheres.
FAMILY = FAMILY_DIR / "capsule-ellipsoid.toml"
PER_CATEGORY = 2
#: The naive backend is off by centimetres; the exact reference by less than 1e-9 m.
LARGE_ERROR_M = 0.01
#: Property search for the naive backend: its witness failure shows at once; a sign disagreement
#: needs a pair within centimetres of contact, which the sign property draws half of the time
#: (measured: found within 15 examples for seeds 0-3).
BUDGET = 25
SEED = 0
EXPECTED_FAILURES = {"sign", "witness"}
EXPECTED_PASSES = {"symmetry", "rigid_motion", "lipschitz", "zero_length_capsule"}
#: Only a guard against a hung command: a first run on a cold kernel cache compiles for minutes.
SUBPROCESS_TIMEOUT_S = 1800


@pytest.fixture(autouse=True)
def repo_root_on_path(monkeypatch):
    """``examples`` is importable from the repository root, as when running ``python -m ...`` there."""
    monkeypatch.syspath_prepend(str(REPO_ROOT))


def test_the_factory_loads_through_the_registry():
    backend = get_backend(NAIVE)
    assert backend.name == "naive-spheres"
    assert backend.supports("capsule", "elliptical_capsule")
    assert get_backend(NAIVE, spheres_per_capsule=5).version.endswith("(spheres_per_capsule=5)")
    with pytest.raises(ValueError, match="spheres_per_capsule"):
        get_backend(NAIVE, spheres_per_capsule=1)


def test_importable_from_the_repo_root_in_a_fresh_interpreter():
    code = "from scabench.backends import get_backend; print(get_backend('examples.naive_backend:make_backend').name)"
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO_ROOT, capture_output=True, text=True,
                         timeout=SUBPROCESS_TIMEOUT_S, check=True)
    assert out.stdout.strip() == "naive-spheres"


def test_the_accuracy_command_reports_its_errors_end_to_end(tmp_path):
    """``scabench accuracy --backends examples.naive_backend:make_backend --quick`` from the repository
    root: the console script (which, unlike ``python -m``, does not put the working directory on
    ``sys.path``) loads the example, runs it on the local process pool, and its errors are in the table."""
    script = Path(sys.executable).with_name("scabench")
    if not script.exists():
        pytest.skip(f"no console script next to {sys.executable}")
    out = subprocess.run([str(script), "accuracy", "--backends", NAIVE, "--quick", "--cases", str(FAMILY), "--out",
                          str(tmp_path), "--workers", "2", "--no-progress"], cwd=REPO_ROOT, capture_output=True,
                         text=True, timeout=SUBPROCESS_TIMEOUT_S)
    assert out.returncode == 0, out.stderr
    assert "naive-spheres" in out.stdout and "reference" in out.stdout
    rows = pd.read_csv(tmp_path / "accuracy.csv")
    naive = rows[rows.backend == "naive-spheres"]
    assert len(naive) > 0 and (naive.status == "ok").all()
    assert naive.abs_error.max() > LARGE_ERROR_M
    assert (naive.sign_agrees.dropna() == False).sum() > 0  # noqa: E712
    summary = pd.read_csv(tmp_path / "accuracy_summary.csv")
    assert summary[summary.backend == "naive-spheres"].sign_disagreements.sum() > 0
    assert summary[summary.backend == "reference"].max_abs_error.max() == 0.0


def test_accuracy_reports_large_errors_and_sign_disagreements():
    rows = accuracy_unit(str(FAMILY), NAIVE, PER_CATEGORY, seed=0)
    assert (rows.status == "ok").all()
    assert (rows.backend == "naive-spheres").all()
    assert rows.abs_error.max() > LARGE_ERROR_M
    judged = rows.sign_agrees.dropna().astype(bool)
    assert (~judged).sum() > 0, "the naive backend gets some signs wrong"
    summary = summarize(rows)
    assert summary.sign_disagreements.sum() == (~judged).sum()
    assert summary.max_abs_error.max() == rows.abs_error.max()
    # the exact reference on the same cases: no error at all
    exact = accuracy_unit(str(FAMILY), "reference", PER_CATEGORY, seed=0)
    assert exact.abs_error.max() == 0.0


def test_properties_report_its_failures_and_save_counterexamples(tmp_path):
    table = run_properties(NAIVE, budget=BUDGET, seed=SEED, pairs=[("capsule", "ellipsoid")], found_dir=tmp_path,
                           isolate=False).set_index("property")
    failed = set(table.index[table.status == "fail"])
    passed = set(table.index[table.status == "pass"])
    assert failed == EXPECTED_FAILURES, table[["status", "max_violation", "component"]].to_string()
    assert passed == EXPECTED_PASSES
    assert table.loc["sign", "max_violation"] > table.loc["sign", "tolerance"]
    assert table.loc["witness", "component"] in ("point_a_off_surface", "point_b_off_surface")
    files = set(table.loc[sorted(EXPECTED_FAILURES), "counterexample"])
    assert len(files) == 1  # one regression file per backend and pair type
    family = load_family(files.pop())
    labels = {c.case_id.rsplit("/", 1)[-1] for c in family.special}
    assert labels == {f"property {p}: minimal counterexample" for p in EXPECTED_FAILURES}
    # the accuracy suite replays the saved counterexamples: the sign case is still wrong there
    rows = accuracy_unit(str(family.path), NAIVE, 0).set_index("case_id")
    sign_case = rows.loc[f"{family.name}/special/property sign: minimal counterexample"]
    assert sign_case.sign_agrees == False  # noqa: E712 - a numpy bool in an object column
