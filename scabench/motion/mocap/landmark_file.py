"""Landmark trajectories from a file: marker-based capture replayed without a BVH skeleton.

Two formats, both holding the positions of the landmarks of :data:`LANDMARKS` (extra columns or
names are ignored) per frame:

- **NPZ**: ``positions`` (T, L, 3), ``names`` (L,) strings, ``fps`` and ``unit_m`` scalars, and
  optionally ``up`` (an axis such as ``"+y"``; default ``"+z"``).
- **CSV**: ``#`` header lines ``# fps = 120``, ``# unit_m = 0.001`` and optionally ``# up = +y``,
  then a header row ``frame,pelvis.x,pelvis.y,pelvis.z,waist.x,...`` and one row per frame.

The pelvis and chest frames come from the landmarks (:func:`.skeleton_map.landmark_frames`).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from scabench.motion.mocap.skeleton_map import _AXES, LANDMARKS, MocapLandmarks, landmark_frames

__all__ = ["LANDMARK_SUFFIXES", "load_landmarks"]

LANDMARK_SUFFIXES = (".csv", ".npz")


def _axes_from_up(up: str, where: str) -> np.ndarray:
    if up not in _AXES:
        raise ValueError(f"{where}: up: expected one of {', '.join(_AXES)}, got {up!r}")
    z = np.array(_AXES[up], dtype=np.float64)
    x = np.roll(np.abs(z), 1)
    return np.array([x, np.cross(z, x), z])


def _number(value, name: str, where: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {name}: expected a number, got {value!r}") from None
    if not (np.isfinite(x) and x > 0):
        raise ValueError(f"{where}: {name}: must be a finite number > 0, got {value!r}")
    return x


def _read_npz(path: Path):
    where = str(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{where}: not a readable NPZ file ({exc})") from None
    missing = [k for k in ("positions", "names", "fps", "unit_m") if k not in data.files]
    if missing:
        raise ValueError(f"{where}: missing arrays {', '.join(missing)} (expected positions, names, fps, unit_m)")
    up = str(data["up"]) if "up" in data.files else "+z"
    return ([str(n) for n in data["names"]], np.asarray(data["positions"], dtype=np.float64),
            _number(data["fps"], "fps", where), _number(data["unit_m"], "unit_m", where), up)


def _read_csv(path: Path):
    where = str(path)
    meta, rows = {}, []
    with open(path, newline="", encoding="utf-8", errors="strict") as fh:
        lines = fh.read().splitlines()
    body = []
    for lineno, line in enumerate(lines, 1):
        if line.startswith("#"):
            key, sep, value = line[1:].partition("=")
            if sep:
                meta[key.strip()] = (value.strip(), lineno)
        elif line.strip():
            body.append((lineno, line))
    for key in ("fps", "unit_m"):
        if key not in meta:
            raise ValueError(f"{where}: missing header line '# {key} = ...'")
    if not body:
        raise ValueError(f"{where}: no header row and no frames")
    header = next(csv.reader([body[0][1]]))
    columns = {}
    for c, name in enumerate(header[1:], 1):
        base, dot, axis = name.strip().rpartition(".")
        if dot and axis in ("x", "y", "z"):
            columns.setdefault(base, {})[axis] = c
    names = [n for n, axes in columns.items() if len(axes) == 3]
    for lineno, line in body[1:]:
        cells = next(csv.reader([line]))
        if len(cells) != len(header):
            raise ValueError(f"{where}:{lineno}: expected {len(header)} values, got {len(cells)}")
        try:
            rows.append([[float(cells[columns[n][a]]) for a in "xyz"] for n in names])
        except ValueError as exc:
            raise ValueError(f"{where}:{lineno}: {exc}") from None
    return (names, np.array(rows, dtype=np.float64).reshape(len(rows), len(names), 3),
            _number(meta["fps"][0], "fps", f"{where}:{meta['fps'][1]}"),
            _number(meta["unit_m"][0], "unit_m", f"{where}:{meta['unit_m'][1]}"), meta.get("up", ("+z", 0))[0])


def load_landmarks(path: str | os.PathLike) -> MocapLandmarks:
    """Load landmark trajectories (CSV or NPZ, see the module docstring) in the humanoid's axes.

    Parameters
    ----------
    path : path-like
        A ``.csv`` or ``.npz`` file.

    Returns
    -------
    MocapLandmarks
        Positions in metres, axes x forward, y left, z up; pelvis and chest frames from the landmarks.

    Raises
    ------
    ValueError
        Naming the file (and line, for CSV) for a missing landmark, field or a bad value.
    """
    path = Path(path)
    if path.suffix.lower() == ".npz":
        names, positions, fps, unit_m, up = _read_npz(path)
    elif path.suffix.lower() == ".csv":
        names, positions, fps, unit_m, up = _read_csv(path)
    else:
        raise ValueError(f"{path}: expected a .csv or .npz landmark file")
    missing = [n for n in LANDMARKS if n not in names]
    if missing:
        raise ValueError(f"{path}: missing landmarks {', '.join(missing)} (a landmark file has x, y, z of each of "
                         f"{', '.join(LANDMARKS)})")
    if positions.ndim != 3 or positions.shape[1:] != (len(names), 3) or positions.shape[0] < 1:
        raise ValueError(f"{path}: positions: expected shape (frames, {len(names)}, 3), got {positions.shape}")
    if not np.all(np.isfinite(positions)):
        frame = int(np.argwhere(~np.isfinite(positions))[0, 0])
        raise ValueError(f"{path}: positions: non-finite value in frame {frame}")
    A = _axes_from_up(up, str(path))
    picked = positions[:, [names.index(n) for n in LANDMARKS]]
    pos = unit_m * np.einsum("ij,tlj->tli", A, picked)
    pelvis, chest = landmark_frames(LANDMARKS, pos, source=str(path))
    return MocapLandmarks(names=LANDMARKS, positions=pos, pelvis_rotation=pelvis, chest_rotation=chest, fps=fps)
