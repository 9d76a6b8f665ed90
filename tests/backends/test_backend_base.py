"""The backend protocol, the marker results, the registry and user backends."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

import reference_impl as ri
from scabench.backends import (
    BUILTIN_BACKENDS,
    Backend,
    BackendUnavailable,
    BatchResult,
    NoSignedDistance,
    Unsupported,
    available_backends,
    distance_batch,
    get_backend,
)
from scabench.backends.base import finish_result

from ._oracle import closed_form

S1 = ri.Sphere([0.0, 0.0, 0.0], 0.1)
S2 = ri.Sphere([0.5, 0.0, 0.0], 0.1)


def test_importing_the_package_imports_no_collision_library():
    code = "import sys, scabench.backends; print(any(m in sys.modules for m in ('fcl', 'coal', 'mujoco')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_available_backends_lists_every_builtin_with_a_version():
    status = available_backends()
    bases = {name.partition("@")[0] for name in status}
    assert bases == set(BUILTIN_BACKENDS)
    for name, st in status.items():
        if st.available:
            assert st.reason is None and st.version, name
        else:
            assert st.reason and st.version is None, name
    assert status["coal"].version.startswith("coal ")
    assert status["fcl"].version.startswith("python-fcl ")
    assert len([n for n in available_backends(levels=True) if n.startswith("coal-hull@")]) >= 3


def test_a_missing_library_is_reported_unavailable_with_the_reason(monkeypatch):
    # Simulate "mujoco not installed": a None entry in sys.modules makes `import mujoco` fail.
    monkeypatch.setitem(sys.modules, "mujoco", None)
    monkeypatch.delitem(sys.modules, "scabench.backends.mujoco_backend", raising=False)
    status = available_backends()
    assert not status["mujoco"].available
    assert "mujoco" in status["mujoco"].reason and "scabench[mujoco]" in status["mujoco"].reason
    with pytest.raises(BackendUnavailable, match="mujoco"):
        get_backend("mujoco")
    assert status["coal"].available  # the others are unaffected


@pytest.mark.parametrize("name", ["reference", "paper", "fcl", "fcl-unsigned", "fcl-mesh", "fcl-hull@coarse",
                                  "coal", "coal-mesh@fine", "coal-hull", "mujoco", "mujoco-hull@coarse"])
def test_every_builtin_satisfies_the_protocol(name):
    try:
        backend = get_backend(name)
    except BackendUnavailable as exc:
        pytest.skip(str(exc))
    assert isinstance(backend, Backend)
    assert isinstance(backend.version, str) and backend.version
    assert backend.info is None or isinstance(backend.info, dict)
    assert backend.supports("capsule", "capsule")
    if "@" in name:
        assert backend.name == name
    elif name.partition("-")[2] in ("mesh", "hull"):
        assert backend.name == f"{name}@medium"  # the default level is always spelled out
    else:
        assert backend.name == name


@pytest.mark.parametrize(("name", "options", "match"), [
    ("bullet", {}, "unknown backend"),
    ("coal@fine", {}, "takes no @level"),
    ("coal-hull@ultra", {}, "level"),
    ("coal-hull@fine", {"level": "coarse"}, "level"),
    ("coal", {"epa_tol": 1e-6}, "unknown option"),
    ("coal", {"epa_tolerance": -1.0}, "epa_tolerance"),
])
def test_registry_rejects_bad_names_levels_and_options(name, options, match):
    with pytest.raises(ValueError, match=match):
        get_backend(name, **options)


def test_distance_rejects_bad_input():
    backend = get_backend("coal")
    with pytest.raises(ValueError, match="A: expected a reference_impl shape"):
        backend.distance("sphere", S2)
    batch = ri.Sphere(np.zeros((2, 3)), [0.1, 0.2])
    with pytest.raises(ValueError, match="distance_batch"):
        backend.distance(batch, S2)
    with pytest.raises(ValueError, match="kind"):
        backend.supports("box", "sphere")
    with pytest.raises(ValueError, match="mismatched batch sizes"):
        distance_batch(backend, batch, ri.Sphere(np.zeros((3, 3)), [0.1, 0.2, 0.3]))


def test_markers_validate_their_code():
    with pytest.raises(ValueError, match="code"):
        NoSignedDistance("x", "zero")
    assert Unsupported("why").reason == "why"


def test_batch_fallback_loops_and_keeps_markers_explicit():
    backend = get_backend("coal")
    rng = np.random.default_rng(1)
    a = rng.normal(size=(5, 3)) * 0.2
    A = ri.Capsule(a, a + [0, 0, 0.2], np.full(5, 0.04))
    B = ri.Sphere(rng.normal(size=(5, 3)) * 0.2, np.full(5, 0.05))
    out = distance_batch(backend, A, B)
    assert isinstance(out, BatchResult) and len(out) == 5 and out.ok.all()
    for i in range(5):
        assert out.outcome(i).distance == backend.distance(A[i], B[i]).distance
        assert out.distance[i] == pytest.approx(closed_form(A[i], B[i]), abs=1e-12)
    # an unsupported pair: every entry carries its marker and NaN numbers, never 0
    EC = ri.EllipticalCapsule(np.zeros((5, 3)), np.repeat(np.eye(3)[None], 5, 0), np.full((5, 3), 0.1), np.zeros(5))
    out = distance_batch(backend, A, EC)
    assert (out.status == "unsupported").all() and np.isnan(out.distance).all()
    assert isinstance(out.outcome(0), Unsupported)
    # a single shape broadcasts against a batch
    assert len(distance_batch(backend, S1, B)) == 5


def test_finish_result_flags_absurd_numbers_and_derives_the_normal():
    # -DBL_MAX (EPA failure), NaN, witness points far off the shapes
    out = finish_result(S1, S2, -1.7976931348623157e308, [0.1, 0, 0], [0.4, 0, 0])
    assert isinstance(out, NoSignedDistance) and out.code == "solver_failure"
    assert finish_result(S1, S2, float("nan"), [0.1, 0, 0], [0.4, 0, 0]).code == "solver_failure"
    out = finish_result(S1, S2, 0.3, [6.9e307, 0, 0], [0.4, 0, 0])
    assert isinstance(out, NoSignedDistance) and out.code == "invalid_output"
    # normal from the witness points, sign-corrected for penetration
    res = finish_result(S1, S2, 0.3, [0.1, 0, 0], [0.4, 0, 0])
    assert np.allclose(res.normal, [1, 0, 0])
    T = ri.Sphere([0.15, 0.0, 0.0], 0.1)
    res = finish_result(S1, T, -0.05, [0.1, 0, 0], [0.05, 0, 0])
    assert np.allclose(res.normal, [1, 0, 0])
    # touching: the witness points coincide; the normal comes from A's exact surface
    U = ri.Sphere([0.2, 0.0, 0.0], 0.1)
    res = finish_result(S1, U, 0.0, [0.1, 0, 0], [0.1, 0, 0])
    assert np.allclose(res.normal, [1, 0, 0])


USER_MODULE = textwrap.dedent('''
    import numpy as np
    from reference_impl import DistanceResult

    class Naive:
        """Centre distance minus the radii: right for spheres only."""
        name = "naive"
        version = "0.0"
        info = None
        def supports(self, kind_a, kind_b):
            return kind_a == kind_b == "sphere"
        def distance(self, A, B):
            u = B.center - A.center
            n = u / np.linalg.norm(u)
            d = np.linalg.norm(u) - A.radius - B.radius
            return DistanceResult(d, A.center + A.radius * n, B.center - B.radius * n, n)

    class Bare(Naive):
        def distance(self, A, B):
            return 0.0

    class Nan(Naive):
        def distance(self, A, B):
            return DistanceResult(float("nan"), A.center, B.center, np.array([1.0, 0, 0]))

    def make(kind="naive"):
        return {"naive": Naive, "bare": Bare, "nan": Nan}[kind]()

    not_callable = 3
''')


def test_user_backend_loads_from_module_factory(tmp_path, monkeypatch):
    (tmp_path / "my_sd_backend.py").write_text(USER_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    backend = get_backend("my_sd_backend:make")
    assert isinstance(backend, Backend) and backend.name == "naive"
    res = backend.distance(S1, S2)
    assert res.distance == pytest.approx(0.3)
    assert isinstance(backend.distance(S1, ri.Capsule([0, 0, 0], [1, 0, 0], 0.1)), Unsupported)
    assert len(distance_batch(backend, S1, ri.Sphere(np.ones((3, 3)), [0.1] * 3))) == 3
    with pytest.raises(TypeError, match="returned float"):
        get_backend("my_sd_backend:make", kind="bare").distance(S1, S2)
    with pytest.raises(ValueError, match="non-finite"):
        get_backend("my_sd_backend:make", kind="nan").distance(S1, S2)
    with pytest.raises(ValueError, match="not callable"):
        get_backend("my_sd_backend:not_callable")
    with pytest.raises(ValueError, match="no attribute"):
        get_backend("my_sd_backend:nothing")
    with pytest.raises(BackendUnavailable, match="cannot import"):
        get_backend("no_such_module_xyz:make")
