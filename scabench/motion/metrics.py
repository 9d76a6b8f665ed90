"""Smoothness and discontinuity of a joint trajectory and of a correction to it.

Jerk is the third time derivative of the joint angles. Raw, it is a third difference at the clip's
rate and so amplifies capture noise by ``fps**3``; biomechanics filters kinematics first with a
zero-phase low-pass (a 4th-order Butterworth run forwards and backwards, ``scipy.signal.filtfilt``)
at a cut-off of about 6 Hz (Winter, *Biomechanics and Motor Control of Human Movement*). Both are
reported. A correction (``q_variant - q_none``) is judged by its events: runs of frames in which it
is non-zero, with the jump of the corrected joint where each run starts and where it ends, and the
count of its steps faster than 1 deg per frame at 120 fps (120 deg/s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CUTOFF_HZ", "STEP_BAR_DEG_S", "lowpass", "jerk", "CorrectionEvent", "correction_events",
           "smoothness_metrics"]

#: Cut-off of the zero-phase low-pass before the filtered jerk, Hz.
CUTOFF_HZ = 6.0
#: A correction step faster than this (1 deg per frame at 120 fps) counts as a discontinuity, deg/s.
STEP_BAR_DEG_S = 120.0
_ORDER = 4


def lowpass(q: np.ndarray, fps: float, cutoff_hz: float = CUTOFF_HZ) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass of each column.

    Parameters
    ----------
    q : ndarray, shape (T, n)
    fps : float
        Sampling rate, Hz.
    cutoff_hz : float
        Must be below the Nyquist rate ``fps / 2``.

    Returns
    -------
    ndarray, shape (T, n)
        Filtered; a copy of ``q`` when ``T`` is too short for the filter's edge padding.
    """
    from scipy.signal import butter, filtfilt

    q = np.asarray(q, dtype=np.float64)
    if not 0 < cutoff_hz < fps / 2:
        raise ValueError(f"cutoff_hz: must be in (0, fps/2 = {fps / 2:g}), got {cutoff_hz!r}")
    b, a = butter(_ORDER, cutoff_hz / (fps / 2))
    pad = 3 * max(len(a), len(b))
    if q.shape[0] <= pad:
        return q.copy()
    return filtfilt(b, a, q, axis=0)


def jerk(q: np.ndarray, fps: float) -> np.ndarray:
    """Third difference of ``q`` (T, n) times ``fps**3``: shape (T - 3, n), rad/s^3."""
    return np.diff(np.asarray(q, dtype=np.float64), n=3, axis=0) * float(fps) ** 3


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2))) if x.size else 0.0


@dataclass(frozen=True)
class CorrectionEvent:
    """A run of frames ``start .. end`` (inclusive) in which a correction is non-zero.

    ``joint`` is the column with the largest correction in the run; ``entry_jump`` and
    ``exit_jump`` are its steps (radians) into the first frame and out of the last (0 at the
    clip's ends, where there is no step).
    """

    start: int
    end: int
    joint: int
    entry_jump: float
    exit_jump: float


def correction_events(correction: np.ndarray, atol: float = 1e-12) -> list[CorrectionEvent]:
    """The events of a correction ``q_variant - q_none``, shape (T, n), radians."""
    c = np.asarray(correction, dtype=np.float64)
    on = np.abs(c).max(axis=1) > atol if c.size else np.zeros(0, dtype=bool)
    events = []
    t, T = 0, len(on)
    while t < T:
        if not on[t]:
            t += 1
            continue
        start = t
        while t < T and on[t]:
            t += 1
        end = t - 1
        j = int(np.argmax(np.abs(c[start:end + 1]).max(axis=0)))
        entry = abs(c[start, j]) if start > 0 else 0.0
        exit_ = abs(c[end, j]) if end < T - 1 else 0.0
        events.append(CorrectionEvent(start, end, j, float(entry), float(exit_)))
    return events


def smoothness_metrics(q: np.ndarray, q_none: np.ndarray, fps: float, cutoff_hz: float = CUTOFF_HZ) -> dict:
    """Jerk of the motion and of its correction (raw and filtered) and the correction's discontinuities.

    Parameters
    ----------
    q, q_none : ndarray, shape (T, n)
        The corrected and the uncorrected joint angles of the joints to judge, radians.
    fps : float
    cutoff_hz : float

    Returns
    -------
    dict
        ``jerk_rms_filtered_rad_s3``, ``correction_jerk_rms_rad_s3``,
        ``correction_jerk_rms_filtered_rad_s3``, ``correction_events``, ``entry_jump_max_deg``,
        ``exit_jump_max_deg``, ``correction_steps_over_1deg`` (steps of the correction faster than
        :data:`STEP_BAR_DEG_S`).
    """
    q = np.asarray(q, dtype=np.float64)
    correction = q - np.asarray(q_none, dtype=np.float64)
    events = correction_events(correction)
    steps = np.abs(np.diff(correction, axis=0)) if len(q) > 1 else np.zeros((0, q.shape[1]))
    bar = np.radians(STEP_BAR_DEG_S) / fps
    return {
        "jerk_rms_filtered_rad_s3": _rms(jerk(lowpass(q, fps, cutoff_hz), fps)),
        "correction_jerk_rms_rad_s3": _rms(jerk(correction, fps)),
        "correction_jerk_rms_filtered_rad_s3": _rms(jerk(lowpass(correction, fps, cutoff_hz), fps)),
        "correction_events": len(events),
        "entry_jump_max_deg": float(np.degrees(max((e.entry_jump for e in events), default=0.0))),
        "exit_jump_max_deg": float(np.degrees(max((e.exit_jump for e in events), default=0.0))),
        "correction_steps_over_1deg": int((steps > bar).any(axis=1).sum()),
    }
