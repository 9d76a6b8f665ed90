"""Rendering the report folder: figures (PNG and SVG), report.md (GitHub) and a self-contained report.html.

The report is a list of blocks (headings, paragraphs, tables, figures) rendered twice, to markdown and
to HTML, so the two say the same thing. Paragraph text may hold `code` spans and [links](#anchor);
the HTML converts both, and nothing else of markdown reaches it.
"""

from __future__ import annotations

import gzip
import html
import io
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from scabench.atomic import atomic_write_bytes, atomic_write_text

__all__ = ["render_report", "markdown_table", "html_table", "inline_html", "anchor", "fmt_mm", "Block"]

MAIN_CLIP = "cmu_94_01_indian_dance"
#: Errors (mm) at or below this print as "<= 1e-09" (rounding of a metre-scale double), exact zeros as 0.
EXACT_MM = 1e-9
NOT_SUPPORTED = "not supported"
#: Captions of the figures whose wording does not depend on the run.
CAPTIONS = {
    "fig1_humanoid": "Fig. 1: the Table II humanoid and its collision volumes (zero posture).",
    "errors": (
        "|error| in mm against the exact reference, one panel per pair type, every answered case of every "
        "backend (dots; the bar is the worst case). The reference is the black zero line; answers within "
        "1e-12 m of it (rounding of a double) sit on it as crosses. Symmetric-log axis, linear below 1e-9 mm."),
    "error_vs_resolution": (
        "Worst and median |error| (mm) of the tessellated backends against the vertices per shape of "
        "their tessellation level, for the BVH meshes and the convex hulls, with the tessellations' "
        "Hausdorff bound H_A + H_B (grey: median and 99th percentile over the level's cases)."),
    "performance": (
        "Time per pair (ns, log scale) per pair type, measured in one process: the exact batch kernels and "
        "the paper variant per pair of a batch, coal's raw call per pair, and each library per call through "
        "its adapter (open markers; the adapter's input checks and output validation included)."),
    "performance_history": (
        "Each benchmark's kernel time over coal's per-call time (same run) across the recorded commits, one "
        "panel per benchmark size; below the dashed line the kernel is faster than coal."),
}


def anchor(title: str) -> str:
    """The HTML id (and GitHub's heading anchor) of a section title."""
    text = re.sub(r"[^\w\- ]", "", title.lower()).strip()
    return re.sub(r"\s", "-", text)


def fmt_mm(value) -> str:
    """An error or distance in mm: 3 significant figures, exact zeros as ``0``, rounding-level values as
    ``<= 1e-09``, missing as empty."""
    if isinstance(value, str):
        return value
    if value is None or (isinstance(value, (float, np.floating)) and np.isnan(value)):
        return ""
    v = float(value)
    if v == 0.0:
        return "0"
    if abs(v) <= EXACT_MM:
        return f"<= {EXACT_MM:g}"
    return f"{v:.3g}"


def _cell(value, fmt=None) -> str:
    if fmt is not None:
        return fmt(value)
    if isinstance(value, (float, np.floating)):
        if np.isnan(value):
            return ""
        return f"{value:.3g}"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    return str(value)


def markdown_table(frame: pd.DataFrame, floatfmt: str = "{:.3g}", formats: dict | None = None) -> str:
    """A GitHub markdown table (no extra dependency); cell text is HTML-escaped, so a path or a name
    holding ``<`` or ``&`` cannot inject markup into the rendered page.

    Parameters
    ----------
    frame : DataFrame
    floatfmt : str
        Format of float cells without a column formatter.
    formats : dict, optional
        column -> callable(value) -> str.
    """
    if frame is None or len(frame) == 0:
        return "_no rows_\n"
    cols = list(frame.columns)
    formats = formats or {}

    def cell(c, v):
        if c not in formats and isinstance(v, (float, np.floating)) and not np.isnan(v):
            text = floatfmt.format(v)
        else:
            text = _cell(v, formats.get(c))
        return html.escape(text, quote=False).replace("|", "\\|")

    lines = ["| " + " | ".join(html.escape(str(c), quote=False) for c in cols) + " |", "|" + "---|" * len(cols)]
    for _, row in frame.iterrows():
        lines.append("| " + " | ".join(cell(c, row[c]) for c in cols) + " |")
    return "\n".join(lines) + "\n"


