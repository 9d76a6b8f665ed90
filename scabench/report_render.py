"""Rendering the report folder: figures (PNG), report.md (GitHub) and a self-contained report.html."""

from __future__ import annotations

import gzip
import html
import io
from pathlib import Path

import numpy as np
import pandas as pd

from .atomic import atomic_write_bytes, atomic_write_text

__all__ = ["render_report", "markdown_table"]

MAIN_CLIP = "cmu_94_01_indian_dance"


def markdown_table(frame: pd.DataFrame, floatfmt: str = "{:.3g}") -> str:
    """A GitHub markdown table (no extra dependency)."""
    if frame is None or len(frame) == 0:
        return "_no rows_\n"
    cols = list(frame.columns)

    def cell(v):
        if isinstance(v, (float, np.floating)):
            return "" if np.isnan(v) else floatfmt.format(v)
        return str(v).replace("|", "\\|")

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


def _series(out: Path, clip: str, model: str, variant: str) -> pd.DataFrame | None:
    path = out / "dance" / clip / model / f"series_{variant.replace('+', '_')}.csv.gz"
    if not path.exists():
        return None
    return pd.read_csv(io.BytesIO(gzip.decompress(path.read_bytes())))


def _correction_steps_deg(out: Path, clip: str, model: str, variants) -> dict[str, float]:
    """Largest per-frame step of each variant's correction ``q_variant - q_none`` (deg/frame), NaN where
    the series are missing. The joint steps of the motion itself come from the clip; a discontinuity the
    avoidance adds is a step of the correction."""
    base = _series(out, clip, model, "none")
    steps = {}
    for variant in variants:
        ours = _series(out, clip, model, variant)
        if ours is None or base is None:
            steps[variant] = float("nan")
            continue
        cols = [c for c in ours.columns if c.startswith("q:")]
        correction = ours[cols].to_numpy() - base[cols].to_numpy()
        steps[variant] = float(np.rad2deg(np.abs(np.diff(correction, axis=0)).max())) if len(correction) > 1 else 0.0
    return steps


def _claims(out: Path, summary, dance, accuracy) -> pd.DataFrame:
    rows = []
    if dance is not None and len(dance):
        paper = dance[(dance["collision_model"] == "paper") & dance["variant"].isin(["avoid", "avoid+join"])]
        for _, r in paper.iterrows():
            rows.append({"claim": f"collision-free for the entire dance ({r['clip']}, paper model, {r['variant']})",
                         "measured": f"{int(r['frames_in_collision'])} of {int(r['frames'])} frames in collision, "
                                     f"max penetration {r['max_penetration_m'] * 100:.2f} cm",
                         "holds": "yes" if r["frames_in_collision"] == 0 else "no"})
        for (clip, model), g in dance.groupby(["clip", "collision_model"]):
            g = g.set_index("variant")
            if {"avoid", "avoid+join"} <= set(g.index):
                a, j = g.loc["avoid"], g.loc["avoid+join"]
                steps = _correction_steps_deg(out, clip, model, ("avoid", "avoid+join"))
                step_a, step_j = steps["avoid"], steps["avoid+join"]
                if step_a == 0.0 and step_j == 0.0:
                    holds = "no correction needed"
                else:
                    holds = "yes" if (step_j < step_a and j["jerk_rms_rad_s3"] < a["jerk_rms_rad_s3"]) else "no"
                rows.append({"claim": f"the joining function removes the discontinuities ({clip}, {model} model)",
                             "measured": f"largest step of the correction {step_a:.2f} -> {step_j:.2f} deg/frame; "
                                         f"jerk rms {a['jerk_rms_rad_s3']:.3g} -> {j['jerk_rms_rad_s3']:.3g} rad/s^3",
                             "holds": holds})
    if accuracy is not None and len(accuracy):
        p = accuracy[(accuracy.backend == "paper") & (accuracy.status == "ok")
                     & (accuracy.pair == "capsule-elliptical_capsule")]
        sep = p[p.reference_distance > 0]
        if len(sep):
            rows.append({"claim": "the paper's elliptical-capsule distance (arm vs torso), separated pairs",
                         "measured": f"max |error| {sep.abs_error.max() * 1000:.2f} mm, median error "
                                     f"{sep.error.median() * 1000:+.3f} mm, over-estimates in "
                                     f"{(sep.error > 1e-9).mean() * 100:.0f}% of {len(sep)} pairs",
                         "holds": "exact" if sep.abs_error.max() < 1e-9 else "approximate"})
    return pd.DataFrame(rows)


