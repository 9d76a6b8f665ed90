"""Reference implementation of the elliptical-capsule self-collision method (Dube & Tapson).

Exact signed distance between the body model's primitives (sphere, circular capsule, ellipsoid,
elliptical capsule), the paper-faithful variant (:mod:`reference_impl.paper`), and the paper's
avoidance law and joining function (:mod:`reference_impl.avoidance`).
"""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

from . import paper
from ._kernels import cache_dir as kernel_cache_dir
from .compile import compile_part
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

try:
    #: Version of the ``scabench`` distribution that ships this package (pyproject.toml is the single source).
    __version__ = _version("scabench")
except PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0+unknown"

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
    "kernel_cache_dir",
    "compile_part",
    "__version__",
]
