"""Properties every tessellated or primitive peer must have, on closed-form pairs (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import reference_impl as ri
from scabench.backends import BackendUnavailable, get_backend

from ._oracle import closed_form

coord = st.floats(-0.3, 0.3, allow_nan=False)
point = st.tuples(coord, coord, coord).map(np.array)
radius = st.floats(0.02, 0.08)
capsule = st.builds(lambda a, d, r: ri.Capsule(a, a + d, r), point, st.tuples(coord, coord, coord).map(np.array),
                    radius)
sphere = st.builds(ri.Sphere, point, radius)
shape = st.one_of(capsule, sphere)

# mujoco-hull is left out: it compiles a model per new pair of meshes (~30 ms), too slow for a
# property search; its deep-penetration behaviour is characterised in test_backend_mujoco.py.
HULLS = ["fcl-hull@coarse", "coal-hull@coarse"]
#: Agreement of the analytic capsule paths with the closed form (metres): rounding of 25 cm values.
ANALYTIC_ATOL_M = 1e-11


def _backend(name):
    try:
        return get_backend(name)
    except BackendUnavailable as exc:
        pytest.skip(str(exc))


@pytest.mark.parametrize("name", HULLS)
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture],
          derandomize=True)
@given(A=shape, B=shape)
def test_an_inscribed_hull_never_reports_a_smaller_separation(name, A, B):
    """P_A inside A and P_B inside B imply sd(P_A, P_B) >= sd(A, B), penetration included."""
    backend = _backend(name)
    res = backend.distance(A, B)
    exact = closed_form(A, B)
    info = backend.pair_info(A, B)
    solver_tol = 1e-4  # FCL's fixed libccd tolerance dominates
    assert res.distance >= exact - solver_tol
    assert res.distance <= exact + info["hausdorff_a"] + info["hausdorff_b"] + solver_tol


@pytest.mark.parametrize("name", ["coal", "mujoco", "fcl-unsigned"])
@settings(max_examples=40, deadline=None, derandomize=True)
@given(A=shape, B=shape)
def test_analytic_peers_are_exact_and_symmetric_on_capsules(name, A, B):
    backend = _backend(name)
    ab, ba = backend.distance(A, B), backend.distance(B, A)
    if not hasattr(ab, "distance"):  # fcl-unsigned on penetrating non-capsule pairs: flagged
        assert ab.code == "unsigned_sentinel" and closed_form(A, B) < 0
        return
    # exact up to rounding; FCL's segment-segment routine loses a few digits on nearly parallel
    # segments (measured: 1e-12 m on overlapping 25 cm capsules skewed by 1e-12 m)
    assert ab.distance == pytest.approx(closed_form(A, B), abs=ANALYTIC_ATOL_M)
    assert ab.distance == pytest.approx(ba.distance, abs=ANALYTIC_ATOL_M)
