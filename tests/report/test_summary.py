"""The summary's numbers equal the tables they summarise; every backend in the accuracy table is in the legend."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from scabench.report.legend import backend_legend
from scabench.report.summary import (
    accuracy_table,
    claims_overview,
    independent_agreement,
    peer_matrix,
    short_pair,
    speed_ratios,
    speed_sentence,
)
from scabench.verify.accuracy import summarize

REFERENCE = Path(__file__).resolve().parents[2] / "reports" / "reference"


def _synthetic_accuracy():
    """A small accuracy table: known errors, one unsupported pair, one sign error, one exact answer."""
    rows = []
    for i, (backend, pair, status, err, sign) in enumerate([
        ("reference", "capsule-capsule", "ok", 0.0, True),
        ("fcl", "capsule-capsule", "ok", 1e-3, True),
        ("fcl", "capsule-capsule", "ok", 3e-3, False),
        ("fcl", "capsule-capsule", "ok", 2e-3, True),
        ("fcl", "capsule-elliptical_capsule", "unsupported", np.nan, np.nan),
        ("coal-hull@medium", "capsule-capsule", "ok", 0.0, True),
        ("coal-hull@medium", "capsule-capsule", "no_signed_distance", np.nan, np.nan),
    ]):
        rows.append({"case_id": f"c{i}", "pair": pair, "category": "near", "backend": backend, "status": status,
                     "abs_error": err, "error": err, "sign_agrees": sign, "time_s": 1e-4 * (i + 1),
                     "reference_distance": 0.01, "reference_category": "near", "version": "test"})
    return pd.DataFrame(rows)


def test_accuracy_table_of_a_small_table():
    t = accuracy_table(_synthetic_accuracy()).set_index(["backend", "pair"])
    assert "reference" not in t.index.get_level_values(0)
    fcl = t.loc[("fcl", "capsule-capsule")]
    assert fcl["worst_error_mm"] == pytest.approx(3.0) and fcl["median_error_mm"] == pytest.approx(2.0)
    assert fcl["sign_errors"] == 1 and fcl["answered"] == 3 and fcl["supported_pct"] == 100
    assert t.loc[("fcl", "capsule-elliptical_capsule"), "supported_pct"] == 0
    assert np.isnan(t.loc[("fcl", "capsule-elliptical_capsule"), "worst_error_mm"])
    hull = t.loc[("coal-hull@medium", "capsule-capsule")]
    assert hull["answered"] == 1 and hull["supported_pct"] == 100 and hull["worst_error_mm"] == 0


@pytest.fixture(scope="module")
def committed():
    if not (REFERENCE / "accuracy.csv").exists():
        pytest.skip("no committed reference report")
    return {n: pd.read_csv(REFERENCE / f"{n}.csv") for n in ("accuracy", "accuracy_summary", "performance")}


def test_matrix_equals_the_accuracy_tables(committed):
    acc = committed["accuracy"]
    table = accuracy_table(acc)
    worst, signs = peer_matrix(table)
    per_case = committed["accuracy_summary"]  # written by the run from the same cases
    grouped = per_case.groupby(["backend", "pair"]).agg(worst=("max_abs_error", "max"),
                                                        signs=("sign_disagreements", "sum"), ok=("n_ok", "sum"))
    for (backend, pair), g in grouped.iterrows():
        if backend == "reference":
            continue
        if g["ok"] == 0:
            assert np.isnan(worst.loc[backend, pair])
            continue
        assert worst.loc[backend, pair] == pytest.approx(1e3 * g["worst"], rel=1e-12, abs=1e-15)
        assert signs.loc[backend, pair] == g["signs"]
    # and the matrix is the accuracy table pivoted
    for r in table.itertuples():
        assert (np.isnan(r.worst_error_mm) and np.isnan(worst.loc[r.backend, r.pair])) or \
            worst.loc[r.backend, r.pair] == r.worst_error_mm


def test_summarize_agrees_on_a_small_table():
    acc = _synthetic_accuracy()
    worst, signs = peer_matrix(accuracy_table(acc))
    s = summarize(acc).groupby(["backend", "pair"])
    assert worst.loc["fcl", "capsule-capsule"] == pytest.approx(1e3 * s["max_abs_error"].max()[("fcl", "capsule-capsule")])
    assert signs.loc["fcl", "capsule-capsule"] == s["sign_disagreements"].sum()[("fcl", "capsule-capsule")]


def test_speed_ratios_are_the_performance_table(committed):
    perf = committed["performance"]
    r = speed_ratios(perf)
    both = perf["coal_ns_per_pair"].notna()
    np.testing.assert_allclose(r.loc[both, "kernel_over_coal"], 1.0 / perf.loc[both, "coal_over_kernel"], rtol=1e-12)
    text = speed_sentence(r)
    faster = int((r["kernel_over_coal"] < 1).sum())
    assert f"On {faster} of the {int(both.sum())} pair types" in text


def test_independent_agreement_skips_own_package():
    table = accuracy_table(pd.concat([_synthetic_accuracy(), _synthetic_accuracy().assign(backend="paper")]))
    agree = independent_agreement(table, {"paper": "reference_impl (scabench)", "fcl": "python-fcl"})
    assert "paper" not in set(agree["backend"])
    assert agree.set_index("pair").loc["capsule-capsule", "worst_error_mm"] == 0.0  # coal-hull's exact answer


def test_claims_overview_counts_the_verdicts():
    claims = pd.DataFrame([
        {"scope": "arms_torso", "claim": "A", "reading": "avoid", "holds": h, "holds_for_theta_col_deg": "x"}
        for h in ("yes", "no", "yes")] + [
        {"scope": "whole_body", "claim": "A", "reading": "avoid", "holds": "yes", "holds_for_theta_col_deg": "x"}])
    over = claims_overview(claims)
    assert over.loc[0, "holds"] == 2 and over.loc[0, "runs"] == 3


def test_short_pair():
    assert short_pair("capsule-elliptical_capsule") == "C-EC"
    assert short_pair("sphere-sphere") == "S-S"
    assert short_pair("torus-sphere") == "torus-sphere"


def test_every_accuracy_backend_is_in_the_legend():
    acc = _synthetic_accuracy()
    legend = backend_legend(acc["backend"].unique(), acc)
    shown = accuracy_table(acc)["backend"].unique()
    assert set(shown) <= set(legend["backend"])
    row = legend.set_index("backend").loc["coal-hull@medium"]
    assert "medium" in row["tessellation"] and "vertices" in row["tessellation"]
    assert legend.set_index("backend").loc["fcl", "supports"].startswith("6 of 10")
