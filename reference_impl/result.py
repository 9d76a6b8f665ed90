"""The result type shared by the exact kernels, the paper variant and every backend."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class DistanceResult(NamedTuple):
    """Signed distance between two shapes and its witnesses.

    Attributes
    ----------
    distance : float or array, shape (N,)
        Positive: Euclidean gap. Negative: minus the translational penetration depth.
    point_a : array, shape (3,) or (N, 3)
        Witness point on the surface of A.
    point_b : array, shape (3,) or (N, 3)
        Witness point on the surface of B; ``point_b - point_a = distance * normal``.
    normal : array, shape (3,) or (N, 3)
        Unit vector from A towards B: moving B by ``-distance * normal`` makes the shapes touch.
    """

    distance: float | np.ndarray
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray

    def item(self, index: int) -> DistanceResult:
        """The result of one pair out of a batch result."""
        return DistanceResult(float(self.distance[index]), self.point_a[index].copy(),
                              self.point_b[index].copy(), self.normal[index].copy())
