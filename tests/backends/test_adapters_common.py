"""What the library adapters have in common: the protocol and the spelling of their level, refused
options, the recorded version, closed-form agreement on sphere and capsule pairs, and that importing
``scabench.backends`` leaves the library unimported. A backend whose library is missing is skipped."""

from __future__ import annotations

import subprocess
import sys

import pytest

from scabench.backends import Backend, BackendUnavailable, get_backend

from ._oracle import assert_convention, sampled_outcomes

SPHERE_SPHERE, SPHERE_CAPSULE, CAPSULE_CAPSULE = ("sphere", "sphere"), ("sphere", "capsule"), ("capsule", "capsule")
SPHERE_AND_CAPSULE_PAIRS = (SPHERE_SPHERE, SPHERE_CAPSULE, CAPSULE_CAPSULE)
#: Analytic sphere and capsule pairs (coal, MuJoCo, pybullet in double precision; Drake's sphere-sphere
#: and sphere-capsule) agree with the closed form to rounding.
ANALYTIC_ATOL = 1e-12
#: Drake's capsule-capsule goes through FCL's GJK/EPA inside Drake (tolerance 1e-6); measured errors
#: reach ~1e-5 m on body sizes.
DRAKE_GJK_ATOL = 1e-4
#: distance3d's GJK stops at ``tolerance = 1e-10`` on the squared distance's progress; measured errors on
#: separated body-sized pairs stay below ~1e-9 m. Its GJK has no depth, so only separated pairs are drawn.
DISTANCE3D_GJK_ATOL = 1e-8
DISTANCE3D_SOLVERS = ("distance3d-gjk", "distance3d-gjk-epa", "distance3d-gjk-mpr")

#: (backend, pair kinds, pairs drawn, tolerance on the distance and on the convention, gap range or None).
CLOSED_FORM_CASES = [
    *[("coal", kinds, 40, ANALYTIC_ATOL, None) for kinds in SPHERE_AND_CAPSULE_PAIRS],
    *[("mujoco", kinds, 25, ANALYTIC_ATOL, None) for kinds in SPHERE_AND_CAPSULE_PAIRS],
    *[("pybullet", kinds, 25, ANALYTIC_ATOL, None) for kinds in SPHERE_AND_CAPSULE_PAIRS],
    ("drake", SPHERE_SPHERE, 15, ANALYTIC_ATOL, None),
    ("drake", SPHERE_CAPSULE, 15, ANALYTIC_ATOL, None),
    ("drake", CAPSULE_CAPSULE, 15, DRAKE_GJK_ATOL, None),
    *[(name, kinds, 8, DISTANCE3D_GJK_ATOL, (0.01, 0.1)) for name in DISTANCE3D_SOLVERS
      for kinds in SPHERE_AND_CAPSULE_PAIRS],
]


def backend_or_skip(name: str, **options):
    """The backend ``name``, or a skip when its library is not installed."""
    try:
        return get_backend(name, **options)
    except BackendUnavailable as exc:
        pytest.skip(exc.reason)


@pytest.mark.parametrize(("name", "kinds", "samples", "atol", "gap_range"), CLOSED_FORM_CASES,
                         ids=[f"{c[0]}-{c[1][0]}-{c[1][1]}" for c in CLOSED_FORM_CASES])
def test_sphere_and_capsule_pairs_match_the_closed_form(name, kinds, samples, atol, gap_range, rng):
    backend = backend_or_skip(name)
    pair_options = {} if gap_range is None else {"gap_range": gap_range}
    for A, B, exact, res in sampled_outcomes(backend, kinds, rng, samples, **pair_options):
        assert res.distance == pytest.approx(exact, abs=atol)
        assert_convention(res, A, B, atol=atol, surface_atol=atol)


@pytest.mark.parametrize("name", ("drake", "drake-hull", "drake-hull@fine", "pybullet", "pybullet-hull",
                                  "pybullet-hull@coarse", *DISTANCE3D_SOLVERS, "distance3d-hull"))
def test_the_backend_satisfies_the_protocol_and_spells_its_level(name):
    backend = backend_or_skip(name)
    assert isinstance(backend, Backend) and backend.version and isinstance(backend.info, dict)
    assert backend.supports("capsule", "capsule") and backend.supports("sphere", "capsule")
    assert backend.name == (name if "@" in name or "hull" not in name else f"{name}@medium")


@pytest.mark.parametrize(("name", "option"), [("drake", {"tolerance": 1e-9}), ("pybullet", {"margin": 0.0}),
                                              ("distance3d-gjk", {"tolerance": 1e-6}), ("mujoco", {"margin": 0.1}),
                                              ("coal", {"tolerance": 1e-6})])
def test_unknown_options_are_rejected(name, option):
    backend_or_skip(name)
    with pytest.raises(ValueError, match="unknown option"):
        get_backend(name, **option)


@pytest.mark.parametrize(("name", "prefix"), [("drake-hull@coarse", "drake 1."), ("pybullet-hull@fine", "pybullet 3."),
                                              ("distance3d-gjk-mpr", "distance3d 0.")])
def test_the_version_names_the_library(name, prefix):
    assert backend_or_skip(name).version.startswith(prefix)


@pytest.mark.parametrize("library", ("pydrake", "pybullet", "distance3d"))
def test_importing_the_backends_package_does_not_import_the_library(library):
    pytest.importorskip(library)
    code = f"import sys, scabench.backends; print({library!r} in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
