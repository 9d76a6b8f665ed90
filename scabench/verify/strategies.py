"""Hypothesis strategies for body-sized shapes and pairs (used by the hunter and the property runner).

Rotations come from hypothesis-drawn quaternions (never from an RNG inside a strategy), so every
example shrinks and replays. Sizes are 1-50 cm; pairs are placed within reach of each other so that
both gaps and penetrations occur.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
from hypothesis import strategies as st

import reference_impl as ri
from scabench.geometry import quaternion_to_matrix

__all__ = ["rotations", "shapes", "pairs", "SIZE_MIN", "SIZE_MAX", "source_independent_draws"]

SIZE_MIN = 0.01
SIZE_MAX = 0.5


def _length(lo=SIZE_MIN / 2, hi=SIZE_MAX / 2):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def rotations(draw):
    """Rotation matrices (3, 3) from a drawn quaternion; near-zero quaternions are rejected."""
    q = np.array(draw(st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4)))
    n = np.linalg.norm(q)
    if n < 1e-3:
        q, n = np.array([1.0, 0.0, 0.0, 0.0]), 1.0
    return quaternion_to_matrix(q / n)


def _vector(scale):
    return st.lists(st.floats(-scale, scale, allow_nan=False), min_size=3, max_size=3).map(np.array)


@st.composite
def shapes(draw, kind: str, center_scale: float = 0.0):
    """One shape of ``kind`` centred within ``center_scale`` of the origin."""
    c = draw(_vector(center_scale)) if center_scale > 0 else np.zeros(3)
    if kind == "sphere":
        return ri.Sphere(c, draw(_length()))
    if kind == "capsule":
        half = draw(_vector(1.0))
        n = np.linalg.norm(half)
        half = half / n * draw(st.floats(0.0, SIZE_MAX / 2)) if n > 1e-6 else np.zeros(3)
        return ri.Capsule(c - half, c + half, draw(_length()))
    axes = np.array([draw(_length()) for _ in range(3)])
    if kind == "ellipsoid":
        return ri.Ellipsoid(c, draw(rotations()), axes)
    if kind == "elliptical_capsule":
        return ri.EllipticalCapsule(c, draw(rotations()), axes, draw(st.floats(0.0, SIZE_MAX / 2)))
    raise ValueError(f"kind: unknown shape kind {kind!r}")


@st.composite
def pairs(draw, kind_a: str, kind_b: str):
    """(A, B) with A near the origin and B offset by up to 60 cm: gaps, contacts and overlaps."""
    a = draw(shapes(kind_a))
    b = draw(shapes(kind_b))
    return a, b.translated(draw(_vector(0.6)))


@contextmanager
def source_independent_draws() -> Iterator[None]:
    """Searches in this block draw nothing from the source code of the modules the process imported.

    hypothesis mixes into its draws, now and then, literal constants it collects from every imported
    module outside site-packages: the caller's own code, and scabench's when it runs from a checkout
    (not when it is installed). A seeded search would then visit other examples installed than in a
    checkout, or after any edit that adds or removes a number anywhere in the code. Here that pool is
    empty, so a seed gives the same search wherever it runs; hypothesis' own constants (0, extremes,
    subnormals) are still drawn. Uses hypothesis internals; where they differ this does nothing.
    """
    try:
        from hypothesis.internal.conjecture import providers

        collect, cache, empty = providers._get_local_constants, providers.CONSTANTS_CACHE.cache, providers.Constants()
    except (ImportError, AttributeError):  # another hypothesis: its draws are its own business
        yield
        return
    providers._get_local_constants = lambda: empty
    cache.clear()  # the permitted constants per draw kind are cached with the local pool in them
    try:
        yield
    finally:
        providers._get_local_constants = collect
        cache.clear()
