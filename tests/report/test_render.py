"""Rendering: markdown cells cannot inject markup; the claims decided from the dance metrics."""

import pandas as pd

from scabench.report.claims import dance_claims, theta_range
from scabench.report.render import _default_levels, markdown_table


def test_markdown_cells_are_escaped():
    table = markdown_table(pd.DataFrame([{"why": "looked in /data/<script>alert(1)</script> & | more"}]))
    assert "<script>" not in table and "&lt;script&gt;" in table and "&amp;" in table and "\\|" in table


def test_theta_range_reads_as_runs():
    assert theta_range({0.5: False, 1.0: True, 2.0: True, 3.0: False, 4.0: True}) == "1-2, 4"
    assert theta_range({1.0: True, 2.0: True}) == "all (1-2)"
    assert theta_range({1.0: False}) == "none"


def _row(variant, theta, frames_in_collision, steps, scope="arms_torso"):
    return {"scope": scope, "clip": "c", "collision_model": "exact", "variant": variant, "theta_col_deg": theta,
            "frames": 100, "frames_in_collision": frames_in_collision, "max_penetration_m": 0.001 * frames_in_collision,
            "correction_steps_over_1deg": steps, "entry_jump_max_deg": 1.0, "exit_jump_max_deg": 1.0,
            "correction_jerk_rms_filtered_rad_s3": 1.0}


def test_claims_follow_the_metrics_and_give_the_theta_range():
    dance = pd.DataFrame([_row("avoid", 1.0, 3, 4), _row("avoid", 2.0, 0, 4), _row("avoid", 4.0, 0, 2),
                          _row("avoid+join", 1.0, 3, 0), _row("avoid+join", 2.0, 0, 1), _row("avoid+join", 4.0, 0, 0)])
    claims = dance_claims(dance, theta_deg=2.0).set_index("reading")
    assert claims.loc["avoid", "holds"] == "yes" and claims.loc["avoid", "holds_for_theta_col_deg"] == "2-4"
    joined = claims.loc["avoid+join vs avoid"]
    assert joined["holds"] == "no" and joined["holds_for_theta_col_deg"] == "1, 4"
    assert "4 -> 1" in joined["measured"]


def test_inline_html_converts_code_and_links_and_escapes():
    from scabench.report.render import inline_html

    out = inline_html("run `make <x>` then see [the table](#accuracy) & more")
    assert out == 'run <code>make &lt;x&gt;</code> then see <a href="#accuracy">the table</a> &amp; more'
    assert "`" not in out


def test_fmt_mm():
    from scabench.report.render import fmt_mm

    assert fmt_mm(0.0) == "0" and fmt_mm(1e-12) == "<= 1e-09" and fmt_mm(0.0821) == "0.0821"
    assert fmt_mm(float("nan")) == "" and fmt_mm("not supported") == "not supported"


def test_the_summary_matrix_shows_a_tessellation_at_its_default_level_only():
    table = pd.DataFrame({"backend": ["coal", "coal-hull@coarse", "coal-hull@medium", "coal-hull@fine",
                                      "fcl-mesh@fine", "mine:make"], "pair": ["capsule-capsule"] * 6})
    assert list(_default_levels(table)["backend"]) == ["coal", "coal-hull@medium", "fcl-mesh@fine", "mine:make"]
