"""A deliberately naive signed-distance backend, and how the harness exposes its errors.

This is the kind of shortcut a humanoid controller often ships with: every capsule becomes a
chain of spheres along its axis and every ellipsoidal body its bounding sphere, and the distance
is the smallest sphere-sphere distance. It is cheap, symmetric and 1-Lipschitz, but

- between sphere chains the gap is **over-estimated** (the valleys between neighbouring spheres are
  missing) and penetration under-estimated: near-contact pairs get the wrong sign;
- bounding spheres **under-estimate** the gap of elongated bodies by up to their longest semi-axis
  (plus the half-length), so separated ellipsoids and elliptical capsules "collide";
- the witness points lie on the approximating spheres, not on the true surfaces.

Validate it like any third-party implementation (from the repository root)::

    scabench accuracy --backends examples.naive_backend:make_backend --quick
    scabench properties --backend examples.naive_backend:make_backend --budget 50

or from Python::

    from scabench.verify.accuracy import accuracy_unit, summarize
    from scabench.verify.properties import run_properties

    rows = accuracy_unit("cases/families/capsule-ellipsoid.toml", "examples.naive_backend:make_backend", 3)
    print(summarize(rows)[["category", "max_abs_error", "sign_disagreements"]])
    print(run_properties("examples.naive_backend:make_backend", budget=25, seed=0,
                         pairs=[("capsule", "ellipsoid")])[["property", "status", "max_violation"]])

The accuracy table shows centimetre errors and sign disagreements; the property table shows
``witness`` failing at once and ``sign`` failing on a pair within centimetres of contact (the sign
property draws half its pairs there), while ``symmetry``, ``rigid_motion``, ``lipschitz`` and
``zero_length_capsule`` pass - a backend can be internally consistent and still wrong, which is why
the suite checks both. ``tests/test_user_backend.py`` asserts exactly that, and that the saved
counterexamples replay in the accuracy suite.

The protocol (see :class:`scabench.backends.Backend`): an object with ``name``, ``version``,
``supports(kind_a, kind_b)`` and ``distance(A, B)`` returning a
:class:`reference_impl.DistanceResult` (or :class:`scabench.backends.Unsupported` /
:class:`scabench.backends.NoSignedDistance`, never a made-up number). ``make_backend`` is the
factory named in ``examples.naive_backend:make_backend``; keyword options given to
``get_backend`` are passed to it.
"""

from __future__ import annotations

import numpy as np

from reference_impl import DistanceResult

__all__ = ["NaiveSphereBackend", "make_backend", "DEFAULT_SPHERES_PER_CAPSULE"]

#: Spheres per capsule chain (end points included).
DEFAULT_SPHERES_PER_CAPSULE = 3
#: Below this centre distance (metres) two spheres are concentric and the normal is arbitrary.
CONCENTRIC_M = 1e-15
_ARBITRARY_NORMAL = np.array([1.0, 0.0, 0.0])


def _spheres(shape, per_capsule: int) -> tuple[np.ndarray, np.ndarray]:
    """The approximating spheres of a shape: centres, shape (K, 3), and radii, shape (K,)."""
    if shape.kind == "sphere":
        return np.asarray(shape.center, float).reshape(1, 3), np.array([float(shape.radius)])
    if shape.kind == "capsule":
        t = np.linspace(0.0, 1.0, per_capsule)[:, None]
        a, b = np.asarray(shape.a, float), np.asarray(shape.b, float)
        return a + t * (b - a), np.full(per_capsule, float(shape.radius))
    reach = float(np.max(shape.semi_axes))
    if shape.kind == "elliptical_capsule":
        reach += float(shape.half_length)
    return np.asarray(shape.center, float).reshape(1, 3), np.array([reach])


class NaiveSphereBackend:
    """Sphere-chain capsules, bounding-sphere ellipsoids; the distance of the closest sphere pair.

    Parameters
    ----------
    spheres_per_capsule : int
        Spheres in each capsule's chain (>= 2: both end points are always covered).
    """

    def __init__(self, spheres_per_capsule: int = DEFAULT_SPHERES_PER_CAPSULE):
        if isinstance(spheres_per_capsule, bool) or not isinstance(spheres_per_capsule, int) \
                or spheres_per_capsule < 2:
            raise ValueError(f"spheres_per_capsule: expected an integer >= 2, got {spheres_per_capsule!r}")
        self.spheres_per_capsule = spheres_per_capsule
        self.name = "naive-spheres"
        self.version = f"examples.naive_backend (spheres_per_capsule={spheres_per_capsule})"

    @property
    def info(self) -> dict:
        return {"method": "sphere chains / bounding spheres", "spheres_per_capsule": self.spheres_per_capsule}

    def supports(self, kind_a: str, kind_b: str) -> bool:
        """Every pair of the four primitives."""
        return True

    def distance(self, A, B) -> DistanceResult:
        """Signed distance of the closest pair of approximating spheres.

        Parameters
        ----------
        A, B : reference_impl.Shape
            Single shapes.

        Returns
        -------
        DistanceResult
            ``distance``, witness points on the two chosen spheres, unit normal from A to B.
        """
        ca, ra = _spheres(A, self.spheres_per_capsule)
        cb, rb = _spheres(B, self.spheres_per_capsule)
        gaps = np.linalg.norm(ca[:, None, :] - cb[None, :, :], axis=-1) - ra[:, None] - rb[None, :]
        i, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
        offset = cb[j] - ca[i]
        length = float(np.linalg.norm(offset))
        normal = offset / length if length > CONCENTRIC_M else _ARBITRARY_NORMAL.copy()
        return DistanceResult(float(gaps[i, j]), ca[i] + ra[i] * normal, cb[j] - rb[j] * normal, normal)


def make_backend(**options) -> NaiveSphereBackend:
    """The factory ``get_backend("examples.naive_backend:make_backend", **options)`` calls."""
    return NaiveSphereBackend(**options)
