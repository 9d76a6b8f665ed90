"""The plan of the default suite behind ``scabench run`` / ``make report``: which units it runs.

Everything is split into work units (:mod:`scabench.runs.units`) stored under ``<report>/units/``, so a
killed run resumes with ``--resume`` and recomputes nothing it finished. The report itself
(:mod:`scabench.report.run`) is assembled from the stored units at the end.
"""

from __future__ import annotations

from pathlib import Path

from scabench.backends import BackendUnavailable, get_backend
from scabench.motion.dance import VARIANTS
from scabench.motion.dance_units import THETA_SWEEP_DEG, clip_label, continuity_unit, dance_unit
from scabench.perf.timing import per_call_peers, perf_unit
from scabench.runs.units import Unit
from scabench.verify.accuracy import accuracy_units
from scabench.verify.defaults import ACCURACY_PEERS
from scabench.verify.hunt import hunt_unit

__all__ = ["REPORT_BACKENDS", "HUNT_BACKENDS", "HUNT_PAIRS", "plan_units", "SuiteOptions"]

#: Backends of the report's accuracy section: the reference (against itself, the zero line) and every peer.
REPORT_BACKENDS = ("reference", *ACCURACY_PEERS)
QUICK_BACKENDS = ("reference", "paper", "fcl", "coal", "coal-hull@medium")
#: The report's hunts. Every query runs in a watched worker (:mod:`scabench.verify.watchdog`), so a
#: library call that never returns on a shrunk, degenerate pair is recorded as a finding.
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


def plan_units(options: SuiteOptions, out: Path, families, clips, skipped: list) -> dict[str, list]:
    """The units of every section of the suite."""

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
    timed_peers = [name for name in per_call_peers() if name in backends]
    plan["perf"].append(Unit("perf", "kernels", perf_unit, {"pairs": options.perf_pairs, "seed": options.seed,
                                                            "peers": timed_peers}))
    return plan
