"""Hypothesis strategies for the four primitives and for pairs of them.

Everything is drawn by hypothesis itself (no RNG inside a strategy), so examples shrink and replay:
rotations come from hypothesis-drawn quaternions (four floats, normalised; near-zero norms are
rejected), sizes are 1-50 cm (radii and semi-axes in [0.5, 25] cm, segment lengths in [0, 50] cm,
so zero-length capsules and ``half_length = 0`` appear as boundary examples), positions lie within
about 1 m of the origin.
"""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st
from pairgen import LENGTH_MAX, SIZE_MAX, SIZE_MIN

import reference_impl as ri
from scabench.geometry import quaternion_to_matrix

__all__ = [
    "quaternions",
    "rotations",
    "unit_vectors",
    "points",
    "sizes",
    "shapes",
    "round_shapes",
    "pairs",
    "SHAPE_KINDS",
]

SHAPE_KINDS = ("sphere", "capsule", "ellipsoid", "elliptical_capsule")

_unit_float = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


def quaternions() -> st.SearchStrategy[np.ndarray]:
    """Unit quaternions (w, x, y, z): four drawn floats, normalised, near-zero norms rejected."""
    return (
        st.tuples(_unit_float, _unit_float, _unit_float, _unit_float)
        .map(lambda q: np.array(q, dtype=np.float64))
        .filter(lambda q: np.linalg.norm(q) > 1e-3)
        .map(lambda q: q / np.linalg.norm(q))
    )


def rotations() -> st.SearchStrategy[np.ndarray]:
    """Rotation matrices (3, 3) with det +1, from :func:`quaternions`."""
    return quaternions().map(lambda q: quaternion_to_matrix(q / np.linalg.norm(q)))


def unit_vectors() -> st.SearchStrategy[np.ndarray]:
    """Unit vectors (3,): the third column of a drawn rotation."""
    return rotations().map(lambda r: r[:, 2].copy())


def points(extent: float = 1.0) -> st.SearchStrategy[np.ndarray]:
    """Points (3,) with coordinates in [-extent, extent]."""
    c = st.floats(-extent, extent, allow_nan=False, allow_infinity=False)
    return st.tuples(c, c, c).map(lambda p: np.array(p, dtype=np.float64))


def sizes() -> st.SearchStrategy[float]:
    """A radius or semi-axis in metres (0.5-25 cm)."""
    return st.floats(SIZE_MIN, SIZE_MAX, allow_nan=False, allow_infinity=False)


def lengths() -> st.SearchStrategy[float]:
    """A segment length in metres (0-50 cm; 0 is a legal, hard case)."""
    return st.floats(0.0, LENGTH_MAX, allow_nan=False, allow_infinity=False)


@st.composite
def shapes(draw, kind: str, center=None, *, rounded: bool = False):
    """One shape of ``kind``.

    Parameters
    ----------
    kind : str
        ``sphere``, ``capsule``, ``ellipsoid`` or ``elliptical_capsule``.
    center : ndarray, shape (3,), optional
        Fixed centre (segment midpoint for a capsule); drawn from :func:`points` when omitted.
    rounded : bool
        Ellipsoids and elliptical capsules get equal semi-axes (a = b = c), i.e. a sphere or a
        circular capsule in disguise.
    """
    c = draw(points()) if center is None else np.asarray(center, dtype=np.float64)
    if kind == "sphere":
        return ri.Sphere(c, draw(sizes()))
    if kind == "capsule":
        axis = draw(unit_vectors())
        half = 0.5 * draw(lengths())
        return ri.Capsule(c - half * axis, c + half * axis, draw(sizes()))
    rot = draw(rotations())
    if rounded:
        r = draw(sizes())
        axes = np.array([r, r, r])
    else:
        axes = np.array([draw(sizes()), draw(sizes()), draw(sizes())])
    if kind == "ellipsoid":
        return ri.Ellipsoid(c, rot, axes)
    if kind == "elliptical_capsule":
        return ri.EllipticalCapsule(c, rot, axes, 0.5 * draw(lengths()))
    raise ValueError(f"unknown kind {kind!r}")


def round_shapes(kind: str, center=None):
    """Shapes of ``kind`` that are Minkowski sums with a ball (see :func:`shapes` ``rounded``)."""
    return shapes(kind, center, rounded=True)


@st.composite
def pairs(draw, kind_a: str, kind_b: str, *, round_a: bool = False, max_offset: float = 0.8):
    """Two shapes whose centres are at most ``max_offset`` apart (penetrating, touching-ish and apart).

    The offset's length is drawn from [0, max_offset], so examples shrink towards concentric
    (deeply penetrating) configurations.
    """
    A = draw(shapes(kind_a, rounded=round_a))
    ca = _center_of(A)
    offset = draw(unit_vectors()) * draw(st.floats(0.0, max_offset, allow_nan=False))
    B = draw(shapes(kind_b, ca + offset))
    return A, B


def _center_of(shape) -> np.ndarray:
    if shape.kind == "capsule":
        return 0.5 * (np.asarray(shape.a) + np.asarray(shape.b))
    return np.asarray(shape.center)
