"""Reference implementation of the elliptical-capsule self-collision method (Dube & Tapson).

Exact signed distance between the body model's primitives (sphere, circular capsule, ellipsoid,
elliptical capsule), the paper-faithful variant (:mod:`reference_impl.paper`), and the paper's
avoidance law and joining function (:mod:`reference_impl.avoidance`).
"""

from . import paper
from .distance import (
    empty_result,
    pack,
    pack_posed,
    pack_volumes,
    signed_distance,
    signed_distance_indexed,
    signed_distance_packed,
)
from .result import DistanceResult
from .shapes import PAIR_KINDS, Capsule, Ellipsoid, EllipticalCapsule, Shape, Sphere
from .tolerance import tol

__all__ = [
    "Sphere",
    "Capsule",
    "Ellipsoid",
    "EllipticalCapsule",
    "Shape",
    "DistanceResult",
    "signed_distance",
    "signed_distance_packed",
    "signed_distance_indexed",
    "pack",
    "pack_posed",
    "pack_volumes",
    "empty_result",
    "paper",
    "tol",
    "PAIR_KINDS",
]
