"""The reference and paper wrappers (skipped while reference_impl raises NotImplementedError)."""

from __future__ import annotations

import numpy as np
import pytest

import reference_impl as ri
from scabench.backends import BatchResult, Unsupported, distance_batch, get_backend
from scabench.backends.reference import ReferenceBackend

from ._oracle import assert_convention, closed_form, oracle, random_pair, sampled_outcomes


def test_not_implemented_becomes_unsupported_never_a_number():
    def placeholder(A, B):
        raise NotImplementedError("kernels not written yet")

    backend = ReferenceBackend(name="reference", function=placeholder)
    A, B = ri.Sphere([0, 0, 0], 0.1), ri.Sphere([1, 0, 0], 0.1)
    out = backend.distance(A, B)
    assert isinstance(out, Unsupported) and "kernels not written yet" in out.reason
    batch = backend.distance_batch(A.as_batch(3), B.as_batch(3))
    assert (batch.status == "unsupported").all() and np.isnan(batch.distance).all()


@pytest.mark.usefixtures("reference_ready")
@pytest.mark.parametrize("pair", [("capsule", "capsule"), ("sphere", "capsule"), ("ellipsoid", "elliptical_capsule")])
def test_reference_backend_is_exact(pair, rng):
    exact_distance = closed_form if set(pair) <= {"sphere", "capsule"} else oracle
    for A, B, exact, res in sampled_outcomes(get_backend("reference"), pair, rng, 4, exact=exact_distance):
        assert res.distance == pytest.approx(exact, abs=1e-9)
        assert_convention(res, A, B, atol=1e-9, surface_atol=1e-9)


@pytest.mark.usefixtures("reference_ready")
def test_reference_batch_path_equals_the_scalar_path(rng):
    backend = get_backend("reference")
    pairs = [random_pair("capsule", "ellipsoid", rng) for _ in range(6)]
    A = ri.Capsule(np.array([p[0].a for p in pairs]), np.array([p[0].b for p in pairs]),
                   np.array([p[0].radius for p in pairs]))
    B = ri.Ellipsoid(np.array([p[1].center for p in pairs]), np.array([p[1].rotation for p in pairs]),
                     np.array([p[1].semi_axes for p in pairs]))
    out = distance_batch(backend, A, B)
    assert isinstance(out, BatchResult) and out.ok.all()
    for i, (a, b) in enumerate(pairs):
        assert out.distance[i] == backend.distance(a, b).distance


def test_paper_backend_matches_the_exact_answer_on_capsules(rng):
    backend = get_backend("paper")
    A, B = random_pair("capsule", "capsule", rng)
    out = backend.distance(A, B)
    if isinstance(out, Unsupported):
        pytest.skip(out.reason)
    assert out.distance == pytest.approx(closed_form(A, B), abs=1e-9)
    assert backend.info == {"method": "paper eqs (1)-(12), as written"}
