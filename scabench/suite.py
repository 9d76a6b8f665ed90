"""The default suite behind ``scabench run`` / ``make report``: accuracy, hunter, dance, performance.

Everything is split into work units (:mod:`scabench.units`) stored under ``<report>/units/``, so a
killed run resumes with ``--resume`` and recomputes nothing it finished. The report itself
(:mod:`scabench.report`) is assembled from the stored units at the end.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

import reference_impl as ri

__all__ = ["REPORT_BACKENDS", "HUNT_BACKENDS", "HUNT_PAIRS", "hunt_unit", "perf_unit", "plan_units", "SuiteOptions",
           "warm_up_kernels"]

#: Backends of the report's accuracy section (every peer, three tessellation levels of the hulls).
REPORT_BACKENDS = (
    "reference", "paper", "fcl", "fcl-unsigned", "coal", "mujoco",
    "coal-hull@coarse", "coal-hull@medium", "coal-hull@fine", "coal-mesh@medium",
    "fcl-hull@medium", "fcl-mesh@medium",
    # the other peers, their hulls at one level only (the level study is coal's and FCL's)
    "pybullet", "drake", "distance3d-gjk", "distance3d-gjk-epa", "distance3d-gjk-mpr",
    "pybullet-hull@medium", "drake-hull@medium", "distance3d-hull@medium",
)
QUICK_BACKENDS = ("reference", "paper", "fcl", "coal", "coal-hull@medium")
#: The report's hunts. Observed on 2026-12-12: hunts of coal and mujoco (and FCL beyond capsule pairs)
#: ran for over 8 minutes without finishing in the report's process pool, most likely a library call
#: that never returns on a shrunk, degenerate pair (FCL's signed sphere-sphere does that, see its
#: adapter). Until queries run under a time limit they are run by hand (`scabench hunt`), not here.
HUNT_BACKENDS = ("fcl", "paper", "coal", "mujoco", "pybullet", "drake", "distance3d-gjk-epa")
HUNT_PAIRS = (("capsule", "capsule"), ("capsule", "elliptical_capsule"))
DANCE_MODELS = ("exact", "paper")


class SuiteOptions:
    """What a run covers.

    Parameters
    ----------
    quick : bool
        A small version for smoke tests (a few cases, one short clip, two variants).
    seed : int
    """

    def __init__(self, quick: bool = False, seed: int = 0):
        self.quick = quick
        self.seed = seed
        self.backends = QUICK_BACKENDS if quick else REPORT_BACKENDS
        self.per_category = 2 if quick else None
        self.hunt_budget = 8 if quick else 40
        self.hunt_backends = ("fcl", "paper") if quick else HUNT_BACKENDS
        self.hunt_pairs = (("capsule", "capsule"), ("capsule", "elliptical_capsule")) if quick else HUNT_PAIRS
        self.perf_pairs = 2_000 if quick else 20_000

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(self).items()}


def hunt_unit(backend: str, kind_a: str, kind_b: str, budget: int, seed: int, found_dir: str) -> pd.DataFrame:
    """One hunt as a one-row table (minimal counterexample saved under ``found_dir``)."""
    from .hunt import hunt_pair

    result = hunt_pair(backend, (kind_a, kind_b), budget=budget, seed=seed, save=True, found_dir=found_dir)
    row = result.row()
    row["saved_to"] = Path(row["saved_to"]).name if row["saved_to"] not in ("", "unsupported") else row["saved_to"]
    return pd.DataFrame([row])


#: Timings of the performance summary: the best of this many runs (a shared machine's noise only adds).
PERF_REPEATS = 5
#: The other peers of the performance summary: (column prefix, backend, adapter module). Each is timed
#: per call on the first ``PEER_SAMPLE`` pairs (best of ``PEER_REPEATS``), where it has primitives.
PEER_TIMERS = (("pybullet", "pybullet", "pybullet_backend"), ("drake", "drake", "drake_backend"),
               ("distance3d", "distance3d-gjk-epa", "distance3d_backend"))
PEER_SAMPLE = 200
PEER_REPEATS = 3


def _best_seconds(run, repeats: int = PERF_REPEATS) -> float:
    """The shortest wall time of ``repeats`` calls of ``run()``."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - t0)
    return best


