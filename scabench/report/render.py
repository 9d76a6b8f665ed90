"""Rendering the report folder: figures (PNG), report.md (GitHub) and a self-contained report.html."""

from __future__ import annotations

import gzip
import html
import io
from pathlib import Path

import numpy as np
import pandas as pd

from scabench.atomic import atomic_write_bytes, atomic_write_text

__all__ = ["render_report", "markdown_table"]

MAIN_CLIP = "cmu_94_01_indian_dance"


def markdown_table(frame: pd.DataFrame, floatfmt: str = "{:.3g}") -> str:
    """A GitHub markdown table (no extra dependency); cell text is HTML-escaped, so a path or a name
    holding ``<`` or ``&`` cannot inject markup into the rendered page."""
    if frame is None or len(frame) == 0:
        return "_no rows_\n"
    cols = list(frame.columns)

    def cell(v):
        if isinstance(v, (float, np.floating)):
            return "" if np.isnan(v) else floatfmt.format(v)
        return html.escape(str(v), quote=False).replace("|", "\\|")

    lines = ["| " + " | ".join(map(str, cols)) + " |", "|" + "---|" * len(cols)]
    for _, row in frame.iterrows():
        lines.append("| " + " | ".join(cell(row[c]) for c in cols) + " |")
    return "\n".join(lines) + "\n"


def _accuracy_table(summary: pd.DataFrame) -> pd.DataFrame:
    if summary is None or len(summary) == 0:
        return pd.DataFrame()
    t = summary.groupby(["pair", "backend"], sort=True).agg(
        cases=("n", "sum"), with_distance=("n_ok", "sum"), max_abs_error_m=("max_abs_error", "max"),
        p99_abs_error_m=("p99_abs_error", "max"), sign_disagreements=("sign_disagreements", "sum"),
        median_time_us=("median_time_s", "median")).reset_index()
    t["median_time_us"] *= 1e6
    return t


def _series(out: Path, clip: str, model: str, variant: str, scope: str = "arms_torso") -> pd.DataFrame | None:
    from scabench.motion.dance_units import series_name

    path = out / "dance" / clip / model / series_name(variant, scope)
    if not path.exists():
        return None
    return pd.read_csv(io.BytesIO(gzip.decompress(path.read_bytes())))


def _figures(out: Path, accuracy, dance, clips) -> dict[str, tuple[str, bytes]]:
    """name -> (caption, png bytes); sections without data are left out."""
    try:
        from scabench.report import figures as fig
    except ImportError:  # pragma: no cover
        return {}
    from scabench.motion.humanoid import load_humanoid

    model = load_humanoid()
    made = {}
    made["fig1_humanoid"] = ("Fig. 1: the Table II humanoid and its collision volumes (zero posture).",
                             fig.humanoid_figure(model, np.zeros(model.n_dof)))
    if clips:
        made.update(_dance_figures(out, model, dance, clips))
    if accuracy is not None and len(accuracy):
        made["errors"] = ("|error| against the exact reference per backend and pair type (log10 m).",
                          fig.error_distribution_figure(accuracy))
        made["timing"] = ("Median time per query per backend (harness per-call, microseconds).",
                          fig.time_per_query_figure(accuracy))
    for name, (_, png) in made.items():
        atomic_write_bytes(out / "figures" / f"{name}.png", png)
    return made


def _busiest_arm(out: Path, clips, dance):
    """(clip, side, series) where the paper's avoidance (``avoid``, exact model, the paper's scope)
    corrects an arm in the most frames; the main clip when nothing is corrected anywhere."""
    best = None
    for clip in clips:
        none, avoid = _series(out, clip, "exact", "none"), _series(out, clip, "exact", "avoid")
        if none is None or avoid is None:
            continue
        for side in ("left", "right"):
            cols = [c for c in none.columns if c.startswith(f"q:{side}_shoulder") or c == f"q:{side}_elbow"]
            frames = int((np.abs(avoid[cols].to_numpy() - none[cols].to_numpy()).max(axis=1) > 1e-12).sum())
            if best is None or frames > best[0]:
                best = (frames, clip, side)
    if best is None:
        return None
    if best[0] == 0 and MAIN_CLIP in clips:
        return MAIN_CLIP, "left", 0
    return best[1], best[2], best[0]


def _largest_event_window(series: dict, cols, fps: float, margin_s: float = 1.5):
    """Frames around the largest correction event of any reading (slice), or all frames."""
    from scabench.motion.metrics import correction_events

    none = series.get("none")
    best = None
    for name, frame in series.items():
        # An accumulating reading's correction can last to the end of the clip: no event to zoom on.
        if name == "none" or none is None or name.startswith("accumulate"):
            continue
        corr = frame[cols].to_numpy() - none[cols].to_numpy()
        for e in correction_events(corr):
            size = float(np.abs(corr[e.start:e.end + 1]).max())
            if best is None or size > best[0]:
                best = (size, e.start, e.end)
    if best is None:
        return slice(None)
    pad = int(margin_s * fps)
    return slice(max(0, best[1] - pad), best[2] + pad + 1)


