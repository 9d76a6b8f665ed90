"""Running the dance case study on a clip and writing its outputs (time series and metrics.json)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from .atomic import atomic_write_json, atomic_write_text
from .dance import VARIANTS, DanceConfig, correct_trajectory, dance_metrics

__all__ = ["dance_unit", "run_dance", "METRIC_KEYS", "clip_label"]

METRIC_KEYS = (
    "max_penetration_m",
    "frames_in_collision",
    "penetration_integral_m_s",
    "jerk_rms_rad_s3",
    "jerk_max_rad_s3",
    "max_joint_step_rad",
    "tracking_rms_rad",
    "wrist_error_rms_m",
    "runtime_s",
)


def clip_label(clip: str) -> str:
    """A short folder name for a shipped clip name or a BVH path: the file name without a ``.bvh``
    suffix (any case), characters other than letters, digits and ``-_.`` replaced by ``_``; never
    empty, ``.`` or ``..``, so ``<out>/<label>`` is always inside ``<out>``."""
    name = Path(clip).name
    stem = name[:-4] if name.lower().endswith(".bvh") else name
    safe = "".join(ch if ch.isascii() and (ch.isalnum() or ch in "-_.") else "_" for ch in stem).strip(".")
    return safe or "clip"


def _retarget(clip: str):
    from .humanoid import load_humanoid, retarget_clip

    model = load_humanoid()
    return model, retarget_clip(clip, model=model)


def _series(model, q, distances, variant: str) -> pd.DataFrame:
    cols = {f"q:{name}": q[:, i] for i, name in enumerate(model.dof_names)}
    cols.update({f"d:{a}|{b}": distances[:, j] for j, (a, b) in enumerate(model.pair_names)})
    frame = pd.DataFrame(cols)
    frame.insert(0, "variant", variant)
    frame.insert(0, "frame", np.arange(len(q)))
    return frame


def dance_unit(clip: str, collision_model: str, variant: str, series_path: str | None = None,
               config: dict | None = None) -> pd.DataFrame:
    """One (clip, collision model, variant): a one-row metrics table; optionally the time series.

    Parameters
    ----------
    clip : str
        Shipped clip name or BVH path.
    collision_model : str
        ``"exact"`` or ``"paper"``.
    variant : str
        One of :data:`scabench.dance.VARIANTS`.
    series_path : str, optional
        Where to write the per-frame CSV (gzip): joint angles and exact pair distances.
    config : dict, optional
        :class:`DanceConfig` fields.
    """
    cfg = DanceConfig(**(config or {}))
    model, r = _retarget(clip)
    t0 = time.perf_counter()
    q = correct_trajectory(model, r.q, variant, collision_model, cfg)
    runtime = time.perf_counter() - t0
    wrists = np.stack([r.target("left_wrist"), r.target("right_wrist")], axis=1)
    metrics, distances = dance_metrics(model, q, r.q, r.fps, wrists)
    if series_path:
        path = Path(series_path)
        frame = _series(model, q, distances, variant)
        import gzip

        data = frame.to_csv(index=False, float_format="%.7g", lineterminator="\n").encode()
        path.parent.mkdir(parents=True, exist_ok=True)
        from .atomic import atomic_write_bytes

        atomic_write_bytes(path, gzip.compress(data, mtime=0))
    row = {"clip": clip_label(clip), "collision_model": collision_model, "variant": variant,
           "frames": len(q), "fps": r.fps, "resampled": False, "model_hash": model.content_hash}
    row.update(metrics)
    row["runtime_s"] = runtime
    return pd.DataFrame([row])


def run_dance(clip: str, collision_model: str = "exact", variants=VARIANTS, out_dir: str | Path = "reports/dance",
              config: DanceConfig | None = None, progress: bool = True) -> dict:
    """Run the variants on one clip, write ``<out>/<clip>/<model>/metrics.json`` and the time series.

    Returns
    -------
    metrics : dict
        The content of metrics.json.
    """
    from .data import CMU_CREDIT
    from .units import Unit, run_units

    config = DanceConfig() if config is None else config
    for v in variants:
        if v not in VARIANTS:
            raise ValueError(f"--variants: expected some of {', '.join(VARIANTS)}, got {v!r}")
    label = clip_label(clip)
    out = Path(out_dir) / label / collision_model
    units = [Unit("dance", f"{label}__{collision_model}__{v}", dance_unit,
                  {"clip": clip, "collision_model": collision_model, "variant": v,
                   "series_path": str(out / f"series_{v.replace('+', '_')}.csv.gz"), "config": config.as_dict()})
             for v in variants]
    frames = run_units(units, out, workers=1, progress=progress, description=f"dance {label}")
    table = pd.concat(frames.values(), ignore_index=True)
    first = table.iloc[0]
    metrics = {
        "clip": label,
        "frames": int(first["frames"]),
        "fps": float(first["fps"]),
        "resampled": False,
        "collision_model": collision_model,
        "model_hash": first["model_hash"],
        "config": config.as_dict(),
        "credit": CMU_CREDIT,
        "variants": {row["variant"]: {k: (int(row[k]) if k == "frames_in_collision" else float(row[k]))
                                      for k in METRIC_KEYS} for _, row in table.iterrows()},
    }
    atomic_write_json(out / "metrics.json", metrics)
    atomic_write_text(out / "metrics.md", _markdown(metrics))
    return metrics


def _markdown(metrics: dict) -> str:
    keys = METRIC_KEYS
    lines = [f"# {metrics['clip']} ({metrics['collision_model']} model), {metrics['frames']} frames at "
             f"{metrics['fps']:g} fps", "", "| variant | " + " | ".join(keys) + " |",
             "|---|" + "---|" * len(keys)]
    for name, row in metrics["variants"].items():
        lines.append(f"| {name} | " + " | ".join(f"{row[k]:.4g}" for k in keys) + " |")
    lines += ["", metrics["credit"], ""]
    return "\n".join(lines)
