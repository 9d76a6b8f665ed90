"""Benchmark fixtures: seeded batches per pair type, built once per run (coal peers: peers.py)."""

import zlib

import numpy as np
import pytest

import reference_impl as ri
from reference_impl.distance import pack_volumes
from scabench.geometry import body_sized_batch


@pytest.fixture(scope="package")
def pair_batches():
    """Seeded batches per pair type: ``get(kind_a, kind_b, n)``."""
    cache = {}

    def get(kind_a, kind_b, n):
        key = (kind_a, kind_b, n)
        if key not in cache:
            # crc32, not hash(): str hashes change per process (PYTHONHASHSEED), the batches must not.
            rng = np.random.default_rng(zlib.crc32(repr(key).encode()))
            cache[key] = (body_sized_batch(kind_a, n, rng), body_sized_batch(kind_b, n, rng))
        return cache[key]

    return get


@pytest.fixture(scope="package")
def split_batches(pair_batches):
    """``get(kind_a, kind_b, n, which)``: the separated or penetrating pairs of a larger batch."""
    cache = {}

    def get(kind_a, kind_b, n, which):
        key = (kind_a, kind_b, n, which)
        if key not in cache:
            A, B = pair_batches(kind_a, kind_b, 4 * n)
            d = ri.signed_distance(A, B).distance
            keep = {"separated": d > 0, "penetrating": d < 0, "shallow": (d < 0) & (d > -0.02)}[which]
            idx = np.nonzero(keep)[0][:n]
            cache[key] = (A[idx], B[idx])
        return cache[key]

    return get


@pytest.fixture(scope="package")
def posture():
    """The humanoid's volumes in one posture (arms raised forward and crossing, legs apart)."""
    humanoid = pytest.importorskip("scabench.motion.humanoid.model")
    from scabench.motion.humanoid.volumes import shape_batch, volume_poses

    model = humanoid.load_humanoid()
    q = model.zero_posture()
    for name, deg in (("left_shoulder_flexion", 40.0), ("right_shoulder_flexion", 25.0),
                      ("left_shoulder_abduction", -20.0), ("right_elbow", 70.0), ("left_elbow", 30.0),
                      ("waist_rotation", 10.0)):
        q[model.dof_index(name)] = np.radians(deg)
    q = model.clip_to_limits(q)
    poses = volume_poses(model, q)
    shapes = [shape_batch(poses, [i])[0] for i in range(len(poses.names))]
    pairs = np.asarray(model.pairs, dtype=np.int64)
    return shapes, pack_volumes(*shapes), pairs[:, 0].copy(), pairs[:, 1].copy()
