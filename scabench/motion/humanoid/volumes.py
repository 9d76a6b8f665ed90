"""World poses of the collision volumes and the collision pairs, ready for :mod:`reference_impl`.

Typical use for a trajectory ``q`` of shape (T, n_dof)::

    poses = volume_poses(model, q)                    # every volume, every frame
    for batch in pair_batches(model, poses):           # one batch per (kind_a, kind_b)
        res = reference_impl.signed_distance(batch.shape_a, batch.shape_b)
        d = batch.unflatten(res.distance)              # (T, n_pairs_of_this_kind)

The shapes follow reference_impl's conventions: rotation columns are local axes, an elliptical
capsule's axis is local z, a capsule is its segment ``a``-``b`` and radius.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scabench.motion.humanoid.kinematics import forward_kinematics
from scabench.motion.humanoid.model import Humanoid

__all__ = ["VolumePoses", "PairBatch", "volume_poses", "collision_pairs", "shape_batch", "pair_batches"]


@dataclass(frozen=True)
class VolumePoses:
    """Every collision volume's world pose for one posture or a trajectory.

    Attributes
    ----------
    names : tuple of str, length V
    kinds : tuple of str, length V
        ``"sphere"``, ``"capsule"``, ``"ellipsoid"`` or ``"elliptical_capsule"``.
    center : ndarray, shape (..., V, 3)
    rotation : ndarray, shape (..., V, 3, 3)
        Columns are the volume's local axes in the base frame; column 2 is a capsule's axis.
    semi_axes : ndarray, shape (V, 3)
    half_length : ndarray, shape (V,)
    radius : ndarray, shape (V,)
        NaN for ellipsoids and elliptical capsules.
    """

    names: tuple
    kinds: tuple
    center: np.ndarray
    rotation: np.ndarray
    semi_axes: np.ndarray
    half_length: np.ndarray
    radius: np.ndarray

    @property
    def a(self) -> np.ndarray:
        """First end of each capsule segment, shape (..., V, 3) (centre - half_length * axis)."""
        return self.center - self.half_length[:, None] * self.rotation[..., :, 2]

    @property
    def b(self) -> np.ndarray:
        """Second end of each capsule segment, shape (..., V, 3)."""
        return self.center + self.half_length[:, None] * self.rotation[..., :, 2]

    def index(self, name: str) -> int:
        return self.names.index(name)


def volume_poses(model: Humanoid, q) -> VolumePoses:
    """World poses of all volumes.

    Parameters
    ----------
    model : Humanoid
    q : array-like, shape (n_dof,) or (T, n_dof)

    Returns
    -------
    VolumePoses
        ``center`` of shape (V, 3) or (T, V, 3), ``rotation`` (V, 3, 3) or (T, V, 3, 3).
    """
    frames = forward_kinematics(model, q)
    static = _static_arrays(model)
    Rb = frames.rotations[..., static["body"], :, :]
    pb = frames.positions[..., static["body"], :]
    center = pb + (Rb @ static["local_c"][:, :, None])[..., 0]
    rotation = Rb @ static["local_R"]
    return VolumePoses(
        names=model.volume_names,
        kinds=static["kinds"],
        center=center,
        rotation=rotation,
        semi_axes=static["semi_axes"],
        half_length=static["half_length"],
        radius=static["radius"],
    )


_STATIC: dict = {}


def _static_arrays(model: Humanoid) -> dict:
    """The posture-independent arrays of a model's volumes, built once per model (read-only)."""
    key = (id(model), model.content_hash)
    if key not in _STATIC:
        arrays = {
            "body": np.array([model.body_index(v.body) for v in model.volumes]),
            "local_c": np.array([v.center for v in model.volumes]),
            "local_R": np.array([v.rotation for v in model.volumes]),
            "semi_axes": np.array([v.semi_axes for v in model.volumes]),
            "half_length": np.array([v.half_length for v in model.volumes]),
            "radius": np.array([v.radius for v in model.volumes]),
        }
        for a in arrays.values():
            a.setflags(write=False)
        arrays["kinds"] = tuple(v.kind for v in model.volumes)
        if len(_STATIC) > 8:
            _STATIC.clear()
        _STATIC[key] = arrays
    return _STATIC[key]


def collision_pairs(model: Humanoid) -> tuple[np.ndarray, tuple]:
    """The collision pairs.

    Returns
    -------
    pairs : ndarray of int, shape (P, 2)
        Volume indices (into ``model.volumes`` and :class:`VolumePoses`), first < second.
    names : tuple of (str, str), length P
    """
    return model.pairs.copy(), model.pair_names