def _dance_figures(out: Path, model, dance, clips) -> dict:
    from scabench.motion.dance import VARIANTS
    from scabench.report import figures as fig

    made = {}
    pick = _busiest_arm(out, clips, dance)
    if pick is None:
        return made
    clip, side, n_frames = pick
    series = {v: _series(out, clip, "exact", v) for v in VARIANTS}
    series = {k: v for k, v in series.items() if v is not None}
    any_s = next(iter(series.values()))
    fps = float(dance.loc[dance["clip"] == clip, "fps"].iloc[0]) if dance is not None and len(dance) else 120.0
    t = any_s.frame.to_numpy() / fps
    arm_torso = [c for c in any_s.columns if c.startswith("d:") and f"{side}_" in c and "torso" in c]
    qcols = [f"q:{side}_shoulder_abduction", f"q:{side}_shoulder_rotation"]
    window = _largest_event_window(series, [c for c in any_s.columns if c.startswith("q:")], fps)
    where = f"{clip}, {side} arm (exact model, arms-torso scope, theta_col 2 deg)"
    lines = {k: 100 * v[arm_torso].min(axis=1).to_numpy()[window] for k, v in series.items()
             if k in ("none", "avoid", "avoid+join", "avoid+join_band", "accumulate")}
    made["fig3_arm_torso"] = (
        f"Fig. 3: minimum {side} arm-torso distance around the largest correction event of {where}; the arm and "
        f"clip where avoidance corrects the most frames ({n_frames}).",
        fig.distance_over_time_figure(t[window], lines, band=2.0, title=f"{side} arm vs torso (cm), {clip}"))
    d_cols = [c for c in any_s.columns if c.startswith("d:")]
    if "none" in series and "avoid" in series and d_cols:
        k = int(np.argmin(series["none"][d_cols].min(axis=1).to_numpy()))
        allq = [c for c in any_s.columns if c.startswith("q:")]
        made["fig4_postures"] = (
            f"Fig. 4: posture at the deepest arm-torso collision of {clip} (frame {k}), without (a) and with (b) "
            "avoidance.",
            fig.posture_pair_figure(model, series["none"][allq].to_numpy()[k], series["avoid"][allq].to_numpy()[k],
                                    f"{clip}, frame {k}"))
    for key, variants, caption in (
        ("fig5_no_joining", ("none", "avoid", "accumulate"),
         "Fig. 5: arm joint angles without the joining function, zoomed on the largest correction event"),
        ("fig6_joining", ("none", "avoid+join", "avoid+join_each_dof", "avoid+join_band", "accumulate+join",
                          "iterate+smooth_join"),
         "Fig. 6: arm joint angles with each reading of the joining function, zoomed on the same event"),
    ):
        angles = {v: np.rad2deg(series[v][qcols].to_numpy()[window]) for v in variants if v in series}
        if angles:
            made[key] = (f"{caption} ({where}).", fig.joint_angles_figure(t[window], angles, [c[2:] for c in qcols],
                                                                          title=clip))
    if dance is not None and len(dance) and dance["theta_col_deg"].nunique() > 1:
        made["theta_sweep"] = (
            "Frames in collision and correction steps over 1 deg/frame (at 120 fps) against theta_col, summed over "
            "the clips, in the paper's scope; one line per reading.",
            fig.theta_sweep_figure(dance[dance["scope"] == "arms_torso"]))
    return made


def _performance_targets(path: Path | None):
    """The performance-target table of a pytest-benchmark JSON (``make bench-check`` writes one)."""
    import json

    from scabench.perf.benchcheck import targets_table

    title = "Performance targets (benchmarks, coal in the same run)"
    if path is None:
        return title, None, ("Not measured in this run: `make bench-check` writes `.benchmarks/check.json`, and "
                             "`scabench run --benchmarks .benchmarks/check.json` shows it here.")
    stamp = json.loads(path.read_text()).get("datetime", "?")
    return title, targets_table(path), (
        f"Best rounds of the pytest-benchmark run in `{path.name}` ({stamp}); batches of 100 000 pairs "
        "(split subsets 20 000), single thread. coal: `coal.distance` once per pair from Python on the same "
        "pairs in the same run (elliptical capsules as the hull of a fine tessellation); ratio = kernel / coal per "
        "call (the posture per posture, the dance per pair-frame); `make bench-check` fails when a ratio grows "
        "by more than 25% against `tests/benchmarks/baseline.json`.")


