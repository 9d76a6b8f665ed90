"""Fixtures shared by the backend tests."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import reference_impl as ri


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


def _reference_ready() -> str | None:
    try:
        ri.signed_distance(ri.Sphere([0, 0, 0], 1.0), ri.Sphere([3, 0, 0], 1.0))
    except NotImplementedError as exc:
        return f"reference_impl.signed_distance not implemented yet ({exc})"
    return None


@pytest.fixture
def reference_ready():
    """Skip a test that needs the exact reference while it is a placeholder."""
    reason = _reference_ready()
    if reason:
        pytest.skip(reason)


@pytest.fixture(autouse=True)
def _quiet_coal_deprecations():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        yield
