"""scabench.verify.strategies: body-sized shapes, and searches whose examples do not depend on the
source code the process has imported."""

import importlib
import sys

import numpy as np
from hypothesis import Phase, given, settings
from hypothesis import seed as hypothesis_seed

import reference_impl as ri
from scabench.verify.strategies import SIZE_MAX, SIZE_MIN, pairs, source_independent_draws


def _examples(n=60, seed=3):
    seen = []

    @settings(database=None, max_examples=n, phases=[Phase.generate], deadline=None)
    @hypothesis_seed(seed)
    @given(pairs("sphere", "capsule"))
    def search(ab):
        seen.append(repr(ab))

    search()
    return seen


def _import_module_of_constants(folder, name, offset):
    """A module outside site-packages full of numbers in the strategies' range (its own: ``offset``), imported."""
    values = ", ".join(repr(float(v)) for v in np.linspace(SIZE_MIN / 2, SIZE_MAX / 2, 400)[1:-1] + offset)
    (folder / f"{name}.py").write_text(f"NUMBERS = ({values})\n")
    sys.path.insert(0, str(folder))
    try:
        importlib.import_module(name)
    finally:
        sys.path.remove(str(folder))


def test_pairs_are_body_sized_shapes():
    @settings(database=None, max_examples=30, deadline=None)
    @given(pairs("capsule", "elliptical_capsule"))
    def check(ab):
        a, b = ab
        assert isinstance(a, ri.Capsule) and isinstance(b, ri.EllipticalCapsule)
        assert SIZE_MIN / 2 <= float(a.radius) <= SIZE_MAX / 2
        assert np.all((SIZE_MIN / 2 <= b.semi_axes) & (b.semi_axes <= SIZE_MAX / 2))
        np.testing.assert_allclose(b.rotation @ b.rotation.T, np.eye(3), atol=1e-12)

    check()


def test_a_seeded_search_ignores_the_constants_of_imported_code(tmp_path):
    with source_independent_draws():
        before = _examples()
    _import_module_of_constants(tmp_path, "numbers_of_some_user_code", 1e-7)
    with source_independent_draws():
        after = _examples()
    assert after == before


def test_without_the_guard_imported_constants_steer_the_search(tmp_path):
    """The control: hypothesis does draw from the source of imported modules (the guard is needed)."""
    before = _examples()
    _import_module_of_constants(tmp_path, "more_numbers_of_some_user_code", 3e-7)
    assert _examples() != before