def html_table(frame: pd.DataFrame, formats: dict | None = None) -> str:
    """The same table as :func:`markdown_table`, as HTML (cells escaped)."""
    if frame is None or len(frame) == 0:
        return "<p><em>no rows</em></p>"
    formats = formats or {}
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in frame.columns)
    body = []
    for _, row in frame.iterrows():
        cells = "".join(f"<td>{html.escape(_cell(row[c], formats.get(c)))}</td>" for c in frame.columns)
        body.append(f"<tr>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


_CODE = re.compile(r"`([^`]+)`")
_LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")


def inline_html(text: str) -> str:
    """Paragraph text to HTML: escaped, with `code` spans as ``<code>`` and [text](href) as links."""
    out, pos = [], 0
    pattern = re.compile(f"{_CODE.pattern}|{_LINK.pattern}")
    for m in pattern.finditer(text):
        out.append(html.escape(text[pos:m.start()], quote=False))
        if m.group(1) is not None:
            out.append(f"<code>{html.escape(m.group(1), quote=False)}</code>")
        else:
            out.append(f'<a href="{html.escape(m.group(3))}">{inline_html(m.group(2))}</a>')
        pos = m.end()
    out.append(html.escape(text[pos:], quote=False))
    return "".join(out)


@dataclass
class Block:
    """One piece of the report: ``kind`` is ``h2``, ``h3``, ``p``, ``table`` or ``figure``."""

    kind: str
    text: str = ""
    table: pd.DataFrame | None = None
    formats: dict = field(default_factory=dict)
    figure: str = ""


def _to_markdown(blocks: list[Block], figs: dict) -> list[str]:
    md = []
    for b in blocks:
        if b.kind in ("h2", "h3"):
            md += [f"{'#' * int(b.kind[1])} {b.text}", ""]
        elif b.kind == "p":
            md += [b.text, ""]
        elif b.kind == "table":
            md += [markdown_table(b.table, formats=b.formats)]
        elif b.kind == "figure" and b.figure in figs:
            caption = figs[b.figure][0]
            md += [f"![{caption}](figures/{b.figure}.png)", "",
                   f"*{caption}* ([SVG](figures/{b.figure}.svg))", ""]
    return md


def _to_html(blocks: list[Block], figs: dict) -> list[str]:
    from scabench.report.figures import to_data_uri

    body = []
    for b in blocks:
        if b.kind in ("h2", "h3"):
            body.append(f'<{b.kind} id="{anchor(b.text)}">{html.escape(b.text)}</{b.kind}>')
        elif b.kind == "p":
            body.append(f"<p>{inline_html(b.text)}</p>")
        elif b.kind == "table":
            body.append(html_table(b.table, b.formats))
        elif b.kind == "figure" and b.figure in figs:
            caption, png = figs[b.figure]
            body.append(f'<figure id="fig-{b.figure}"><img src="{to_data_uri(png)}" alt="{html.escape(caption)}">'
                        f"<figcaption>{inline_html(caption)}</figcaption></figure>")
    return body


def _toc(blocks: list[Block]) -> tuple[list[str], str]:
    """The table of contents of the ``h2`` blocks: markdown lines and an HTML ``<nav>``."""
    titles = [b.text for b in blocks if b.kind == "h2"]
    md = ["Contents: " + " · ".join(f"[{t}](#{anchor(t)})" for t in titles), ""]
    items = "".join(f'<li><a href="#{anchor(t)}">{html.escape(t)}</a></li>' for t in titles)
    return md, f'<nav id="contents"><h2>Contents</h2><ol>{items}</ol></nav>'

def _series(out: Path, clip: str, model: str, variant: str, scope: str = "arms_torso") -> pd.DataFrame | None:
    from scabench.motion.dance_units import series_name

    path = out / "dance" / clip / model / series_name(variant, scope)
    if not path.exists():
        return None
    return pd.read_csv(io.BytesIO(gzip.decompress(path.read_bytes())))




def _write_figures(out: Path, made: dict) -> None:
    from scabench.report.figures import FORMATS

    for name, (_, fig) in made.items():
        for fmt in FORMATS:
            atomic_write_bytes(out / "figures" / f"{name}.{fmt}", fig.as_format(fmt))


def _figures(out: Path, accuracy, dance, clips, perf, history) -> dict:
    """name -> (caption, Rendered figure); sections without data are left out."""
    from scabench.motion.humanoid import load_humanoid
    from scabench.report import figures as fig

    model = load_humanoid()
    made = {"fig1_humanoid": (CAPTIONS["fig1_humanoid"], fig.humanoid_figure(model, np.zeros(model.n_dof)))}
    if clips:
        made.update(_dance_figures(out, model, dance, clips))
    if accuracy is not None and len(accuracy):
        made["errors"] = (CAPTIONS["errors"], fig.error_distribution_figure(accuracy))
        if "tessellation" in accuracy.columns and accuracy["tessellation"].notna().any():
            made["error_vs_resolution"] = (CAPTIONS["error_vs_resolution"], fig.error_vs_resolution_figure(accuracy))
    if perf is not None and len(perf):
        made["performance"] = (CAPTIONS["performance"], fig.performance_figure(perf))
    if history is not None and len(history):
        made["performance_history"] = (CAPTIONS["performance_history"], fig.history_figure(history))
    _write_figures(out, made)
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
    from scabench.motion.dance import VARIANTS, DanceConfig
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
    lines = {k: 1e3 * v[arm_torso].min(axis=1).to_numpy()[window] for k, v in series.items()
             if k in ("none", "avoid", "avoid+join", "avoid+join_band", "accumulate")}
    made["fig3_arm_torso"] = (
        f"Fig. 3: minimum {side} arm-torso distance around the largest correction event of {where}; the arm and "
        f"clip where avoidance corrects the most frames ({n_frames}).",
        fig.distance_over_time_figure(t[window], lines, band=1e3 * DanceConfig().threshold_m, title=f"{side} arm vs torso (mm), {clip}"))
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




def _to_mm(frame: pd.DataFrame | None, columns: dict) -> pd.DataFrame | None:
    """Metre columns as mm, renamed (``columns``: old name -> new name)."""
    if frame is None or not len(frame):
        return frame
    f = frame.copy()
    for old, new in columns.items():
        if old in f.columns:
            f[new] = 1e3 * pd.to_numeric(f[old], errors="coerce")
            f = f.drop(columns=old) if new != old else f
    return f[[columns.get(c, c) for c in frame.columns if columns.get(c, c) in f.columns]]


def _accuracy_display(table: pd.DataFrame) -> pd.DataFrame:
    """The condensed accuracy table with "not supported" / "no signed answer" in place of numbers."""
    if table is None or not len(table):
        return pd.DataFrame()
    rows = []
    for _, r in table.iterrows():
        row = {"backend": r["backend"], "pair": r["pair"], "cases": int(r["cases"]),
               "supported_%": f"{r['supported_pct']:.0f}", "answered": int(r["answered"])}
        if r["supported_pct"] == 0:
            blank = NOT_SUPPORTED
        elif r["answered"] == 0:
            blank = "no signed answer"
        else:
            blank = None
        row["worst_error_mm"] = blank or fmt_mm(r["worst_error_mm"])
        row["median_error_mm"] = blank or fmt_mm(r["median_error_mm"])
        row["sign_errors"] = blank or str(int(r["sign_errors"]))
        row["median_time_per_call_us"] = blank or f"{r['median_time_us']:.3g}"
        rows.append(row)
    return pd.DataFrame(rows)


def _default_levels(table: pd.DataFrame) -> pd.DataFrame:
    """The rows of the accuracy table less the other levels of a tessellation whose default level is there."""
    from scabench.backends import at_default_level

    if table is None or not len(table):
        return table
    return table[table["backend"].astype(str).isin(at_default_level(table["backend"].unique()))]


def _matrix_display(table: pd.DataFrame) -> pd.DataFrame:
    """Backend x pair type: worst error (mm), with the sign errors where there are any."""
    from scabench.report.summary import peer_matrix, short_pair

    worst, signs = peer_matrix(table)
    if worst is None or not len(worst):
        return pd.DataFrame()
    support = table.pivot(index="backend", columns="pair", values="supported_pct").reindex_like(worst)
    out = pd.DataFrame(index=worst.index)
    for pair in worst.columns:
        cells = []
        for be in worst.index:
            if support.loc[be, pair] == 0:
                cells.append("n/s")
            elif np.isnan(worst.loc[be, pair]):
                cells.append("no answer")
            else:
                n = int(signs.loc[be, pair])
                cells.append(fmt_mm(worst.loc[be, pair]) + (f" ({n} sign)" if n else ""))
        out[short_pair(pair)] = cells
    return out.reset_index().rename(columns={"backend": "backend \\ pair"})


def _claims_display(claims: pd.DataFrame) -> pd.DataFrame:
    from scabench.report.summary import claims_overview

    over = claims_overview(claims)
    if not len(over):
        return pd.DataFrame()
    table: dict = {}
    for _, r in over.iterrows():
        reading = str(r["reading"]).split(" vs ")[0]
        cell = f"{r['holds']} of {r['runs']}"
        if r["nothing_to_remove"]:
            cell += f" ({r['nothing_to_remove']} had none to remove)"
        table.setdefault(reading, {})[r["claim"]] = cell
    claims_order = list(dict.fromkeys(over["claim"]))
    return pd.DataFrame([{"reading": k, **{c: v.get(c, "not a joined reading") for c in claims_order}}
                         for k, v in table.items()])


def _summary_blocks(acc_table, legend, perf, all_claims, accuracy, hunt) -> list[Block]:
    from scabench.backends.tessellation import DEFAULT_LEVEL
    from scabench.report.claims import DEFAULT_THETA_DEG, paper_distance_claim
    from scabench.report.summary import (
        PAIR_ABBREVIATIONS,
        independent_agreement,
        short_pair,
        speed_ratios,
        speed_sentence,
    )

    blocks = [Block("h2", "Summary"),
              Block("p", "Distances and errors in mm; times in ns per pair (performance) or µs per call (the "
                         "harness). Each paragraph links to its section.")]
    blocks.append(Block("h3", "Is the reference exact?"))
    libs = dict(zip(legend["backend"], legend["library"], strict=True)) if len(legend) else {}
    agree = independent_agreement(acc_table, libs)
    text = ("The reference's agreement with the independent oracle (a certified support-function search that "
            "shares no code with the kernels) is measured by the test suite, `tests/test_oracle_agreement.py` "
            "(`make test`; a larger sweep in `make test-slow`), not in this run. ")
    if len(agree):
        text += ("In this run, the independent backend closest to the reference, per pair type (worst case over "
                 "its answered cases): " + "; ".join(
                     f"{short_pair(r.pair)} {r.backend} {fmt_mm(r.worst_error_mm)} mm"
                     for r in agree.itertuples()) + ". Pair types with an elliptical capsule have no library "
                 "primitive, so only tessellations answer them. See [Accuracy](#accuracy-against-the-exact-reference).")
    blocks.append(Block("p", text))
    blocks.append(Block("h3", "How far is each peer from the reference?"))
    blocks.append(Block("p", "Worst |error| (mm) per backend and pair type over every distance category, with the "
                             "number of answers whose sign differs from the reference's where there are any; n/s: "
                             "the backend has no model of the pair. Pair types: " + ", ".join(
                                 f"{v} {k.replace('_', ' ')}" for k, v in PAIR_ABBREVIATIONS.items())
                        + f". Tessellations at their default level ({DEFAULT_LEVEL}) where the run has it; every level: "
                          "[Accuracy](#accuracy-against-the-exact-reference) and its error-against-resolution figure. "
                          "Names: [Backends](#backends)."))
    blocks.append(Block("table", table=_matrix_display(_default_levels(acc_table))))
    dist = paper_distance_claim(accuracy)
    if len(dist):
        blocks.append(Block("p", f"The paper's elliptical-capsule distance (arm vs torso, separated pairs): "
                                 f"{dist['measured'].iloc[0]}; see [The paper's distance](#the-papers-distance)."))
    blocks.append(Block("h3", "How fast are the kernels next to coal?"))
    blocks.append(Block("p", speed_sentence(speed_ratios(perf)) + " Same-run timing, one process: "
                             "[Performance (same run)](#performance-same-run); across commits: "
                             "[Performance history](#performance-history)."))
    blocks.append(Block("h3", "What does the case study conclude?"))
    over = _claims_display(all_claims)
    if len(over):
        blocks.append(Block("p", "In the paper's scope (each arm against the torso), at theta_col = "
                                 f"{DEFAULT_THETA_DEG:g} deg: in how many runs (clip x collision model) each claim "
                                 "holds, per reading of the paper. Per run and theta_col: [The paper's claims, "
                                 "checked](#the-papers-claims-checked)."))
        blocks.append(Block("table", table=over))
    else:
        blocks.append(Block("p", "No dance was run, so the case study's claims are not checked."))
    return blocks


def _history_blocks(history_path: Path | None, table) -> list[Block]:
    blocks = [Block("h2", "Performance history")]
    if history_path is None:
        blocks.append(Block("p", "Not shown: `make bench-record` appends a benchmark run to "
                                 "`tests/benchmarks/history.jsonl`, and `scabench run --history "
                                 "tests/benchmarks/history.jsonl` plots it here (`make report` passes it)."))
        return blocks
    if table is None or not len(table):
        blocks.append(Block("p", f"`{history_path.name}` holds no record yet (`make bench-record` appends one)."))
        return blocks
    records = table.drop_duplicates("order")
    machines = sorted(set(records["machine"]))
    blocks.append(Block("p", f"{len(records)} recorded runs in `{history_path.name}` from {records['commit'].iloc[0]} "
                             f"({str(records['date'].iloc[0])[:10]}) to {records['commit'].iloc[-1]} "
                             f"({str(records['date'].iloc[-1])[:10]}); machines: {', '.join(machines)}. Ratios of "
                             "different machines compare only roughly; absolute times not at all."))
    blocks.append(Block("figure", figure="performance_history"))
    return blocks


def render_report(out: Path, manifest: dict, accuracy, summary, hunt, dance, perf, clips, continuity=None,
                  benchmarks: Path | None = None, history: Path | None = None) -> None:
    """Write figures (PNG and SVG), report.md and report.html into ``out``.

    Parameters
    ----------
    out : Path
        The report folder.
    manifest : dict
        Provenance (:data:`scabench.report.run.MANIFEST_KEYS`).
    accuracy, summary, hunt, dance, perf, continuity : DataFrame
        The raw tables of the run (``summary`` is ``accuracy_summary.csv``).
    clips : list of str
        The clips the dance ran on.
    benchmarks : Path, optional
        A pytest-benchmark JSON for the performance-targets section.
    history : Path, optional
        A performance history (:mod:`scabench.perf.history`) for the performance-history section.
    """
    from scabench.report.claims import dance_claims
    from scabench.report.legend import backend_legend
    from scabench.report.summary import accuracy_table

    history_table = None
    if history is not None:
        from scabench.perf.history import history_table as make_table
        from scabench.perf.history import read_history

        history_table = make_table(read_history(history))
    figs = _figures(out, accuracy, dance, clips, perf, history_table)
    all_claims = dance_claims(dance)
    acc_table = accuracy_table(accuracy)
    names = list(dict.fromkeys(list(accuracy["backend"].astype(str)) if accuracy is not None and len(accuracy) else []))
    legend = backend_legend(names, accuracy)
    dance_t, hunt_t, readings, skipped = _display_tables(manifest, hunt, dance)
    blocks = _summary_blocks(acc_table, legend, perf, all_claims, accuracy, hunt)
    blocks += _legend_blocks(legend)
    blocks += _paper_blocks(all_claims, readings, accuracy)
    blocks += _accuracy_blocks(acc_table, hunt_t)
    blocks += _dance_blocks(dance_t, continuity, dance, clips)
    blocks += _performance_blocks(perf, benchmarks)
    blocks += _history_blocks(history, history_table)
    blocks += [Block("h2", "Skipped"), Block("table", table=skipped)]
    blocks = [b for b in blocks if not (b.kind == "p" and not b.text)]
    _write_pages(out, manifest, blocks, figs)


def _legend_blocks(legend) -> list:
    return [
        Block("h2", "Backends"),
        Block("p", "Every backend name in the tables. `library`: the library and version the run used; `computes`: "
                   "what its distance is; `signed`: whether penetrating pairs get a negative distance (measured on "
                   "this run's penetrating cases); `tessellation`: the level (`name@level`), its vertex counts and the "
                   "measured Hausdorff error of its shapes; `supports`: the pair types it models (others read \"not "
                   "supported\")."),
        Block("table", table=legend),
    ]


def _paper_blocks(all_claims, readings, accuracy) -> list:
    """The paper's claims in its scope, the readings, the whole body, the paper's distance."""
    from scabench.report.claims import claims_summary, paper_distance_claim

    claim_cols = ["claim", "clip", "reading", "collision_model", "theta_col_deg", "measured", "holds",
                  "holds_for_theta_col_deg"]
    paper_claims = all_claims[all_claims["scope"] == "arms_torso"][claim_cols] if len(all_claims) else None
    body_claims = all_claims[all_claims["scope"] == "whole_body"][claim_cols] if len(all_claims) else None
    B = Block
    return [
        B("h2", "The paper's claims, checked"),
        B("p", claims_summary(all_claims) + " Each row is one reading of the paper (the readings and the sentences "
               "they rest on are listed below) at the default theta_col."),
        B("table", table=paper_claims),
        B("figure", figure="fig1_humanoid"),
        B("h2", "Readings of the paper"),
        B("p", "Where the paper can be read more than one way, each reading is a named variant; the law reacts to the "
               "arm-torso pairs in the paper's scope and to every pair (Table I's rules) in the whole-body scope."),
        B("table", table=readings),
        B("h2", "Beyond the paper: the whole body"),
        B("p", "The same claims counted on every pair of the model, legs included; the paper investigates only the "
               "arms against the torso."),
        B("table", table=body_claims),
        B("h2", "The paper's distance"),
        B("table", table=paper_distance_claim(accuracy)),
    ]


def _accuracy_blocks(acc_table, hunt_t) -> list:
    B = Block
    return [
        B("h2", "Accuracy against the exact reference"),
        B("p", "One row per backend and pair type over every distance category (the reference itself is the zero "
               "of every error and is left out). `supported_%`: cases the backend models; `answered`: cases with a "
               "signed distance (unsupported pairs and answers that are not a signed distance are never counted as "
               "0); errors over the answered cases, in mm (`<= 1e-09`: within rounding of a double); `sign_errors`: "
               "answers of the opposite sign where the reference is not within 1e-9 m of contact; "
               "`median_time_per_call_us`: the harness's time per call (the adapter and its checks included, not "
               "a kernel speed: see the performance section). Every case is in `accuracy.csv`."),
        B("table", table=_accuracy_display(acc_table)),
        B("figure", figure="errors"),
        B("figure", figure="error_vs_resolution"),
        B("h2", "Hunter findings"),
        B("p", "Worst |error| (mm) found by a hypothesis search per backend and pair type; minimal counterexamples "
               "are in `found/`."),
        B("table", table=hunt_t, formats={c: fmt_mm for c in ("worst_abs_error_mm", "minimal_abs_error_mm")}),
    ]


def _dance_blocks(dance_t, continuity, dance, clips) -> list:
    """The dance metrics and figures, and the retargeting's continuity."""
    from scabench.motion.metrics import CUTOFF_HZ
    from scabench.report.claims import DEFAULT_THETA_DEG

    B = Block
    return [
        B("h2", "Dance case study"),
        B("p", "Metrics measured with the exact model after each variant's correction, at "
               f"theta_col = {DEFAULT_THETA_DEG:g} deg (every theta_col of the sweep is in `dance_metrics.csv`), per "
               "scope: penetration (mm) over the scope's pairs, jerk and discontinuities over its joints. Jerk is the "
               "third difference at the clip's rate, raw and after a zero-phase 4th-order Butterworth low-pass at "
               f"{CUTOFF_HZ:g} Hz; a correction event is a run of frames in which the correction is active, with the "
               "jump of its joint at entry and at exit." if clips else
               "Not run: no clip was found. The Skipped table says where the clips were looked for; see the README's "
               "data section."),
        B("table", table=dance_t),
        *[B("figure", figure=k) for k in ("fig3_arm_torso", "fig4_postures", "fig5_no_joining", "fig6_joining",
                                           "theta_sweep")],
        B("h2", "Retargeting continuity"),
        B("p", "The uncorrected (`none`) motion of each clip: the capture's fastest limb segment (rad/s, measured on "
               "the segments, independent of any joint chart), steps where the capture itself moves faster than "
               "30 rad/s, frames where the IK's 25 rad/s actuator bound held a joint back, the fastest joint, the "
               "wrist and elbow tracking error (mm), and every joint step faster than 30 rad/s where the capture is "
               "slower (a jump the retargeting made; none is averaged into the metrics above without being listed "
               "here)." if clips else ""),
        B("table", table=_continuity_table(continuity, dance)),
    ]


def _performance_blocks(perf, benchmarks) -> list:
    """The same-run timing table and figure, and the benchmark targets."""
    from scabench.perf.timing import PER_CALL_SAMPLE, PERF_REPEATS

    B = Block
    title, targets, note = _performance_targets(benchmarks)
    return [
        B("h2", "Performance (same run)"),
        B("p", "Time per pair in ns, measured in one process, best of "
               f"{PERF_REPEATS} runs each, on random pairs of the accuracy suite's sizes: the exact batch kernels "
               "(`kernel_ns_per_pair`) and the paper variant per pair of a batch, coal's raw `coal.distance` call "
               "(`coal_ns_per_pair`, geometry built beforehand; `coal_over_kernel` = coal / kernel, above 1 the "
               "kernel is faster) and each other library's own query per call (`*_ns_per_call`, its objects built "
               f"beforehand, on a hundredth of the pairs, at most {PER_CALL_SAMPLE}). Empty cells: the library has "
               "no model of the pair, is not installed or is not among the run's backends."),
        B("table", table=perf),
        B("figure", figure="performance"),
        B("h2", title), B("p", note), B("table", table=targets),
    ]


def _write_pages(out: Path, manifest: dict, blocks: list, figs: dict) -> None:
    """report.md and the self-contained report.html: provenance, contents, the blocks, the raw files."""
    from scabench.motion.data import CMU_CREDIT

    git = manifest["git"]
    v = manifest["versions"]
    commit = (f"Commit `{git['commit']}`{' (dirty)' if git['dirty'] else ''}" if git["commit"]
              else "Commit unknown (an installed package, not a git checkout)")
    prov = (f"{commit}; Python {v['python']}, numpy {v['numpy']}, "
            f"python-fcl {v.get('python-fcl')}, coal {v.get('coal')}, trimesh {v.get('trimesh')}; "
            f"{manifest['machine']['cpu']} ({manifest['machine']['cores']} cores); seed {manifest['seed']}; "
            f"{manifest['started']} to {manifest['finished']}.")
    toc_md, toc_html = _toc(blocks)
    tail = ("Raw tables: `accuracy.csv`, `accuracy_summary.csv`, `hunt.csv`, `dance_metrics.csv`, "
            "`retarget_continuity.csv`, `performance.csv`, per-frame series under `dance/`; figures as PNG and SVG "
            "under `figures/`; provenance in `manifest.json`.")
    md = [f"# scabench report: {out.name}", "", prov, "", CMU_CREDIT, "", *toc_md, *_to_markdown(blocks, figs),
          "", tail, "", CMU_CREDIT, ""]
    atomic_write_text(out / "report.md", "\n".join(md))
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;line-height:1.4}"
             "table{border-collapse:collapse;font-size:0.85em;margin:0.5em 0}td,th{padding:2px 8px;"
             "border-bottom:1px solid #ddd;text-align:left;vertical-align:top}th{background:#f4f4f4}"
             "code{background:#f4f4f4;padding:0 3px;border-radius:3px}img{max-width:100%}"
             "figcaption{font-style:italic;font-size:0.9em}nav#contents{background:#fafafa;border:1px solid #ddd;"
             "padding:0.3em 1em}nav#contents h2{margin:0.3em 0}")
    body = [f"<h1>scabench report: {html.escape(out.name)}</h1>", f"<p>{inline_html(prov)}</p>",
            f"<p><em>{html.escape(CMU_CREDIT)}</em></p>", toc_html, *_to_html(blocks, figs),
            f"<p>{inline_html(tail)}</p>", f"<p><em>{html.escape(CMU_CREDIT)}</em></p>"]
    page = ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>scabench report: "
            f"{html.escape(out.name)}</title><style>{style}</style></head><body>" + "\n".join(body) + "</body></html>\n")
    atomic_write_text(out / "report.html", page)