def _continuity_table(continuity, dance) -> pd.DataFrame | None:
    """Per clip: the capture's speed, the retargeted motion's joint speed and tracking, and its jumps."""
    import json

    if continuity is None or not len(continuity):
        return continuity
    rows = []
    none = dance[(dance["variant"] == "none") & (dance["collision_model"] == "exact")] if dance is not None and len(dance) \
        else pd.DataFrame(columns=["clip"])
    for _, c in continuity.iterrows():
        jumps = json.loads(c["jumps"])
        retarget = [j for j in jumps if j["cause"] == "retargeting"]
        row = {"clip": c["clip"], "skeleton_map": c["skeleton_map"],
               "max_mocap_speed_rad_s": c["max_mocap_speed_rad_s"], "mocap_fast_steps": c["mocap_fast_steps"],
               "frames_at_speed_bound": c["frames_at_speed_bound"]}
        match = none[none["clip"] == c["clip"]]
        if len(match):
            m = match.iloc[0]
            row.update({"max_joint_speed_rad_s": m.get("max_joint_speed_rad_s", float("nan")),
                        "wrist_error_rms_mm": 1e3 * m["wrist_error_rms_m"],
                        "elbow_error_rms_mm": 1e3 * m.get("elbow_error_rms_m", float("nan"))})
        row["jumps (frame joint deg)"] = "; ".join(f"{j['frame']} {j['joint']} {j['step_deg']:+.0f}" for j in retarget[:5]) \
            + (f"; ... {len(retarget)} in all" if len(retarget) > 5 else "") if retarget else "none"
        rows.append(row)
    return pd.DataFrame(rows)


