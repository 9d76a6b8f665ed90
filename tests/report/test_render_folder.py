"""The rendered report: Summary first, a Backends legend, a TOC, no backticks outside <code>, both formats."""

import re

import numpy as np
import pandas as pd
import pytest

from scabench.perf.history import append_record, make_record
from scabench.report.render import anchor, render_report


def _tables():
    rows = []
    for backend, version, tess in (("reference", "reference_impl (t)", None), ("fcl", "python-fcl t", None),
                                   ("coal-hull@coarse", "coal t", "coarse")):
        for pair in ("sphere-sphere", "capsule-elliptical_capsule"):
            for i in range(4):
                unsupported = backend == "fcl" and "elliptical" in pair
                err = 0.0 if backend == "reference" else 1e-4 * (i + 1)
                rows.append({"case_id": f"{pair}/{i}", "family": pair, "pair": pair, "category": "near",
                             "reference_category": "near", "backend": backend, "version": version,
                             "status": "unsupported" if unsupported else "ok", "reason": "",
                             "distance": np.nan if unsupported else 0.01 + err, "reference_distance": 0.01 - 0.02 * (i == 0),
                             "error": np.nan if unsupported else err, "abs_error": np.nan if unsupported else err,
                             "sign_agrees": np.nan if unsupported else True, "witness_error": 0.0,
                             "tessellation": tess, "hausdorff_a": 1e-3 if tess else np.nan,
                             "hausdorff_b": 1e-3 if tess else np.nan, "time_s": 1e-4})
    accuracy = pd.DataFrame(rows)
    perf = pd.DataFrame({"pair": ["sphere-sphere", "capsule-elliptical_capsule"], "pairs": [100, 100],
                         "kernel_ns_per_pair": [10.0, 500.0], "paper_ns_per_pair": [20.0, 400.0],
                         "coal_ns_per_pair": [1000.0, None], "coal_over_kernel": [100.0, None],
                         "fcl_ns_per_call": [30000.0, None]})
    return accuracy, perf


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    from scabench.verify.accuracy import summarize

    out = tmp_path_factory.mktemp("rep") / "small"
    out.mkdir()
    accuracy, perf = _tables()
    history = out.parent / "history.jsonl"
    for k, ratio in enumerate((0.02, 0.01)):
        append_record(history, make_record(f"{k:x}" * 40, f"2026-01-0{k + 1}", "full",
                                           {"test_exact_batch[sphere-sphere]": {"kernel_ns": 10.0, "coal_ns": 500.0,
                                                                               "ratio": ratio}}, None, "test"))
    manifest = {"git": {"commit": "abc", "dirty": False}, "versions": {"python": "3", "numpy": "2"},
                "machine": {"cpu": "cpu", "cores": 2}, "seed": 0, "started": "s", "finished": "f", "skipped": [],
                "unit_failures": []}
    render_report(out, manifest, accuracy, summarize(accuracy), pd.DataFrame(), pd.DataFrame(), perf, [], None,
                  history=history)
    return out, accuracy


def test_summary_first_and_backends(rendered):
    out, accuracy = rendered
    md = (out / "report.md").read_text()
    sections = re.findall(r"^## (.+)$", md, flags=re.M)
    assert sections[0] == "Summary" and "Backends" in sections and "Performance history" in sections
    legend = md.split("## Backends", 1)[1].split("\n## ", 1)[0]
    for name in accuracy["backend"].unique():
        if name != "reference":
            assert f"| {name} |" in legend
    summary = md.split("## Summary", 1)[1].split("\n## ", 1)[0]
    assert "| fcl | 0.4 | n/s |" in summary.replace("S-S | C-EC", "C-EC | S-S") or "| fcl | n/s | 0.4 |" in summary
    accuracy_section = md.split("## Accuracy against the exact reference", 1)[1].split("\n## ", 1)[0]
    assert "not supported" in accuracy_section


def test_html_has_toc_anchors_and_no_raw_markdown(rendered):
    out, _ = rendered
    page = (out / "report.html").read_text()
    assert '<nav id="contents">' in page and f'href="#{anchor("Summary")}"' in page
    assert f'<h2 id="{anchor("Backends")}">' in page
    assert "<code>" in page
    assert "`" not in re.sub(r"<code>.*?</code>", "", page, flags=re.S)
    assert "](#" not in page and "\n## " not in page
    assert "src=\"data:image/png;base64," in page  # self-contained


def test_figures_in_both_formats(rendered):
    out, _ = rendered
    names = {p.stem for p in (out / "figures").glob("*.png")}
    assert {"errors", "error_vs_resolution", "performance", "performance_history"} <= names
    for name in names:
        assert (out / "figures" / f"{name}.svg").read_bytes().lstrip().startswith((b"<?xml", b"<svg"))


def test_summary_numbers_come_from_the_tables(rendered):
    out, accuracy = rendered
    from scabench.report.summary import accuracy_table

    md = (out / "report.md").read_text()
    t = accuracy_table(accuracy)
    worst = t.set_index(["backend", "pair"]).loc[("fcl", "sphere-sphere"), "worst_error_mm"]
    assert f"{worst:.3g}" in md.split("## Summary", 1)[1].split("\n## ", 1)[0]
