"""Running the dance case study on a clip and writing its outputs (time series and metrics.json)."""

from __future__ import annotations

import dataclasses
import functools
import gzip
import json
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd

from scabench.atomic import atomic_write_bytes, atomic_write_json, atomic_write_text
from scabench.motion.dance import SCOPES, VARIANTS, DanceConfig, correct_trajectory, dance_metrics, scope_rows
from scabench.motion.data import CMU_CREDIT
from scabench.motion.humanoid import load_humanoid, retarget_clip
from scabench.motion.humanoid.continuity import DEFAULT_SPEED_BAR, joint_jumps, mocap_speed
from scabench.motion.mocap.skeleton_map import load_skeleton_map
from scabench.runs.units import Unit, run_units

__all__ = ["dance_unit", "run_dance", "METRIC_KEYS", "clip_label", "continuity_unit", "THETA_SWEEP_DEG"]

#: The theta_col values (degrees) of the report's sensitivity sweep; the paper gives none.
THETA_SWEEP_DEG = (0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0)

METRIC_KEYS = (
    "max_penetration_m",
    "frames_in_collision",
    "penetration_integral_m_s",
    "jerk_rms_rad_s3",
    "jerk_max_rad_s3",
    "max_joint_step_rad",
    "tracking_rms_rad",
    "wrist_error_rms_m",
    "elbow_error_rms_m",
    "max_joint_speed_rad_s",
    "jerk_rms_filtered_rad_s3",
    "correction_jerk_rms_rad_s3",
    "correction_jerk_rms_filtered_rad_s3",
    "correction_events",
    "entry_jump_max_deg",
    "exit_jump_max_deg",
    "correction_steps_over_1deg",
    "runtime_s",
)
_INTEGER_METRICS = ("frames_in_collision", "correction_events", "correction_steps_over_1deg")


def clip_label(clip: str) -> str:
    """A short folder name for a shipped clip name, a BVH path or a landmark file: the file name without
    a ``.bvh``, ``.csv`` or ``.npz`` suffix (any case), characters other than letters, digits and ``-_.``
    replaced by ``_``; never empty, ``.`` or ``..``, so ``<out>/<label>`` is always inside ``<out>``."""
    name = Path(clip).name
    stem = name[:-4] if name.lower().endswith((".bvh", ".csv", ".npz")) else name
    safe = "".join(ch if ch.isascii() and (ch.isalnum() or ch in "-_.") else "_" for ch in stem).strip(".")
    return safe or "clip"


def _file_stamp(path) -> tuple:
    try:
        st = os.stat(path)
    except (OSError, TypeError):
        return ()
    return (st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=4)
def _retarget_cached(clip: str, skeleton_map: str | None, stamps: tuple):
    model = load_humanoid()
    smap = load_skeleton_map(skeleton_map) if skeleton_map else None
    return model, retarget_clip(clip, model=model, skeleton_map=smap)


def _retarget(clip: str, skeleton_map: str | None = None):
    """The model and the retargeted clip; kept for the next unit of the same process (the sweep runs
    many units on one clip), keyed by the clip and map files' size and modification time."""
    return _retarget_cached(clip, skeleton_map, (_file_stamp(clip), _file_stamp(skeleton_map)))


def _arm_targets(r, joint: str) -> np.ndarray:
    return np.stack([r.target(f"left_{joint}"), r.target(f"right_{joint}")], axis=1)


