"""Rotations and seeded random shapes: the one generator module of the suite and its tests.

Every random shape or rotation the suite draws comes from here, so that a seed means the same
shapes everywhere. The streams are fixed: committed case families regenerate their pairs from
their seeds through :func:`random_shape`, so changing the order of the draws changes the cases.
Lengths are metres; rotation matrices have the body's local axes as columns.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import reference_impl as ri

__all__ = [
    "quaternion_to_matrix",
    "frame_from_axis",
    "tangent_basis",
    "random_rotation",
    "random_rotations",
    "random_shape",
    "body_sized_batch",
]


def quaternion_to_matrix(q) -> np.ndarray:
    """Rotation matrices of unit quaternions ``[w, x, y, z]``.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Unit quaternions (not normalised here).

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)
    """
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (``np.cross`` costs ~20 us per call on single vectors)."""
    return np.array([u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]])


def frame_from_axis(axis: np.ndarray) -> np.ndarray:
    """A deterministic rotation whose third column is ``axis``.

    Parameters
    ----------
    axis : array, shape (3,)
        Unit vector.

    Returns
    -------
    rotation : array, shape (3, 3)
        Orthonormal, det +1, ``rotation[:, 2] == axis``.
    """
    z = np.asarray(axis, dtype=np.float64)
    helper = np.zeros(3)
    helper[int(np.argmin(np.abs(z)))] = 1.0  # the world axis least aligned with z
    x = _cross(helper, z)
    x /= np.sqrt(x @ x)
    y = _cross(z, x)
    return np.array([x, y, z]).T


def tangent_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal ``e1, e2``, each shape (3,), spanning the plane tangent to the unit sphere at the unit
    vector ``u``, shape (3,): ``e1 = u x w / |u x w|`` with ``w`` the world axis least aligned with ``u``,
    and ``e2 = u x e1``."""
    helper = np.zeros(3)
    helper[int(np.argmin(np.abs(u)))] = 1.0
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """One uniformly random rotation, shape (3, 3), from four normal draws."""
    q = rng.normal(size=4)
    return quaternion_to_matrix(q / np.linalg.norm(q))


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` uniformly random rotations, shape (n, 3, 3), from ``4 n`` normal draws.

    A draw whose quaternion is shorter than 1e-3 (probability about 1e-12) is drawn again, so
    the normalisation never divides by almost zero.
    """
    q = rng.normal(size=(n, 4))
    while np.any(bad := np.linalg.norm(q, axis=1) < 1e-3):
        q[bad] = rng.normal(size=(int(bad.sum()), 4))
    return quaternion_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))


def random_shape(kind: str, rng: np.random.Generator, size_min: float, size_max: float) -> ri.Shape:
    """One shape centred at the origin with log-uniform sizes in ``[size_min, size_max]`` (m).

    Sizes are diameters: radii and semi-axes are half a drawn size. This is the stream the case
    families regenerate their pairs from.
    """

    import reference_impl as ri  # here, not at the top: rotations alone must not load the kernels

    def size():
        return float(np.exp(rng.uniform(np.log(size_min), np.log(size_max))))

    if kind == "sphere":
        return ri.Sphere(np.zeros(3), 0.5 * size())
    if kind == "capsule":
        half = 0.5 * size() * rng.uniform(0.0, 1.0)
        axis = rng.normal(size=3)
        axis *= half / np.linalg.norm(axis)
        return ri.Capsule(-axis, axis, 0.5 * size())
    semi = np.array([0.5 * size() for _ in range(3)])
    if kind == "ellipsoid":
        return ri.Ellipsoid(np.zeros(3), random_rotation(rng), semi)
    return ri.EllipticalCapsule(np.zeros(3), random_rotation(rng), semi, 0.5 * size() * rng.uniform(0.0, 1.0))


def body_sized_batch(kind: str, n: int, rng: np.random.Generator, radius_max: float = 0.2) -> ri.Shape:
    """A batch of ``n`` body-sized shapes within about 30 cm of the origin.

    Gaps and penetrations mix; used for timing and for compiling the kernels.

    Parameters
    ----------
    kind : str
        Shape kind.
    n : int
        Batch size.
    rng : numpy.random.Generator
    radius_max : float
        Largest sphere radius (m); the other kinds' sizes are fixed ranges of 1-20 cm.
    """
    import reference_impl as ri

    c = rng.normal(size=(n, 3)) * 0.3
    if kind == "sphere":
        return ri.Sphere(c, rng.uniform(0.01, radius_max, n))
    if kind == "capsule":
        d = rng.normal(size=(n, 3)) * 0.1
        return ri.Capsule(c - d, c + d, rng.uniform(0.01, 0.1, n))
    if kind == "ellipsoid":
        return ri.Ellipsoid(c, random_rotations(rng, n), rng.uniform(0.02, 0.2, (n, 3)))
    return ri.EllipticalCapsule(c, random_rotations(rng, n), rng.uniform(0.02, 0.2, (n, 3)), rng.uniform(0, 0.2, n))