def perf_unit(pairs: int, seed: int) -> pd.DataFrame:
    """Per-pair time of the batch kernels and of coal's per-call distance, in one process (best of
    ``PERF_REPEATS`` runs each), and the per-call time of the other peers (:data:`PEER_TIMERS`).

    Returns one row per pair type: ``kernel_ns_per_pair``, ``paper_ns_per_pair`` (where defined),
    ``coal_ns_per_pair`` (coal primitives; None where coal has no primitive or is not installed) and
    their ratio, then ``pybullet_ns_per_pair``, ``drake_ns_per_pair`` and ``distance3d_ns_per_pair``
    (None where the library has no primitive for the pair or is not installed).
    """
    import importlib

    from .backends import BackendUnavailable, get_backend
    from .strategies import SIZE_MAX

    rng = np.random.default_rng(seed)
    try:
        coal = get_backend("coal")
    except BackendUnavailable:  # the kernels are still timed; coal's columns stay empty
        coal = None
    peers = []
    for column, name, module in PEER_TIMERS:
        try:
            peers.append((column, get_backend(name), importlib.import_module(f".backends.{module}", __package__)))
        except BackendUnavailable:  # not installed: its column stays empty
            peers.append((column, None, None))
    rows = []
    for kind_a, kind_b in ri.PAIR_KINDS:
        n = pairs // 10 if "ellipsoid" in kind_a or "elliptical" in kind_a else pairs
        A = _random_batch(kind_a, n, rng, SIZE_MAX)
        B = _random_batch(kind_b, n, rng, SIZE_MAX)
        ri.signed_distance(A[:2], B[:2])
        kernel = _best_seconds(lambda: ri.signed_distance(A, B)) / n * 1e9  # noqa: B023 (called at once)
        paper = None
        if ri.paper.supports(kind_a, kind_b):
            ri.paper.signed_distance(A[:2], B[:2])
            paper = _best_seconds(lambda: ri.paper.signed_distance(A, B)) / n * 1e9  # noqa: B023
        peer = None
        if coal is not None and coal.supports(kind_a, kind_b):
            from .backends.coal_backend import time_raw_distance

            sample = [(A[i], B[i]) for i in range(min(1000, n))]
            peer = min(time_raw_distance(sample) for _ in range(PERF_REPEATS)) * 1e9
        row = {"pair": f"{kind_a}-{kind_b}", "pairs": n, "kernel_ns_per_pair": kernel,
               "paper_ns_per_pair": paper, "coal_ns_per_pair": peer,
               "coal_over_kernel": None if peer is None else peer / kernel}
        for column, backend, module in peers:
            other = None
            if backend is not None and backend.supports(kind_a, kind_b):
                sample = [(A[i], B[i]) for i in range(min(PEER_SAMPLE, n))]
                other = min(module.time_raw_distance(sample) for _ in range(PEER_REPEATS)) * 1e9
            row[f"{column}_ns_per_pair"] = other
        rows.append(row)
    return pd.DataFrame(rows)


def warm_up_kernels() -> None:
    """Compile (or load from numba's cache) the batch kernels in this process.

    Called before the worker processes are forked, so that they inherit the compiled code instead
    of each compiling it again (on a fresh clone or after a kernel edit, one compilation instead
    of one per worker).
    """
    from .strategies import SIZE_MAX

    rng = np.random.default_rng(0)
    for kind_a, kind_b in ri.PAIR_KINDS:
        A = _random_batch(kind_a, 2, rng, SIZE_MAX)
        B = _random_batch(kind_b, 2, rng, SIZE_MAX)
        ri.signed_distance(A, B)
        if ri.paper.supports(kind_a, kind_b):
            ri.paper.signed_distance(A, B)


def _random_batch(kind, n, rng, size_max):
    from .cases import quaternion_to_matrix

    c = rng.normal(size=(n, 3)) * 0.3
    half = size_max / 2

    def rot():
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        return np.stack([quaternion_to_matrix(x) for x in q])

    if kind == "sphere":
        return ri.Sphere(c, rng.uniform(0.01, half, n))
    if kind == "capsule":
        d = rng.normal(size=(n, 3)) * 0.1
        return ri.Capsule(c - d, c + d, rng.uniform(0.01, 0.1, n))
    if kind == "ellipsoid":
        return ri.Ellipsoid(c, rot(), rng.uniform(0.02, 0.2, (n, 3)))
    return ri.EllipticalCapsule(c, rot(), rng.uniform(0.02, 0.2, (n, 3)), rng.uniform(0, 0.2, n))


def plan_units(options: SuiteOptions, out: Path, families, clips, skipped: list) -> dict[str, list]:
    """The units of every section of the suite."""
    from .accuracy import accuracy_units
    from .backends import BackendUnavailable, get_backend
    from .dance import VARIANTS
    from .dance_run import THETA_SWEEP_DEG, clip_label, continuity_unit, dance_unit
    from .units import Unit

    backends = []
    for name in options.backends:
        try:
            get_backend(name)
            backends.append(name)
        except BackendUnavailable as exc:
            skipped.append({"section": "accuracy", "what": name, "why": exc.reason})
    plan = {"accuracy": [], "hunt": [], "dance": [], "continuity": [], "perf": []}
    for fam in families:
        n = fam.per_category if options.per_category is None else options.per_category
        plan["accuracy"] += accuracy_units([fam], backends, n, None)
    for name in options.hunt_backends:
        if name not in backends:
            continue
        impl = get_backend(name)
        for a, b in options.hunt_pairs:
            if impl.supports(a, b):
                plan["hunt"].append(Unit("hunt", f"{name}__{a}-{b}", hunt_unit,
                                         {"backend": name, "kind_a": a, "kind_b": b, "budget": options.hunt_budget,
                                          "seed": options.seed, "found_dir": str(out / "found")}))
    variants = ("none", "avoid") if options.quick else VARIANTS
    thetas = [2.0] if options.quick else list(THETA_SWEEP_DEG)
    models = ("exact",) if options.quick else DANCE_MODELS
    for clip in clips:
        for model in models:
            for v in variants:
                label = clip_label(clip)
                plan["dance"].append(Unit("dance", f"{label}__{model}__{v}", dance_unit, {
                    "clip": clip, "collision_model": model, "variant": v,
                    # The figures read the exact model's series; the paper model's would only add megabytes.
                    "series_dir": str(out / "dance" / label / model) if model == "exact" else None,
                    "thetas_deg": [2.0] if v == "none" else thetas,
                    "series_scopes": ["arms_torso"], "sweep_scopes": ["arms_torso"]}))
    plan["continuity"] = [Unit("continuity", clip_label(clip), continuity_unit, {"clip": clip}) for clip in clips]
    plan["perf"].append(Unit("perf", "kernels", perf_unit, {"pairs": options.perf_pairs, "seed": options.seed}))
    return plan
