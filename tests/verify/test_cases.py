"""Case families: distance categories, shapes to and from plain tables, family files, placing a pair at
a target distance (checked against the independent oracle), and the seeded, stratified generator."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from oracle import oracle_signed_distance

import reference_impl as ri
from reference_impl.shapes import PAIR_KINDS, SHAPE_KINDS
from scabench.geometry import quaternion_to_matrix, random_shape
from scabench.verify.cases import (
    CATEGORIES,
    FAMILY_DIR,
    categorize,
    generate_cases,
    load_families,
    load_family,
    place_at_distance,
    shape_from_dict,
    shape_to_dict,
)

FAMILY = """\
schema_version = 1
name = "{name}"
pair = ["capsule", "ellipsoid"]
description = "a small family"

[generator]
seed = 5
per_category = 2
categories = {categories}
size_min_m = 0.02
size_max_m = 0.3

[[special]]
name = "apart"
a = {{ kind = "capsule", a = [0.0, 0.0, 0.0], b = [0.0, 0.0, 0.2], radius = 0.05 }}
b = {{ kind = "ellipsoid", center = [0.5, 0.0, 0.0], semi_axes = [0.1, 0.05, 0.02] }}

[[special]]
name = "tilted"
a = {{ kind = "capsule", a = [0.0, 0.0, 0.0], b = [0.1, 0.0, 0.0], radius = 0.02 }}
b = {{ kind = "ellipsoid", center = [0.0, 0.3, 0.0], quaternion = [0.0, 0.0, 0.0, 2.0], semi_axes = [0.1, 0.2, 0.3] }}
found = {{ backend = "x", abs_error = 0.5 }}
"""


def _write(folder: Path, name: str = "tiny", categories=CATEGORIES, text: str | None = None) -> Path:
    path = folder / f"{name}.toml"
    path.write_text(text if text is not None else FAMILY.format(name=name, categories=json.dumps(list(categories))))
    return path


def _exact(case) -> float:
    return float(ri.signed_distance(case.a, case.b).distance)


# ---------------------------------------------------------------------------------------------
# categorize
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("distance, category", [
    (0.0, "touching"), (-0.0, "touching"), (9.9e-13, "touching"), (-9.9e-13, "touching"),
    (1e-12, "near"), (0.01, "near"), (0.05, "near"),
    (float(np.nextafter(0.05, 1.0)), "far"), (0.3, "far"), (1e6, "far"),
    (-1e-12, "shallow"), (-0.005, "shallow"), (float(np.nextafter(-0.01, 0.0)), "shallow"),
    (-0.01, "deep"), (-0.5, "deep"), (-1e6, "deep"),
])
def test_categorize_boundaries(distance, category):
    assert categorize(distance) == category


# ---------------------------------------------------------------------------------------------
# shape_from_dict / shape_to_dict
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", SHAPE_KINDS)
def test_shape_dict_round_trip(kind):
    rng = np.random.default_rng(1)
    for _ in range(10):
        shape = random_shape(kind, rng, 0.01, 0.5).translated(rng.normal(size=3))
        table = shape_to_dict(shape)
        assert table["kind"] == kind
        assert all(isinstance(v, (str, float, list)) for v in table.values())
        assert shape_from_dict(table) == shape
        assert shape_from_dict(json.loads(json.dumps(table))) == shape  # plain JSON keeps every bit


@pytest.mark.parametrize("kind", ["ellipsoid", "elliptical_capsule"])
def test_quaternion_input_is_normalised(kind):
    extra = {"half_length": 0.1} if kind == "elliptical_capsule" else {}
    q = [1.0, 2.0, -0.5, 0.25]
    shape = shape_from_dict({"kind": kind, "center": [0.1, 0.2, 0.3], "quaternion": q, "semi_axes": [0.1, 0.2, 0.3],
                             **extra})
    np.testing.assert_allclose(shape.rotation, quaternion_to_matrix(np.array(q) / np.linalg.norm(q)), atol=1e-15)
    as_rotation = shape_from_dict(shape_to_dict(shape))  # written back as a rotation matrix
    assert as_rotation == shape and "quaternion" not in shape_to_dict(shape)
    identity = shape_from_dict({"kind": kind, "center": [0, 0, 0], "semi_axes": [0.1, 0.2, 0.3], **extra})
    np.testing.assert_array_equal(identity.rotation, np.eye(3))


@pytest.mark.parametrize("table, message", [
    ({"kind": "ellipsoid", "center": [0, 0, 0], "semi_axes": [1, 1, 1], "quaternion": [1, 0, 0, 0],
      "rotation": np.eye(3).tolist()}, "s.toml: b.rotation: give either rotation or quaternion, not both"),
    ({"kind": "ellipsoid", "center": [0, 0, 0], "semi_axes": [1, 1, 1], "quaternion": [0, 0, 0, 0]},
     "s.toml: b.quaternion: must not be zero"),
    ({"kind": "ellipsoid", "center": [0, 0, 0], "semi_axes": [1, 1, 1], "quaternion": [1, 0, 0]},
     "s.toml: b.quaternion: expected 4 entries, got 3"),
    ({"kind": "ellipsoid", "center": [0, 0, 0], "semi_axes": [1, 1, 1], "rotation": [[1, 0, 0], [0, 1, 0]]},
     "s.toml: b.rotation: expected 3 entries, got 2"),
    ({"kind": "ellipsoid", "center": [0, 0, 0], "semi_axes": [1, 1, 1], "rotation": [[1, 0, 0], [0, 1, 0], [0, 0]]},
     "s.toml: b.rotation: expected 3 rows of 3 numbers, got row [0, 0]"),
    ({"kind": "ellipsoid", "center": [0, 0, 0], "semi_axes": [1, 1, 1], "rotation": [[2, 0, 0], [0, 1, 0], [0, 0, 1]]},
     "s.toml: b: "),  # not orthonormal: the shape's own message, prefixed with the file and field
    ({"kind": "capsule", "a": [0, 0, 0], "b": [0, 0, 1], "radius": 0.1, "semi_axes": [1, 1, 1]},
     "s.toml: b.semi_axes: unknown field"),
    ({"kind": "cone", "center": [0, 0, 0]}, "s.toml: b.kind: expected one of sphere, capsule"),
    ({"kind": "sphere", "center": [0, 0, 0]}, "s.toml: b.radius: missing"),
    ({"kind": "sphere", "center": [0, 0, 0], "radius": -0.1}, "s.toml: b: "),
    ({"kind": "sphere", "center": [0, 0, True], "radius": 0.1}, "s.toml: b.center: expected numbers, got True"),
])
def test_bad_shape_tables_name_the_source_and_field(table, message):
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        shape_from_dict(table, "s.toml", "b")


@pytest.mark.parametrize("table", [
    {"kind": "sphere", "center": [0, 0, 0], "radius": 0.1, "quaternion": [0, 1, 0, 0]},
    {"kind": "capsule", "a": [0, 0, 0], "b": [0, 0, 1], "radius": 0.1, "quaternion": [0, 1, 0, 0]},
])
def test_a_quaternion_on_a_shape_without_rotation_is_refused(table):
    with pytest.raises(ValueError, match=r"^s\.toml: b\.quaternion: unknown field"):
        shape_from_dict(table, "s.toml", "b")


# ---------------------------------------------------------------------------------------------
# load_family / load_families
# ---------------------------------------------------------------------------------------------


def test_load_family_reads_every_field(tmp_path):
    family = load_family(_write(tmp_path, categories=["near", "deep"]))
    assert (family.name, family.pair, family.seed, family.per_category) == ("tiny", ("capsule", "ellipsoid"), 5, 2)
    assert family.categories == ("near", "deep")
    assert (family.size_min_m, family.size_max_m) == (0.02, 0.3)
    assert [c.case_id for c in family.special] == ["tiny/special/apart", "tiny/special/tilted"]
    apart, tilted = family.special
    assert apart.category == "special" and apart.pair == family.pair and apart.extra == {}
    assert apart.a == ri.Capsule([0.0, 0.0, 0.0], [0.0, 0.0, 0.2], 0.05)
    assert apart.b == ri.Ellipsoid([0.5, 0.0, 0.0], np.eye(3), [0.1, 0.05, 0.02])
    np.testing.assert_allclose(tilted.b.rotation, np.diag([-1.0, -1.0, 1.0]), atol=1e-15)  # 180 deg about z
    assert tilted.extra == {"backend": "x", "abs_error": 0.5}
    cases = family.cases()
    assert [c.category for c in cases] == ["near", "near", "deep", "deep", "special", "special"]
    assert cases[-2:] == list(family.special)
    assert [c.category for c in family.cases(per_category=0)] == ["special", "special"]


def test_generator_defaults(tmp_path):
    text = FAMILY.format(name="d", categories="[]")
    text = text[:text.index("[generator]")] + text[text.index("[[special]]"):]
    family = load_family(_write(tmp_path, "d", text=text))
    assert (family.seed, family.per_category, family.categories) == (0, 0, CATEGORIES)
    assert (family.size_min_m, family.size_max_m) == (0.01, 0.5)
    assert family.cases() == list(family.special)


def test_content_hash_is_of_the_parsed_content(tmp_path):
    base = load_family(_write(tmp_path, "h")).content_hash
    text = FAMILY.format(name="h", categories=json.dumps(list(CATEGORIES)))
    reformatted = "# a comment\n" + text.replace("seed = 5", "seed   =   5  # seeded").replace("0.3\n", "3e-1\n")
    (tmp_path / "other").mkdir()
    assert load_family(_write(tmp_path / "other", "h", text=reformatted)).content_hash == base
    changed = text.replace("seed = 5", "seed = 6")
    assert load_family(_write(tmp_path / "other", "h", text=changed)).content_hash != base


# The messages test_input_errors.py already checks (duplicate category, non-integer or huge seed,
# dates, boolean version, huge sizes, bad found tables, huge numbers) are not repeated here.
@pytest.mark.parametrize("old, new, message", [
    ("schema_version = 1", "schema_version = 2", "schema_version: unsupported version 2 (this scabench reads 1)"),
    ('pair = ["capsule", "ellipsoid"]', 'pair = ["capsule", "cone"]', "pair[1]: expected one of sphere"),
    ('pair = ["capsule", "ellipsoid"]', 'pair = ["capsule"]', "pair: expected 2 entries, got 1"),
    ('pair = ["capsule", "ellipsoid"]', 'pair = ["ellipsoid", "capsule"]',
     "special[0].a: shapes are capsule-ellipsoid but the family's pair is ellipsoid-capsule"),
    ('name = "tiny"\n', 'name = "tiny"\nauthor = "me"\n', "author: unknown field"),
    ("seed = 5", "seed = 5\nsize = 1", "generator.size: unknown field"),
    ("seed = 5", "seed = -1", "generator.seed: must be >= 0, got -1"),
    ("per_category = 2", "per_category = 100001", "generator.per_category: must be <= 100000"),
    ('categories = ["far"]', 'categories = ["far", "grazing"]', "generator.categories[1]: expected one of far"),
    ("size_max_m = 0.3", "size_max_m = 0.01", "generator.size_max_m: must be >= size_min_m (0.02)"),
    ("size_min_m = 0.02", "size_min_m = 0", "generator.size_min_m: must be > 0"),
    ('name = "tilted"', 'name = "apart"', "special: duplicate name 'apart'"),
    ('name = "tilted"\n', 'name = "tilted"\nnote = "x"\nweight = 1\n', "special[1].weight: unknown field"),
    ('name = "apart"\n', "", "special[0].name: missing"),
])
def test_bad_family_fields_name_the_file_and_field(tmp_path, old, new, message):
    text = FAMILY.format(name="tiny", categories='["far"]')
    assert old in text
    path = _write(tmp_path, text=text.replace(old, new, 1))
    with pytest.raises(ValueError, match="^" + re.escape(f"{path}: {message}")):
        load_family(path)


def test_load_families_refuses_a_name_used_twice(tmp_path):
    first = _write(tmp_path, "one", text=FAMILY.format(name="same", categories="[]"))
    second = _write(tmp_path, "two", text=FAMILY.format(name="same", categories="[]"))
    with pytest.raises(ValueError, match=re.escape(f"{second}: name: 'same' is also used by {first}")):
        load_families([first, second])
    assert [f.name for f in load_families([first])] == ["same"]


# ---------------------------------------------------------------------------------------------
# place_at_distance
# ---------------------------------------------------------------------------------------------

TARGETS = (0.2, 0.01, 0.0, -0.004, -0.03)


def _placed(pair, seed: int):
    """Random pairs of ``pair`` moved to each of :data:`TARGETS` (pairs of thick shapes, deep fits)."""
    rng = np.random.default_rng(seed)
    a = random_shape(pair[0], rng, 0.08, 0.4).translated(rng.normal(size=3) * 0.1)
    b = random_shape(pair[1], rng, 0.08, 0.4)
    return [(a, b, t, place_at_distance(a, b, t, rng.normal(size=3))) for t in TARGETS]


@pytest.mark.parametrize("pair", PAIR_KINDS, ids="-".join)
def test_place_at_distance_reaches_the_target(pair):
    for a, b, target, moved in _placed(pair, 2):
        assert moved is not None
        assert abs(ri.signed_distance(a, moved).distance - target) < 1e-13
        # b is only translated: sizes and rotation kept bit for bit, every point field moved alike
        before, after = b.arrays(), moved.arrays()
        points = [k for k in before if k in ("center", "a", "b")]
        offsets = [after[k][0] - before[k][0] for k in points]
        for name in set(before) - set(points):
            np.testing.assert_array_equal(after[name], before[name])
        np.testing.assert_allclose(offsets, [offsets[0]] * len(offsets), atol=1e-15)


@pytest.mark.parametrize("pair", [("sphere", "ellipsoid"), ("capsule", "elliptical_capsule"),
                                  ("elliptical_capsule", "elliptical_capsule")], ids="-".join)
def test_placed_distances_agree_with_the_oracle(pair):
    placed = _placed(pair, 3)
    A = placed[0][0].as_batch(len(placed))
    moved = [p[3] for p in placed]
    B = type(moved[0])(**{k: np.concatenate([m.arrays()[k] for m in moved]) for k in moved[0].arrays()})
    oracle = oracle_signed_distance(A, B).distance
    np.testing.assert_allclose(oracle, TARGETS, rtol=0, atol=1e-11)


def test_place_at_distance_gives_up_without_iterations():
    a, b = ri.Sphere([0, 0, 0], 0.1), ri.Sphere([0, 0, 0], 0.2)
    assert place_at_distance(a, b, 0.05, [1.0, 0.0, 0.0], iterations=0) is None
    moved = place_at_distance(a, b, 0.05, [0.0, 3.0, 0.0], iterations=2)  # spheres converge in one step
    np.testing.assert_allclose(moved.center, [0.0, 0.35, 0.0], atol=1e-15)


def test_place_at_distance_leaves_its_direction_argument_alone():
    direction = np.array([0.0, 3.0, 0.0])
    place_at_distance(ri.Sphere([0, 0, 0], 0.1), ri.Sphere([0, 0, 0], 0.2), 0.05, direction)
    np.testing.assert_array_equal(direction, [0.0, 3.0, 0.0])


# ---------------------------------------------------------------------------------------------
# generate_cases
# ---------------------------------------------------------------------------------------------


@pytest.fixture
def family(tmp_path):
    return load_family(_write(tmp_path))


def test_generated_cases_are_in_their_categories(family):
    cases = generate_cases(family, 3, 11)
    assert [c.category for c in cases] == [c for c in CATEGORIES for _ in range(3)]
    assert [c.case_id for c in cases] == [f"tiny/{c}/{i:04d}" for c in CATEGORIES for i in range(3)]
    for case in cases:
        assert (case.a.kind, case.b.kind) == case.pair == family.pair and case.family == "tiny"
        d = _exact(case)
        assert categorize(d) == case.category, (case.case_id, d)
        if case.category == "touching":
            assert abs(d) < 1e-13
        for shape in (case.a, case.b):  # sizes from the family's range (half of it: radii)
            sizes = [shape.radius] if shape.kind == "capsule" else list(shape.semi_axes)
            assert all(family.size_min_m / 2 * (1 - 1e-12) <= s <= family.size_max_m / 2 * (1 + 1e-12) for s in sizes)


def test_generation_is_deterministic_per_seed(family):
    first = generate_cases(family, 2, 11)
    assert generate_cases(family, 2, 11) == first
    other = generate_cases(family, 2, 12)
    assert all(x.a != y.a for x, y in zip(first, other, strict=True))
    assert family.cases(per_category=2, seed=11)[:len(first)] == first


def test_a_category_stream_depends_only_on_seed_name_and_category(tmp_path, family):
    (tmp_path / "few").mkdir()
    few = load_family(_write(tmp_path / "few", categories=["deep", "far"]))
    mine = generate_cases(family, 2, 11)
    theirs = generate_cases(few, 2, 11)
    assert [c.category for c in theirs] == ["deep"] * 2 + ["far"] * 2
    by_id = {c.case_id: c for c in mine}
    assert all(c == by_id[c.case_id] for c in theirs)
    assert generate_cases(family, 1, 11)[0] == mine[0]  # the count does not change the first cases
    renamed = load_family(_write(tmp_path, "tiny2"))
    assert generate_cases(renamed, 1, 11)[0].a != mine[0].a


def test_no_cases_asked_for_none_made(family):
    assert generate_cases(family, 0, 1) == []


def test_a_family_too_thin_for_deep_pairs_is_a_clear_error(tmp_path):
    text = FAMILY.format(name="thin", categories='["deep"]').replace("size_min_m = 0.02", "size_min_m = 0.005") \
        .replace("size_max_m = 0.3", "size_max_m = 0.02")
    path = _write(tmp_path, "thin", text=text)
    with pytest.raises(ValueError, match=re.escape(str(path))):
        load_family(path).cases(per_category=1)


# Stream stability: the first generated case of a shipped family, from its own seed. Every committed
# family regenerates its pairs from (seed, name, category) through scabench.geometry.random_shape, so
# changing the generator's draw order (or the placement) changes every committed family's cases, and
# these numbers with them.
FIRST_CASES = {
    "capsule-elliptical_capsule": {
        "category": "far",
        "a": {"kind": "capsule", "a": [-0.10361885248398849, 0.023818405217177097, 0.14914781530529422],
              "b": [-0.003717634805498554, -0.15247203409117882, 0.19797950535137718],
              "radius": 0.031848464673034454},
        "b": {"kind": "elliptical_capsule",
              "center": [-0.1500951535658693, -0.2887755980250387, 0.06628819552966075],
              "rotation": [[0.9444385890404924, -0.25417678450209513, 0.20839844949370315],
                           [0.017839872874686594, -0.5934567527281189, -0.8046681437569229],
                           [0.3282034284815122, 0.7636774481818697, -0.5559489766798831]],
              "semi_axes": [0.1654086708354187, 0.006740959447466741, 0.019975345653574086],
              "half_length": 0.0033267731726734037},
        "distance": 0.11386149893984113,
    },
    "ellipsoid-ellipsoid": {
        "category": "far",
        "a": {"kind": "ellipsoid", "center": [-0.09255115952456462, -0.0011804975983762183, 0.08739136798662048],
              "rotation": [[-0.08250760405776436, 0.7348994113371157, -0.6731384333768264],
                           [-0.6878235373373638, 0.4467850838896542, 0.5720855445634254],
                           [0.7211735413597504, 0.5102018659609897, 0.46861794589255845]],
              "semi_axes": [0.19287696583214253, 0.031610713458209594, 0.012811543341863534]},
        "b": {"kind": "ellipsoid", "center": [-0.21390900232728383, -0.13996257490436725, -0.011610307001013731],
              "rotation": [[0.7135973670859164, 0.5363263294558793, 0.45070263591466997],
                           [0.6485081214745501, -0.26237717944137584, -0.7145596070937247],
                           [-0.26498304487192814, 0.8021921740086794, -0.5350436448455675]],
              "semi_axes": [0.11486883831287419, 0.027838867832288474, 0.010072105099501894]},
        "distance": 0.11312241420453392,
    },
}


@pytest.mark.parametrize("name", sorted(FIRST_CASES))
def test_first_case_of_a_shipped_family_is_stable(name):
    expected = FIRST_CASES[name]
    family = load_family(FAMILY_DIR / f"{name}.toml")
    case = generate_cases(family, 1, family.seed)[0]
    assert case.category == expected["category"] == family.categories[0]
    assert case == family.cases()[0]
    for shape, table in ((case.a, expected["a"]), (case.b, expected["b"])):
        got = shape_to_dict(shape)
        assert got.keys() == table.keys()
        for key, value in table.items():
            if key == "kind":
                assert got[key] == value
            else:  # a different draw order moves every number by centimetres; rounding by far less
                np.testing.assert_allclose(got[key], value, rtol=1e-9, atol=1e-12, err_msg=key)
    assert _exact(case) == pytest.approx(expected["distance"], abs=1e-12)