def continuity_unit(clip: str, skeleton_map: str | None = None) -> pd.DataFrame:
    """Continuity of the retargeted (uncorrected) motion of one clip: a one-row table.

    Columns: ``max_mocap_speed_rad_s`` (fastest limb segment of the capture), ``mocap_fast_steps``
    (steps where the capture itself moves faster than the bar), ``frames_at_speed_bound`` (frames
    where the IK's actuator bound stopped a joint), ``jumps`` (JSON list of
    :class:`scabench.motion.humanoid.continuity.JointJump` dicts) and ``speed_bar_rad_s``.
    """


    model, r = _retarget(clip, skeleton_map)
    speed = mocap_speed(r.human).max(axis=1)
    jumps = joint_jumps(r.q, r.fps, model.dof_names, speed, DEFAULT_SPEED_BAR)
    return pd.DataFrame([{
        "clip": clip_label(clip),
        "skeleton_map": r.skeleton_map,
        "speed_bar_rad_s": DEFAULT_SPEED_BAR,
        "max_mocap_speed_rad_s": float(speed.max()) if speed.size else 0.0,
        "mocap_fast_steps": int((speed > DEFAULT_SPEED_BAR).sum()),
        "frames_at_speed_bound": int(r.ik.at_speed_bound.any(axis=1).sum()),
        "jumps": json.dumps([j.as_dict() for j in jumps]),
    }])


def _write_series(path: Path, model, q, distances, rows, variant: str) -> None:
    cols = {f"q:{name}": q[:, i] for i, name in enumerate(model.dof_names)}
    names = model.pair_names
    cols.update({f"d:{names[r][0]}|{names[r][1]}": distances[:, j] for j, r in enumerate(rows)})
    frame = pd.DataFrame(cols)
    frame.insert(0, "variant", variant)
    frame.insert(0, "frame", np.arange(len(q)))
    data = frame.to_csv(index=False, float_format="%.7g", lineterminator="\n").encode()
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, gzip.compress(data, mtime=0))


def series_name(variant: str, scope: str) -> str:
    """File name of a variant's per-frame series in one scope."""
    return f"series_{variant.replace('+', '_')}__{scope}.csv.gz"


def dance_unit(clip: str, collision_model: str, variant: str, series_dir: str | None = None,
               config: dict | None = None, skeleton_map: str | None = None, scopes=SCOPES,
               thetas_deg=None, series_scopes=None, sweep_scopes=None) -> pd.DataFrame:
    """One (clip, collision model, variant): a metrics row per scope and theta_col; optionally the series.

    Parameters
    ----------
    clip : str
        Shipped clip name, BVH path or landmark file.
    collision_model : str
        ``"exact"`` or ``"paper"``.
    variant : str
        One of :data:`scabench.motion.dance.VARIANTS`.
    series_dir : str, optional
        Where to write the per-frame CSVs (gzip, :func:`series_name`): joint angles and the scope's exact
        pair distances, at ``config``'s theta_col.
    config : dict, optional
        :class:`DanceConfig` fields.
    skeleton_map : str, optional
        Path of a skeleton-map TOML file (default: the clip's registered map, or detected).
    scopes : sequence of str
        Of :data:`scabench.motion.dance.SCOPES`.
    thetas_deg : sequence of float, optional
        theta_col values to run (default: ``config``'s).
    sweep_scopes : sequence of str, optional
        Scopes that run every value of ``thetas_deg`` (default: all); the others run ``config``'s alone.
    series_scopes : sequence of str, optional
        Scopes whose series are written (default: all of ``scopes``).
    """
    cfg = DanceConfig(**(config or {}))
    base_theta = float(np.degrees(cfg.theta_col))
    thetas = [base_theta] if thetas_deg is None else [float(t) for t in thetas_deg]
    model, r = _retarget(clip, skeleton_map)
    rows = []
    for scope in scopes:
        for theta in (thetas if sweep_scopes is None or scope in sweep_scopes else [base_theta]):
            run_cfg = dataclasses.replace(cfg, theta_col=float(np.radians(theta)))
            t0 = time.perf_counter()
            q = correct_trajectory(model, r.q, variant, collision_model, run_cfg, scope=scope)
            runtime = time.perf_counter() - t0
            metrics, distances = dance_metrics(model, q, r.q, r.fps, _arm_targets(r, "wrist"),
                                               elbow_targets=_arm_targets(r, "elbow"), scope=scope)
            if series_dir and np.isclose(theta, base_theta) and (series_scopes is None or scope in series_scopes):
                _write_series(Path(series_dir) / series_name(variant, scope), model, q, distances,
                              scope_rows(model, scope), variant)
            row = {"clip": clip_label(clip), "collision_model": collision_model, "variant": variant, "scope": scope,
                   "theta_col_deg": theta, "frames": len(q), "fps": r.fps, "resampled": False,
                   "model_hash": model.content_hash}
            row.update(metrics)
            row["runtime_s"] = runtime
            rows.append(row)
    return pd.DataFrame(rows)