def _figures(out: Path, accuracy, dance, clips) -> dict[str, tuple[str, bytes]]:
    """name -> (caption, png bytes); sections without data are left out."""
    try:
        from . import figures as fig
    except ImportError:  # pragma: no cover
        return {}
    from .humanoid import load_humanoid

    model = load_humanoid()
    made = {}
    made["fig1_humanoid"] = ("Fig. 1: the Table II humanoid and its collision volumes (zero posture).",
                             fig.humanoid_figure(model, np.zeros(model.n_dof)))
    clip = MAIN_CLIP if MAIN_CLIP in clips else (clips[0] if clips else None)
    if clip is not None:
        series = {v: _series(out, clip, "exact", v) for v in ("none", "avoid", "avoid+join", "ours")}
        series = {k: v for k, v in series.items() if v is not None}
        if series:
            any_s = next(iter(series.values()))
            fps = float(dance.loc[dance["clip"] == clip, "fps"].iloc[0]) if dance is not None and len(dance) else 120.0
            t = any_s.frame.to_numpy() / fps
            arm_torso = [c for c in any_s.columns if c.startswith("d:") and "left_" in c and "torso" in c]
            made["fig3_arm_torso"] = (
                f"Fig. 3: minimum left arm-torso distance over {clip} (exact model), without and with avoidance.",
                fig.distance_over_time_figure(t, {k: 100 * v[arm_torso].min(axis=1).to_numpy() for k, v in series.items()},
                                              band=2.0, title=f"left arm vs torso, {clip} (cm)"))
            if "none" in series and "avoid" in series:
                d0 = series["none"][[c for c in any_s.columns if c.startswith("d:")]].min(axis=1).to_numpy()
                k = int(np.argmin(d0))
                qcols = [c for c in any_s.columns if c.startswith("q:")]
                made["fig4_postures"] = (
                    f"Fig. 4: posture at the deepest collision (frame {k}), without (a) and with (b) avoidance.",
                    fig.posture_pair_figure(model, series["none"][qcols].to_numpy()[k],
                                            series["avoid"][qcols].to_numpy()[k], f"{clip}, frame {k}"))
            names = ["q:left_shoulder_abduction", "q:left_shoulder_rotation"]
            for key, variants, caption in (
                ("fig5_no_joining", ("none", "avoid"), "Fig. 5: left arm joint angles without the joining function."),
                ("fig6_joining", ("none", "avoid+join", "ours"), "Fig. 6: left arm joint angles with the joining "
                                                                  "function (paper) and our continuous blend."),
            ):
                angles = {v: np.rad2deg(series[v][names].to_numpy()) for v in variants if v in series}
                if angles:
                    made[key] = (caption, fig.joint_angles_figure(t, angles, [n[2:] for n in names],
                                                                   title=clip))
    if accuracy is not None and len(accuracy):
        made["errors"] = ("|error| against the exact reference per backend and pair type (log10 m).",
                          fig.error_distribution_figure(accuracy))
        made["timing"] = ("Median time per query per backend (harness per-call, microseconds).",
                          fig.time_per_query_figure(accuracy))
    for name, (_, png) in made.items():
        atomic_write_bytes(out / "figures" / f"{name}.png", png)
    return made


def _performance_targets():
    """The performance issue's target table from the newest ``make bench-check`` / ``make bench`` JSON."""
    import json

    from .benchcheck import latest_results, targets_table

    path = latest_results()
    title = "Performance targets (benchmarks, coal in the same run)"
    if path is None:
        return title, None, "Not measured: run `make bench-check` (or `make bench`) before the report."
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


def render_report(out: Path, manifest: dict, accuracy, summary, hunt, dance, perf, clips, continuity=None) -> None:
    """Write figures, report.md and report.html into ``out``."""
    from .data import CMU_CREDIT
    from .suite import PERF_REPEATS

    figs = _figures(out, accuracy, dance, clips)
    claims = _claims(out, summary, dance, accuracy)
    acc = _accuracy_table(summary)
    dance_cols = ["clip", "collision_model", "variant", "frames", "max_penetration_m", "frames_in_collision",
                  "penetration_integral_m_s", "jerk_rms_rad_s3", "jerk_max_rad_s3", "max_joint_step_rad",
                  "tracking_rms_rad", "wrist_error_rms_m", "elbow_error_rms_m", "runtime_s"]
    dance_t = dance[[c for c in dance_cols if c in dance.columns]] if dance is not None and len(dance) else dance
    skipped = pd.DataFrame(manifest["skipped"] + [{"section": f["kind"], "what": f["key"], "why": f["error"]}
                                                  for f in manifest["unit_failures"]])
    sections = [
        ("The paper's claims, checked", claims, None),
        ("Accuracy against the exact reference", acc,
         "Per pair type and backend over all distance categories; `with_distance` excludes pairs a backend "
         "marked unsupported or reported without a signed distance (never counted as 0)."),
        ("Hunter findings", hunt, "Worst |error| found by a hypothesis search per backend and pair type; minimal "
                                  "counterexamples are in `found/`."),
        ("Dance case study", dance_t, "Metrics measured with the exact model after each variant's correction; "
                                      "jerk is the third difference of the joint angles at the clip's rate (not "
                                      "resampled)." if clips else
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
        _performance_targets(),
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
             "Dance case study": ["fig3_arm_torso", "fig4_postures", "fig5_no_joining", "fig6_joining"]}
    from .figures import to_data_uri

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