def shape_batch(poses: VolumePoses, volumes):
    """A reference_impl shape batch for volumes of one kind, all frames flattened.

    Parameters
    ----------
    poses : VolumePoses
    volumes : array of int, shape (K,)
        Indices of volumes of one kind (repeats allowed).

    Returns
    -------
    reference_impl.Shape
        Batch of ``T * K`` shapes (frame-major: frame 0's K volumes first), or K for one posture.
    """
    import reference_impl as ri

    volumes = np.asarray(volumes, dtype=np.int64)
    kinds = {poses.kinds[i] for i in volumes}
    if len(kinds) != 1:
        raise ValueError(f"volumes: expected one kind, got {sorted(kinds)}")
    kind = kinds.pop()
    center = poses.center[..., volumes, :].reshape(-1, 3)
    rotation = poses.rotation[..., volumes, :, :].reshape(-1, 3, 3)
    reps = center.shape[0] // len(volumes)
    tile = lambda x: np.tile(x, (reps,) + (1,) * (x.ndim - 1))  # noqa: E731
    if kind == "sphere":
        return ri.Sphere(center, tile(poses.radius[volumes]))
    if kind == "capsule":
        a = poses.a[..., volumes, :].reshape(-1, 3)
        b = poses.b[..., volumes, :].reshape(-1, 3)
        return ri.Capsule(a, b, tile(poses.radius[volumes]))
    if kind == "ellipsoid":
        return ri.Ellipsoid(center, rotation, tile(poses.semi_axes[volumes]))
    return ri.EllipticalCapsule(center, rotation, tile(poses.semi_axes[volumes]), tile(poses.half_length[volumes]))


@dataclass(frozen=True)
class PairBatch:
    """The pairs of one kind combination, as two reference_impl batches of equal length.

    Attributes
    ----------
    kinds : (str, str)
    pair_index : ndarray of int, shape (K,)
        Rows of ``model.pairs`` in this batch.
    volume_a, volume_b : ndarray of int, shape (K,)
        Volume indices of the A and B side of each pair.
    shape_a, shape_b : reference_impl.Shape
        Batches of ``T * K`` shapes (frame-major).
    n_frames : int or None
        T, or None for a single posture.
    """

    kinds: tuple
    pair_index: np.ndarray
    volume_a: np.ndarray
    volume_b: np.ndarray
    shape_a: object
    shape_b: object
    n_frames: int | None

    def unflatten(self, values: np.ndarray) -> np.ndarray:
        """Reshape a per-pair result of shape (T * K, ...) to (T, K, ...) (or (K, ...))."""
        values = np.asarray(values)
        k = len(self.pair_index)
        return values.reshape(((self.n_frames,) if self.n_frames is not None else ()) + (k,) + values.shape[1:])


def pair_batches(model: Humanoid, poses: VolumePoses, pairs=None) -> list[PairBatch]:
    """Group collision pairs by kind combination and build the shape batches.

    Within a batch the volume whose kind comes first in ``reference_impl`` 's kind order
    (sphere, capsule, ellipsoid, elliptical capsule) is ``shape_a``; for equal kinds the pair's own
    order is kept. ``volume_a`` / ``volume_b`` say which volume is which, so ``point_a`` and
    ``normal`` of a result can be attributed.

    Parameters
    ----------
    model : Humanoid
    poses : VolumePoses
        From :func:`volume_poses` for one posture or a trajectory.
    pairs : array of int, shape (P, 2), optional
        Default ``model.pairs``.

    Returns
    -------
    list of PairBatch
    """
    from reference_impl.shapes import SHAPE_KINDS

    pairs = model.pairs if pairs is None else np.asarray(pairs, dtype=np.int64)
    n_frames = poses.center.shape[0] if poses.center.ndim == 3 else None
    order = {k: i for i, k in enumerate(SHAPE_KINDS)}
    groups: dict[tuple[str, str], list[tuple[int, int, int]]] = {}
    for row, (i, j) in enumerate(pairs):
        ki, kj = poses.kinds[i], poses.kinds[j]
        if order[ki] > order[kj]:
            i, j, ki, kj = j, i, kj, ki
        groups.setdefault((ki, kj), []).append((row, i, j))
    out = []
    for kinds, items in groups.items():
        rows = np.array([r for r, _, _ in items])
        first = np.array([i for _, i, _ in items])
        second = np.array([j for _, _, j in items])
        out.append(PairBatch(kinds, rows, first, second, shape_batch(poses, first), shape_batch(poses, second), n_frames))
    return out
