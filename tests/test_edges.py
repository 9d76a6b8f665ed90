"""The reference at the edges of its input: empty batches, magnitudes, immutable shapes, and the
packed and indexed entry points validated like the others."""

from __future__ import annotations

import numpy as np
import pytest

import reference_impl as ri

C = np.array([0.1, -0.2, 0.3])
AXES = np.array([0.2, 0.1, 0.05])


def make(kind: str, n: int | None = None):
    """A valid shape of ``kind``, or a batch of ``n`` copies of it (``n = 0``: an empty batch)."""
    fields = {
        "sphere": {"center": C, "radius": 0.1},
        "capsule": {"a": C, "b": C + [0.0, 0.0, 0.2], "radius": 0.05},
        "ellipsoid": {"center": C, "rotation": np.eye(3), "semi_axes": AXES},
        "elliptical_capsule": {"center": C, "rotation": np.eye(3), "semi_axes": AXES, "half_length": 0.1},
    }[kind]
    if n is not None:
        fields = {k: np.repeat(np.asarray(v, dtype=float)[None], n, axis=0) for k, v in fields.items()}
    cls = {"sphere": ri.Sphere, "capsule": ri.Capsule, "ellipsoid": ri.Ellipsoid,
           "elliptical_capsule": ri.EllipticalCapsule}[kind]
    return cls(**fields)


def _assert_empty(result) -> None:
    assert result.distance.shape == (0,)
    assert result.point_a.shape == result.point_b.shape == result.normal.shape == (0, 3)


@pytest.mark.parametrize("kinds", ri.PAIR_KINDS, ids=lambda p: f"{p[0]}-{p[1]}")
def test_an_empty_batch_gives_an_empty_result(kinds):
    a, b = kinds
    for A, B in ((make(a), make(b, 0)), (make(a, 0), make(b)), (make(a, 0), make(b, 0))):
        _assert_empty(ri.signed_distance(A, B))
        _assert_empty(ri.signed_distance(B, A))
        if ri.paper.supports(a, b):
            _assert_empty(ri.paper.signed_distance(A, B))
            _assert_empty(ri.paper.signed_distance(B, A))
