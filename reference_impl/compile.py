"""Compiling parts of the batch kernels on their own, so that a cold compile can run in parallel.

A process that compiles a batch kernel compiles every solver it calls in line, one after the other.
A solver compiled first, in another process, is found in the kernel cache
(:func:`reference_impl.kernel_cache_dir`) when the batch kernel reaches it, and loaded instead. The
two-ellipsoid batch kernel is the longest compile of all (about a minute on one core), a third of it in
its two-ellipsoid solver.
"""

import numpy as np

from ._kernels.pairs import two_ellipsoid_pair

__all__ = ["PARTS", "compile_part"]

#: The parts :func:`compile_part` compiles.
PARTS = ("two-ellipsoid-solver",)


def compile_part(name: str) -> None:
    """Compile one part of the batch kernels (or load it from the kernel cache) in this process.

    Parameters
    ----------
    name : str
        One of :data:`PARTS`.

    Raises
    ------
    ValueError
        If ``name`` is not a part.
    """
    if name not in PARTS:
        raise ValueError(f"unknown kernel part {name!r}; known: {', '.join(PARTS)}")
    # The argument types the batch kernel calls it with (C-contiguous float64 rows, a boolean), on a
    # separated pair.
    out = np.zeros((3, 3))
    two_ellipsoid_pair(np.zeros(3), 0.0, np.eye(3), np.full(3, 0.1), np.zeros(3),
                       np.array([1.0, 0.0, 0.0]), 0.0, np.eye(3), np.full(3, 0.1), np.zeros(3),
                       out[0], out[1], out[2], np.bool_(False), np.zeros(3))
