"""Backends: one adapter per library behind a common protocol (see :mod:`.base`).

>>> from scabench.backends import get_backend, available_backends
>>> backend = get_backend("coal-hull@fine")            # doctest: +SKIP
>>> backend.distance(A, B)                             # doctest: +SKIP
DistanceResult(...) | Unsupported(...) | NoSignedDistance(...)

Importing this package imports no collision library; adapters load on first use.
"""

from scabench.backends.base import (
    NO_SIGNED_CODES,
    Backend,
    BackendBase,
    BatchResult,
    NoSignedDistance,
    Outcome,
    Unsupported,
    describe,
    distance_batch,
)
from scabench.backends.registry import (
    BUILTIN_BACKENDS,
    TESSELLATED_BACKENDS,
    BackendStatus,
    BackendUnavailable,
    UserBackend,
    at_default_level,
    available_backends,
    get_backend,
)

__all__ = [
    "at_default_level",
    "Backend",
    "BackendBase",
    "BackendStatus",
    "BackendUnavailable",
    "BatchResult",
    "BUILTIN_BACKENDS",
    "NO_SIGNED_CODES",
    "NoSignedDistance",
    "Outcome",
    "TESSELLATED_BACKENDS",
    "Unsupported",
    "UserBackend",
    "available_backends",
    "describe",
    "distance_batch",
    "get_backend",
]
