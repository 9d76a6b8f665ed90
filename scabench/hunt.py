"""Discrepancy hunter: hypothesis search for a backend's worst disagreement with the exact reference.

Two phases per pair type. *Search*: hypothesis generates body-sized pairs and is steered by
``target()`` towards large ``|d_backend - d_exact|`` (plus its targeting phase, which hill-climbs
around the best examples). *Shrink*: ``hypothesis.find`` then looks for the simplest pair whose error
is still at least half the worst one found, and that minimal counterexample is saved under
``cases/found/`` with the backend, the error and the library version, so the accuracy suite replays it.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import numpy as np
from hypothesis import HealthCheck, Phase, find, given, settings, target
from hypothesis import seed as hypothesis_seed
from hypothesis.errors import NoSuchExample

import reference_impl as ri

from .backends import get_backend
from .backends.base import NoSignedDistance, Unsupported
from .found import save_found_case
from .strategies import pairs

__all__ = ["HuntResult", "hunt_pair", "error_of"]

#: Errors below this are floating-point noise: nothing is saved.
NOISE_M = 1e-9


@dataclass
class HuntResult:
    """Outcome of one hunt (one backend, one pair type)."""

    backend: str
    version: str
    pair: tuple[str, str]
    examples: int
    worst_error: float
    worst_reference: float
    worst_backend_distance: float
    minimal_error: float
    saved_to: str
    a: object = None
    b: object = None

    def row(self) -> dict:
        return {
            "backend": self.backend, "version": self.version, "pair": f"{self.pair[0]}-{self.pair[1]}",
            "examples": self.examples, "worst_abs_error": self.worst_error, "reference_distance": self.worst_reference,
            "backend_distance": self.worst_backend_distance, "minimal_abs_error": self.minimal_error,
            "saved_to": self.saved_to,
        }


def error_of(backend, a, b) -> tuple[float, float, float]:
    """(|error|, reference distance, backend distance); error 0 where the backend gives no number."""
    ref = ri.signed_distance(a, b).distance
    out = backend.distance(a, b)
    if isinstance(out, (Unsupported, NoSignedDistance)):
        return 0.0, ref, float("nan")
    return abs(float(out.distance) - ref), ref, float(out.distance)


def hunt_pair(backend_name: str, pair: tuple[str, str], budget: int = 200, seed: int = 0,
              save: bool = True, found_dir=None) -> HuntResult:
    """Search ``budget`` examples for the worst error of ``backend_name`` on ``pair``.

    Parameters
    ----------
    backend_name : str
    pair : (str, str)
        Shape kinds.
    budget : int
        Hypothesis examples in the search phase (the shrink phase gets the same again at most).
    seed : int
        Makes the search reproducible.
    save : bool
        Write the minimal counterexample to ``cases/found`` (or ``found_dir``).

    Returns
    -------
    HuntResult
    """
    backend = get_backend(backend_name)
    if not backend.supports(*pair):
        return HuntResult(backend.name, backend.version, pair, 0, np.nan, np.nan, np.nan, np.nan, "unsupported")
    worst = {"err": 0.0, "ref": np.nan, "dist": np.nan, "a": None, "b": None}
    strategy = pairs(*pair)
    count = [0]

    @settings(max_examples=budget, database=None, deadline=None, derandomize=False,
              phases=[Phase.generate, Phase.target], suppress_health_check=list(HealthCheck))
    @hypothesis_seed(seed)
    @given(strategy)
    def search(ab):
        count[0] += 1
        err, ref, dist = error_of(backend, *ab)
        target(float(np.log10(err + 1e-18)), label="log10 |error|")
        if err > worst["err"]:
            worst.update(err=err, ref=ref, dist=dist, a=ab[0], b=ab[1])

    search()
    if worst["a"] is None or worst["err"] < NOISE_M:
        return HuntResult(backend.name, backend.version, pair, count[0], worst["err"], worst["ref"], worst["dist"],
                          worst["err"], "")
    threshold = 0.5 * worst["err"]
    try:
        a, b = find(strategy, lambda ab: error_of(backend, *ab)[0] >= threshold,
                    settings=settings(max_examples=budget, database=None, deadline=None,
                                      suppress_health_check=list(HealthCheck)),
                    random=random.Random(seed))
    except NoSuchExample:
        a, b = worst["a"], worst["b"]
    err, ref, dist = error_of(backend, a, b)
    saved = ""
    if save:
        path = save_found_case(
            backend.name, backend.version, pair, "hunt: minimal pair with |error| >= half the worst", a, b,
            {"kind": "hunt", "abs_error": err, "reference_distance": ref, "backend_distance": dist,
             "worst_abs_error_seen": worst["err"], "examples": count[0]},
            found_dir,
        )
        saved = str(path)
    if err > worst["err"]:  # shrinking can land on a worse pair than the search saw
        worst.update(err=err, ref=ref, dist=dist)
    return HuntResult(backend.name, backend.version, pair, count[0], worst["err"], worst["ref"], worst["dist"], err,
                      saved, a, b)