def _display_tables(manifest: dict, hunt, dance) -> tuple:
    """The dance table at the default theta_col and the hunt table, in mm; the readings; what was skipped."""
    from scabench.motion.dance import READINGS
    from scabench.report.claims import DEFAULT_THETA_DEG

    dance_cols = ["scope", "clip", "collision_model", "variant", "frames", "max_penetration_m", "frames_in_collision",
                  "penetration_integral_m_s", "jerk_rms_rad_s3", "jerk_rms_filtered_rad_s3",
                  "correction_jerk_rms_filtered_rad_s3", "correction_events", "entry_jump_max_deg",
                  "exit_jump_max_deg", "correction_steps_over_1deg", "tracking_rms_rad", "wrist_error_rms_m",
                  "runtime_s"]
    dance_t = dance
    if dance is not None and len(dance):
        at = dance[np.isclose(dance["theta_col_deg"], DEFAULT_THETA_DEG)] if "theta_col_deg" in dance else dance
        dance_t = _to_mm(at[[c for c in dance_cols if c in at.columns]],
                         {"max_penetration_m": "max_penetration_mm", "penetration_integral_m_s": "penetration_integral_mm_s",
                          "wrist_error_rms_m": "wrist_error_rms_mm"})
    hunt_t = _to_mm(hunt, {"worst_abs_error": "worst_abs_error_mm", "reference_distance": "reference_distance_mm",
                           "backend_distance": "backend_distance_mm", "minimal_abs_error": "minimal_abs_error_mm"})
    readings = pd.DataFrame([{"reading": r.name, "rests on": r.rests_on} for r in READINGS.values()])
    skipped = pd.DataFrame(manifest["skipped"] + [{"section": f["kind"], "what": f["key"], "why": f["error"]}
                                                  for f in manifest["unit_failures"]])
    return dance_t, hunt_t, readings, skipped
