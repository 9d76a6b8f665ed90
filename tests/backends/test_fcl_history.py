"""A trap of python-fcl's signed path: the answer for one pair depends on the queries made before it.

FCL's GJK/EPA (libccd) for penetrating primitives returns, for the very same pair asked again and
again, results that differ by up to ~4e-7 m (with fresh request and result objects for every query):
the answer depends on the process's query history. The suite records FCL's rows as they come, and its
determinism test allows FCL rows this spread (tests/test_report_run.py).
"""

import numpy as np
import pytest

import reference_impl as ri

pytest.importorskip("fcl")

from scabench.backends.registry import get_backend  # noqa: E402


def test_signed_sphere_sphere_depends_on_the_query_history():
    fcl = get_backend("fcl")
    rng = np.random.default_rng(5)
    spread = 0.0
    for _ in range(50):
        A, B = ri.Sphere(np.zeros(3), 0.05), ri.Sphere(rng.normal(size=3) * 0.01, 0.04)
        exact = ri.signed_distance(A, B).distance
        answers = np.array([fcl.distance(A, B).distance for _ in range(4)])
        assert np.all(np.abs(answers - exact) < 1e-5)
        spread = max(spread, float(answers.max() - answers.min()))
    assert spread > 1e-9, "FCL's signed result no longer depends on the query history: tighten the report test"