def run_dance(clip: str, collision_model: str = "exact", variants=VARIANTS, out_dir: str | Path = "reports/dance",
              config: DanceConfig | None = None, progress: bool = True, skeleton_map: str | None = None) -> dict:
    """Run the variants on one clip, write ``<out>/<clip>/<model>/metrics.json`` and the time series.

    ``skeleton_map`` is the path of a skeleton-map TOML file (default: the clip's registered map, or
    the shipped map whose joints the clip has). metrics.json's ``continuity`` holds the retargeted
    motion's joint jumps (frame, joint, size, and whether the capture itself moved that fast).

    Returns
    -------
    metrics : dict
        The content of metrics.json.
    """

    config = DanceConfig() if config is None else config
    for v in variants:
        if v not in VARIANTS:
            raise ValueError(f"--variants: expected some of {', '.join(VARIANTS)}, got {v!r}")
    label = clip_label(clip)
    out = Path(out_dir) / label / collision_model
    units = [Unit("dance", f"{label}__{collision_model}__{v}", dance_unit,
                  {"clip": clip, "collision_model": collision_model, "variant": v, "series_dir": str(out),
                   "config": config.as_dict(), "skeleton_map": skeleton_map})
             for v in variants]
    units.append(Unit("dance", f"{label}__continuity", continuity_unit, {"clip": clip, "skeleton_map": skeleton_map}))
    frames = run_units(units, out, workers=1, progress=progress, description=f"dance {label}")
    continuity = frames.pop(units[-1].key)
    table = pd.concat(frames.values(), ignore_index=True)
    first = table.iloc[0]

    def record(row) -> dict:
        return {k: (int(row[k]) if k in _INTEGER_METRICS else float(row[k])) for k in METRIC_KEYS}

    variants_out = {}
    for name, g in table.groupby("variant", sort=False):
        by_scope = {row["scope"]: record(row) for _, row in g.iterrows()}
        variants_out[name] = {**by_scope.get("whole_body", {}), **by_scope}
    metrics = {
        "clip": label,
        "frames": int(first["frames"]),
        "fps": float(first["fps"]),
        "resampled": False,
        "collision_model": collision_model,
        "model_hash": first["model_hash"],
        "config": config.as_dict(),
        "credit": CMU_CREDIT,
        "scopes": {"arms_torso": "the paper's case study: arm segments against the torso's volumes, waist and arm "
                                 "joints", "whole_body": "every pair of the model, legs included (beyond the paper)"},
        "variants": variants_out,
        "continuity": _continuity_record(continuity.iloc[0]),
    }
    atomic_write_json(out / "metrics.json", metrics)
    atomic_write_text(out / "metrics.md", _markdown(metrics))
    return metrics


def _continuity_record(row) -> dict:
    return {"skeleton_map": row["skeleton_map"], "speed_bar_rad_s": float(row["speed_bar_rad_s"]),
            "max_mocap_speed_rad_s": float(row["max_mocap_speed_rad_s"]),
            "mocap_fast_steps": int(row["mocap_fast_steps"]), "frames_at_speed_bound": int(row["frames_at_speed_bound"]),
            "jumps": json.loads(row["jumps"])}


def _markdown(metrics: dict) -> str:
    keys = METRIC_KEYS
    lines = [f"# {metrics['clip']} ({metrics['collision_model']} model), {metrics['frames']} frames at "
             f"{metrics['fps']:g} fps", "", "| variant (scope) | " + " | ".join(keys) + " |",
             "|---|" + "---|" * len(keys)]
    for name, row in metrics["variants"].items():
        for scope in SCOPES:
            if scope in row:
                lines.append(f"| {name} ({scope}) | " + " | ".join(f"{row[scope][k]:.4g}" for k in keys) + " |")
    lines += ["", metrics["credit"], ""]
    return "\n".join(lines)
