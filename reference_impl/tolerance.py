"""The package's numerical tolerances in one object.

The kernels read these values when they are imported and numba compiles them in as constants, so
the object is frozen: a value is changed here, in the source, not at run time.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerance:
    """Numerical tolerances of the reference implementation (each with the reason for its value).

    Attributes
    ----------
    rotation : float
        Largest accepted deviation of ``R^T R`` from the identity and of ``det R`` from 1 (input
        validation; rotations built in float64 and re-orthonormalised sit far below it).
    certificate_two : float
        Duality gap (and witness residual) accepted for two-ellipsoid pairs, relative to the size of
        the pair: a certified distance is within ``1e-12 x size`` of exact, far below the 1e-9 m the
        suite checks, while staying ~1e4 ulp above the rounding of ``H``.
    certificate_one : float
        Duality gap accepted by the one-ellipsoid fast path, relative to the size of the pair (its
        closed-form strata reach a few ulp; anything looser than this goes to the enumeration).
    kink : float
        A segment whose relative cosine with the optimal direction is below this is treated as a
        face, not a vertex, when witness points are chosen (a direction from Newton steps is good to
        ~1e-8 rad on a kink circle; above that the segment's end is the witness).
    kink_polish : float
        The two-ellipsoid polish searches a kink circle when the direction is within this sine of it
        (a branch-and-bound cell near the minimum is this small before the polish takes over).
    newton_step : float
        A two-ellipsoid Newton step shorter than this (rad) ends the iteration in its stratum: with
        quadratic convergence the next step would be below rounding.
    oblique_circles : float
        Two kink circles meeting at a smaller sine than this are refused by the two-ellipsoid walk
        (their intersection is ill-conditioned; the exhaustive search takes the pair).
    merge_segments : float
        Segments within this sine of parallel share one kink circle (the gap grows by about
        sine x length, so only exact parallelism to rounding qualifies).
    near_parallel : float
        Below this ``sin^2`` of the angle between two segments the closest points use the
        near-parallel formulation (the textbook one loses digits as ``1 / sin^2``).
    contact : float
        Closest points of two segments nearer than this (relative to the shapes' size) carry no
        usable direction; the normal comes from the axes instead.
    clean_contact : float
        Below this relative distance the direction between closest points is recomputed from the
        axes' geometry (it has lost more than ~4 digits to cancellation).
    tiny_coordinate : float
        Point coordinates below this fraction of the largest semi-axis count as zero in the
        point-conic solvers (keeps ``1 / delta`` far from overflow; moves the distance by less).
    tiny_segment : float
        Segments shorter than this fraction of the largest semi-axis count as points.
    cell_size : float
        Branch-and-bound cells smaller than this (cube-face units, about radians) are not split:
        below it the bound cannot tell the cell from its centre.
    chord_slack, plane_slack : float
        Slack of the branch-and-bound cap (relative chord) and half-space (absolute sine) tests, so
        that rounding never drops the true minimiser of a cell.
    paper_parallel : float
        Below this ``n.n / (l_p^2 l_q^2)`` the paper's common normal (eqs 2-3) is undefined.
    paper_alpha : float
        Below this ``alpha * min(a, b)^2`` the paper's turning point (eq 8) is undefined.
    """

    rotation: float = 1e-9
    certificate_two: float = 1e-12
    certificate_one: float = 1e-14
    kink: float = 1e-7
    kink_polish: float = 1e-3
    newton_step: float = 1e-9
    oblique_circles: float = 1e-6
    merge_segments: float = 1e-14
    near_parallel: float = 1e-2
    contact: float = 1e-10
    clean_contact: float = 1e-4
    tiny_coordinate: float = 1e-150
    tiny_segment: float = 1e-140
    cell_size: float = 1e-12
    chord_slack: float = 1e-9
    plane_slack: float = 1e-13
    paper_parallel: float = 1e-12
    paper_alpha: float = 1e-12


tol = Tolerance()
