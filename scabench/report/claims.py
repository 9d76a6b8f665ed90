"""The paper's two claims about its case study, decided from the dance metrics.

1. "Self collision free motion is attained by the humanoid for the entire dance" (abstract): holds
   for a run when no frame of it is in collision in the scope.
2. "The discontinuities are removed and a smoother joint path is obtained" (Sec. V.B): holds for a
   joined reading when its correction has no step faster than 1 deg per frame at 120 fps
   (:data:`scabench.motion.metrics.STEP_BAR_DEG_S`) and the reading without the joining has some;
   "no discontinuity to remove" when neither has any.

Each verdict is given at the default theta_col and as the range of the swept theta_col over which it
holds, per scope, clip, reading and collision model.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from scabench.motion.dance import JOINED_BASE, READINGS, SCOPES

__all__ = ["DEFAULT_THETA_DEG", "theta_range", "dance_claims", "claims_summary", "paper_distance_claim"]

DEFAULT_THETA_DEG = 2.0
_COLLISION = "collision-free for the entire dance"
_JOINING = "the joining function removes the discontinuities"


def theta_range(holds: dict) -> str:
    """A readable set of the theta_col values (deg) at which a claim holds, e.g. ``"3-8"``, ``"none"``."""
    thetas = sorted(holds)
    good = [t for t in thetas if holds[t]]
    if not good:
        return "none"
    if len(good) == len(thetas):
        return f"all ({thetas[0]:g}-{thetas[-1]:g})"
    runs, run = [], [good[0]]
    for t in good[1:]:
        if thetas.index(t) == thetas.index(run[-1]) + 1:
            run.append(t)
        else:
            runs.append(run)
            run = [t]
    runs.append(run)
    return ", ".join(f"{r[0]:g}" if len(r) == 1 else f"{r[0]:g}-{r[-1]:g}" for r in runs)


def _joining_verdict(joined, base) -> str:
    if base["correction_steps_over_1deg"] == 0 and joined["correction_steps_over_1deg"] == 0:
        return "no discontinuity to remove"
    return "yes" if joined["correction_steps_over_1deg"] == 0 else "no"


def dance_claims(dance: pd.DataFrame, theta_deg: float = DEFAULT_THETA_DEG) -> pd.DataFrame:
    """Both claims per scope, clip, reading and collision model.

    Parameters
    ----------
    dance : DataFrame
        ``dance_metrics.csv``: one row per clip, collision_model, variant, scope and theta_col_deg.
    theta_deg : float
        The theta_col at which ``holds`` is decided.

    Returns
    -------
    DataFrame
        Columns scope, claim, clip, reading, collision_model, theta_col_deg, measured, holds,
        holds_for_theta_col_deg; the paper's scope first.
    """
    if dance is None or not len(dance) or "scope" not in dance.columns:
        return pd.DataFrame()
    rows = []
    for (scope, clip, model), g in dance.groupby(["scope", "clip", "collision_model"], sort=False):
        by = {(r["variant"], float(r["theta_col_deg"])): r for _, r in g.iterrows()}
        thetas = sorted({t for (_, t) in by})
        at = min(thetas, key=lambda t: abs(t - theta_deg))
        for reading in READINGS:
            if reading == "none" or (reading, at) not in by:
                continue
            r = by[(reading, at)]
            holds = {t: by[(reading, t)]["frames_in_collision"] == 0 for t in thetas if (reading, t) in by}
            rows.append({"scope": scope, "claim": _COLLISION, "clip": clip, "reading": reading,
                         "collision_model": model, "theta_col_deg": at,
                         "measured": f"{int(r['frames_in_collision'])} of {int(r['frames'])} frames in collision, "
                                     f"max penetration {r['max_penetration_m'] * 1000:.1f} mm",
                         "holds": "yes" if holds[at] else "no", "holds_for_theta_col_deg": theta_range(holds)})
        for joined, base in JOINED_BASE.items():
            if (joined, at) not in by or (base, at) not in by:
                continue
            j, b = by[(joined, at)], by[(base, at)]
            verdicts = {t: _joining_verdict(by[(joined, t)], by[(base, t)]) for t in thetas
                        if (joined, t) in by and (base, t) in by}
            rows.append({"scope": scope, "claim": _JOINING, "clip": clip, "reading": f"{joined} vs {base}",
                         "collision_model": model, "theta_col_deg": at,
                         "measured": f"correction steps > 1 deg/frame {int(b['correction_steps_over_1deg'])} -> "
                                     f"{int(j['correction_steps_over_1deg'])}; largest entry/exit jump "
                                     f"{b['entry_jump_max_deg']:.2f}/{b['exit_jump_max_deg']:.2f} -> "
                                     f"{j['entry_jump_max_deg']:.2f}/{j['exit_jump_max_deg']:.2f} deg; filtered jerk "
                                     f"of the correction {b['correction_jerk_rms_filtered_rad_s3']:.3g} -> "
                                     f"{j['correction_jerk_rms_filtered_rad_s3']:.3g} rad/s^3",
                         "holds": verdicts[at],
                         "holds_for_theta_col_deg": theta_range({t: v == "yes" for t, v in verdicts.items()})})
    out = pd.DataFrame(rows)
    if len(out):
        out["scope"] = pd.Categorical(out["scope"], categories=list(SCOPES), ordered=True)
        out = out.sort_values(["scope", "claim", "clip", "collision_model"], kind="stable").reset_index(drop=True)
        out["scope"] = out["scope"].astype(str)
    return out


def claims_summary(claims: pd.DataFrame) -> str:
    """One paragraph answering the paper's two claims in its own scope (arms against the torso)."""
    if claims is None or not len(claims):
        return "No dance was run, so the case study's claims are not checked."
    paper = claims[claims["scope"] == "arms_torso"]
    theta = paper["theta_col_deg"].iloc[0] if len(paper) else DEFAULT_THETA_DEG
    col = paper[(paper["claim"] == _COLLISION) & (paper["reading"] != "iterate+smooth_join")]
    join = paper[paper["claim"] == _JOINING]

    def count(frame, verdict):
        return int((frame["holds"] == verdict).sum())

    per_reading = []
    for reading, g in col.groupby("reading", sort=False):
        per_reading.append(f"{reading} {count(g, 'yes')}/{len(g)}")
    needed = count(join, "yes") + count(join, "no")
    text = (f"In the paper's scope (each arm segment against the torso, the waist and arms controlled) and at "
            f"theta_col = {theta:g} deg, the claim of collision-free motion for the entire dance holds in "
            f"{count(col, 'yes')} of {len(col)} runs of the paper's readings (clip x reading x collision model; per "
            f"reading: {', '.join(per_reading)}). ")
    if needed:
        text += (f"Where a correction made a discontinuity (a step over 1 deg per frame at 120 fps), the joining "
                 f"function removed all of them in {count(join, 'yes')} of {needed} runs; in "
                 f"{count(join, 'no discontinuity to remove')} more there was none to remove. ")
    else:
        text += "No correction in this scope made a discontinuity, so the joining claim has nothing to act on. "
    text += ("The last column gives the theta_col values (deg) at which each verdict holds; the paper gives no "
             "theta_col. Whole-body rows (legs included) are beyond the paper and listed after these.")
    return text


def paper_distance_claim(accuracy: pd.DataFrame) -> pd.DataFrame:
    """The paper's elliptical-capsule distance (arm vs torso) against the exact reference, separated pairs."""
    if accuracy is None or not len(accuracy):
        return pd.DataFrame()
    p = accuracy[(accuracy.backend == "paper") & (accuracy.status == "ok")
                 & (accuracy.pair == "capsule-elliptical_capsule")]
    sep = p[p.reference_distance > 0]
    if not len(sep):
        return pd.DataFrame()
    return pd.DataFrame([{
        "claim": "the paper's elliptical-capsule distance (arm vs torso), separated pairs",
        "measured": f"max |error| {sep.abs_error.max() * 1000:.2f} mm, median error "
                    f"{sep.error.median() * 1000:+.3f} mm, over-estimates in {(sep.error > 1e-9).mean() * 100:.0f}% "
                    f"of {len(sep)} pairs",
        "holds": "exact" if np.all(sep.abs_error < 1e-9) else "approximate"}])
