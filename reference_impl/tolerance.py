"""One tolerance object for the whole package, instead of magic numbers scattered around."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Tolerance:
    """Numerical tolerances used by the reference implementation.

    Attributes
    ----------
    rotation : float
        Largest accepted deviation of ``R^T R`` from the identity and of ``det R`` from 1.
    parallel : float
        Below this value of ``|u x v|^2 / (|u|^2 |v|^2)`` two directions count as parallel.
    kink : float
        A segment whose direction is within this (relative) amount of perpendicular to the
        optimal direction is treated as a face, not a vertex, when witness points are chosen.
    """

    rotation: float = 1e-9
    parallel: float = 1e-14
    kink: float = 1e-9


tol = Tolerance()