def render_report(out: Path, manifest: dict, accuracy, summary, hunt, dance, perf, clips, continuity=None,
                  benchmarks: Path | None = None) -> None:
    """Write figures, report.md and report.html into ``out`` (``benchmarks``: a pytest-benchmark JSON)."""
    from scabench.motion.data import CMU_CREDIT
    from scabench.perf.timing import PERF_REPEATS

    figs = _figures(out, accuracy, dance, clips)
    from scabench.motion.dance import READINGS
    from scabench.motion.metrics import CUTOFF_HZ
    from scabench.report.claims import DEFAULT_THETA_DEG, claims_summary, dance_claims, paper_distance_claim

    all_claims = dance_claims(dance)
    claim_cols = ["claim", "clip", "reading", "collision_model", "theta_col_deg", "measured", "holds",
                  "holds_for_theta_col_deg"]
    paper_claims = all_claims[all_claims["scope"] == "arms_torso"][claim_cols] if len(all_claims) else None
    body_claims = all_claims[all_claims["scope"] == "whole_body"][claim_cols] if len(all_claims) else None
    acc = _accuracy_table(summary)
    dance_cols = ["scope", "clip", "collision_model", "variant", "frames", "max_penetration_m", "frames_in_collision",
                  "penetration_integral_m_s", "jerk_rms_rad_s3", "jerk_rms_filtered_rad_s3",
                  "correction_jerk_rms_filtered_rad_s3", "correction_events", "entry_jump_max_deg",
                  "exit_jump_max_deg", "correction_steps_over_1deg", "tracking_rms_rad", "wrist_error_rms_m",
                  "runtime_s"]
    dance_t = dance
    if dance is not None and len(dance):
        at = dance[np.isclose(dance["theta_col_deg"], DEFAULT_THETA_DEG)] if "theta_col_deg" in dance else dance
        dance_t = at[[c for c in dance_cols if c in at.columns]]
    readings = pd.DataFrame([{"reading": r.name, "rests on": r.rests_on} for r in READINGS.values()])
    skipped = pd.DataFrame(manifest["skipped"] + [{"section": f["kind"], "what": f["key"], "why": f["error"]}
                                                  for f in manifest["unit_failures"]])
    sections = [
        ("The paper's claims, checked", paper_claims, claims_summary(all_claims) + " Each row is one reading of the "
         "paper (the readings and the sentences they rest on are listed below) at the default theta_col."),
        ("Readings of the paper", readings, "Where the paper can be read more than one way, each reading is a named "
         "variant; the law reacts to the arm-torso pairs in the paper's scope and to every pair (Table I's rules) "
         "in the whole-body scope."),
        ("Beyond the paper: the whole body", body_claims, "The same claims counted on every pair of the model, legs "
         "included; the paper investigates only the arms against the torso."),
        ("The paper's distance", paper_distance_claim(accuracy), None),
        ("Accuracy against the exact reference", acc,
         "Per pair type and backend over all distance categories; `with_distance` excludes pairs a backend "
         "marked unsupported or reported without a signed distance (never counted as 0)."),
        ("Hunter findings", hunt, "Worst |error| found by a hypothesis search per backend and pair type; minimal "
                                  "counterexamples are in `found/`."),
        ("Dance case study", dance_t, "Metrics measured with the exact model after each variant's correction, at "
                                      f"theta_col = {DEFAULT_THETA_DEG:g} deg (every theta_col of the sweep is in "
                                      "`dance_metrics.csv`), per scope: penetration over the scope's pairs, jerk and "
                                      "discontinuities over its joints. Jerk is the third difference at the clip's "
                                      "rate, raw and after a zero-phase 4th-order Butterworth low-pass at "
                                      f"{CUTOFF_HZ:g} Hz; a correction event is a run of frames in which the "
                                      "correction is active, with the jump of its joint at entry and at exit." if clips else
                                      "Not run: no clip was found. The Skipped table says where the clips were "
                                      "looked for; see the README's data section."),
        ("Retargeting continuity", _continuity_table(continuity, dance),
         "The uncorrected (`none`) motion of each clip: the capture's fastest limb segment (rad/s, measured on "
         "the segments, independent of any joint chart), steps where the capture itself moves faster than "
         "30 rad/s, frames where the IK's 25 rad/s actuator bound held a joint back, the fastest joint, the "
         "wrist and elbow tracking error, and every joint step faster than 30 rad/s where the capture is slower "
         "(a jump the retargeting made; none is averaged into the metrics above without being listed here)."
         if clips else None),
        ("Performance (same run)", perf, "Batch kernels (ns per pair) next to coal's per-call distance through "
                                         "the adapter, measured in one process, best of "
                                         f"{PERF_REPEATS} runs each, on random pairs of the accuracy suite's "
                                         "sizes."),
        _performance_targets(benchmarks),
        ("Skipped", skipped, None),
    ]
    git = manifest["git"]
    head = [f"# scabench report: {out.name}", "",
            f"Commit `{git['commit']}`{' (dirty)' if git['dirty'] else ''}; Python {manifest['versions']['python']}, "
            f"numpy {manifest['versions']['numpy']}, python-fcl {manifest['versions']['python-fcl']}, coal "
            f"{manifest['versions']['coal']}, trimesh {manifest['versions']['trimesh']}; {manifest['machine']['cpu']} "
            f"({manifest['machine']['cores']} cores); seed {manifest['seed']}; {manifest['started']} to "
            f"{manifest['finished']}.", "", CMU_CREDIT, ""]
    md = list(head)
    body_html = [f"<h1>scabench report: {html.escape(out.name)}</h1>",
                 f"<p>{html.escape(' '.join(head[2:3]))}</p>", f"<p><em>{html.escape(CMU_CREDIT)}</em></p>"]
    order = {"The paper's claims, checked": ["fig1_humanoid"], "Accuracy against the exact reference": ["errors", "timing"],
             "Dance case study": ["fig3_arm_torso", "fig4_postures", "fig5_no_joining", "fig6_joining", "theta_sweep"]}
    from scabench.report.figures import to_data_uri

    for title, table, note in sections:
        md += [f"## {title}", ""]
        body_html.append(f"<h2>{html.escape(title)}</h2>")
        if note:
            md += [note, ""]
            body_html.append(f"<p>{html.escape(note)}</p>")
        md.append(markdown_table(table if table is not None else pd.DataFrame()))
        body_html.append(table.to_html(index=False, float_format=lambda v: f"{v:.3g}", border=0)
                         if table is not None and len(table) else "<p><em>no rows</em></p>")
        for key in order.get(title, []):
            if key in figs:
                caption, png = figs[key]
                md += [f"![{caption}](figures/{key}.png)", "", f"*{caption}*", ""]
                body_html.append(f'<figure><img src="{to_data_uri(png)}" alt="{html.escape(caption)}">'
                                 f"<figcaption>{html.escape(caption)}</figcaption></figure>")
    md += ["", "Raw tables: `accuracy.csv`, `accuracy_summary.csv`, `hunt.csv`, `dance_metrics.csv`, "
               "`retarget_continuity.csv`, `performance.csv`, per-frame series under `dance/`; provenance in `manifest.json`.", "",
           CMU_CREDIT, ""]
    atomic_write_text(out / "report.md", "\n".join(md))
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
             "table{border-collapse:collapse;font-size:0.85em}td,th{padding:2px 8px;border-bottom:1px solid #ddd}"
             "img{max-width:100%}figcaption{font-style:italic}")
    page = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>scabench report</title>"
            f"<style>{style}</style></head><body>" + "\n".join(body_html)
            + f"<p><em>{html.escape(CMU_CREDIT)}</em></p></body></html>\n")
    atomic_write_text(out / "report.html", page)
