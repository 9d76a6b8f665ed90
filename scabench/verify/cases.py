"""Pair-case families: human-readable TOML files under ``cases/families/`` and ``cases/found/``.

A family file names one pair type (``schema_version``, ``name``, ``pair``) and holds a seeded
generator stratified by distance category (``[generator]``: ``seed``, ``per_category``,
``categories``, ``size_min_m``, ``size_max_m``) and explicit special configurations
(``[[special]]``: ``name``, shapes ``a`` and ``b`` with the constructor fields of
:mod:`reference_impl.shapes`, a rotation as ``rotation`` or ``quaternion`` [w, x, y, z]).
Categories: far (> 5 cm), near (0 to 5 cm), touching (|d| < 1e-12), shallow (penetration < 1 cm),
deep (penetration >= 1 cm). Generated pairs are placed at a drawn target distance with the exact
reference and kept only if they land in their category.

Loading validates everything and raises ``ValueError("<file>: <field>: ...")``. Every loaded set
has a content hash of its canonical parsed content (not of raw bytes), recorded in outputs.
Details and an example file: docs/verification.md#case-families
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import reference_impl as ri
from reference_impl.shapes import SHAPE_KINDS
from scabench import resources
from scabench._toml import Fields, content_hash, read_toml
from scabench.geometry import quaternion_to_matrix, random_shape

__all__ = [
    "SCHEMA_VERSION",
    "CATEGORIES",
    "Case",
    "CaseFamily",
    "load_family",
    "load_families",
    "default_family_paths",
    "categorize",
    "shape_to_dict",
    "shape_from_dict",
    "generate_cases",
]

SCHEMA_VERSION = 1
CATEGORIES = ("far", "near", "touching", "shallow", "deep")
#: Bounds of the generator's fields: seeds are 63-bit, sizes body-like (metres).
MAX_SEED = 2**63 - 1
MAX_PER_CATEGORY = 100_000
MAX_SIZE_M = 10.0
REPO_ROOT = Path(__file__).resolve().parents[2]
#: The shipped families and regression cases (read only; new counterexamples go to resources.found_dir()).
FAMILY_DIR = resources.families_dir()
FOUND_DIR = resources.shipped_found_dir()

_TOUCH = 1e-12
_SHAPE_FIELDS = {
    "sphere": ("center", "radius"),
    "capsule": ("a", "b", "radius"),
    "ellipsoid": ("center", "rotation", "semi_axes"),
    "elliptical_capsule": ("center", "rotation", "semi_axes", "half_length"),
}
_CLASSES = {
    "sphere": ri.Sphere,
    "capsule": ri.Capsule,
    "ellipsoid": ri.Ellipsoid,
    "elliptical_capsule": ri.EllipticalCapsule,
}


def categorize(distance: float) -> str:
    """The distance category of an exact signed distance in metres."""
    if abs(distance) < _TOUCH:
        return "touching"
    if distance > 0.05:
        return "far"
    if distance > 0:
        return "near"
    if distance > -0.01:
        return "shallow"
    return "deep"


@dataclass(frozen=True)
class Case:
    """One pair to evaluate.

    Attributes
    ----------
    case_id : str
        ``<family>/<category or special>/<index or name>``, unique within a run.
    family : str
    pair : tuple of str
        (kind_a, kind_b).
    category : str
        Intended distance category (generated) or ``"special"``.
    a, b : reference_impl.Shape
    extra : dict
        Free-form provenance (e.g. what the hunter recorded).
    """

    case_id: str
    family: str
    pair: tuple[str, str]
    category: str
    a: ri.Shape
    b: ri.Shape
    extra: dict = field(default_factory=dict, compare=False)


@dataclass(frozen=True)
class CaseFamily:
    """A parsed family file."""

    name: str
    pair: tuple[str, str]
    path: Path
    content_hash: str
    seed: int
    per_category: int
    categories: tuple[str, ...]
    size_min_m: float
    size_max_m: float
    special: tuple[Case, ...]

    def cases(self, per_category: int | None = None, seed: int | None = None) -> list[Case]:
        """Generated cases (``per_category`` each, default from the file) followed by the specials."""
        n = self.per_category if per_category is None else per_category
        return generate_cases(self, n, self.seed if seed is None else seed) + list(self.special)


# ------------------------------------------------------------------------------------------
# Shapes <-> plain dicts
# ------------------------------------------------------------------------------------------


def _rotation_from(fields: Fields) -> np.ndarray:
    if fields.has("rotation") and fields.has("quaternion"):
        raise fields.error("rotation", "give either rotation or quaternion, not both")
    if fields.has("quaternion"):
        q = np.asarray([_number(fields, "quaternion", v) for v in fields.list("quaternion", length=4)], float)
        norm = np.linalg.norm(q)
        if norm < 1e-12:
            raise fields.error("quaternion", "must not be zero")
        return quaternion_to_matrix(q / norm)
    if fields.has("rotation"):
        rows = fields.list("rotation", length=3)
        return np.asarray([[_number(fields, "rotation", v) for v in _row(fields, row)] for row in rows], float)
    return np.eye(3)


def _row(fields: Fields, row) -> list:
    if not isinstance(row, list) or len(row) != 3:
        raise fields.error("rotation", f"expected 3 rows of 3 numbers, got row {row!r}")
    return row


def _number(fields: Fields, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or abs(value) > 1e300:
        text = repr(value)
        raise fields.error(key, f"expected numbers, got {text if len(text) <= 40 else text[:20] + '...'}")
    return float(value)


def shape_from_dict(table: dict, source: str = "<dict>", prefix: str = "") -> ri.Shape:
    """Build a shape from its TOML/JSON table; errors name ``source`` and the field."""
    fields = Fields(table, source, prefix)
    kind = fields.str("kind", choices=SHAPE_KINDS)
    allowed = set(_SHAPE_FIELDS[kind]) | {"kind"} | ({"quaternion"} if "rotation" in _SHAPE_FIELDS[kind] else set())
    fields.unknown(allowed)
    kwargs = {}
    for name in _SHAPE_FIELDS[kind]:
        if name == "rotation":
            kwargs[name] = _rotation_from(fields)
        elif name in ("radius", "half_length"):
            kwargs[name] = fields.number(name)
        else:
            kwargs[name] = [_number(fields, name, v) for v in fields.list(name, length=3)]
    try:
        return _CLASSES[kind](**kwargs)
    except ValueError as exc:
        raise ValueError(f"{source}: {prefix or '<shape>'}: {exc}") from None


def shape_to_dict(shape: ri.Shape) -> dict:
    """Plain-dict form of a single shape (lists of floats), inverse of :func:`shape_from_dict`."""
    out = {"kind": shape.kind}
    for name in _SHAPE_FIELDS[shape.kind]:
        value = getattr(shape, name)
        out[name] = np.asarray(value, float).tolist() if np.ndim(value) else float(value)
    return out


# ------------------------------------------------------------------------------------------
# Family files
# ------------------------------------------------------------------------------------------


def load_family(path: str | Path) -> CaseFamily:
    """Parse and validate one family file (``cases/families/*.toml`` or ``cases/found/*.toml``)."""
    path = Path(path)
    source = str(path)
    content = read_toml(path)
    top = Fields(content, source)
    top.unknown({"schema_version", "name", "pair", "description", "generator", "special"})
    version = top.raw("schema_version")
    if isinstance(version, bool) or version != SCHEMA_VERSION:
        raise top.error("schema_version", f"unsupported version {version!r} (this scabench reads {SCHEMA_VERSION})")
    name = top.str("name")
    pair_list = top.list("pair", length=2)
    for i, kind in enumerate(pair_list):
        if kind not in SHAPE_KINDS:
            raise ValueError(f"{source}: pair[{i}]: expected one of {', '.join(SHAPE_KINDS)}, got {kind!r}")
    pair = (pair_list[0], pair_list[1])
    gen = top.table_("generator", default={})
    gen.unknown({"seed", "per_category", "categories", "size_min_m", "size_max_m"})
    seed = gen.integer("seed", default=0, minimum=0, maximum=MAX_SEED)
    per_category = gen.integer("per_category", default=0, minimum=0, maximum=MAX_PER_CATEGORY)
    categories = tuple(gen.list("categories", default=list(CATEGORIES)))
    for i, cat in enumerate(categories):
        if cat not in CATEGORIES:
            raise ValueError(f"{source}: generator.categories[{i}]: expected one of {', '.join(CATEGORIES)}, got {cat!r}")
        if cat in categories[:i]:
            raise ValueError(f"{source}: generator.categories[{i}]: {cat!r} is listed twice")
    size_min = gen.number("size_min_m", default=0.01, positive=True, maximum=MAX_SIZE_M)
    size_max = gen.number("size_max_m", default=0.5, positive=True, maximum=MAX_SIZE_M)
    if size_max < size_min:
        raise gen.error("size_max_m", f"must be >= size_min_m ({size_min})")
    specials = []
    for i, item in enumerate(top.tables("special") if top.has("special") else []):
        item.unknown({"name", "a", "b", "note", "found"})
        label = item.str("name")
        a = shape_from_dict(item.raw("a"), source, f"special[{i}].a")
        b = shape_from_dict(item.raw("b"), source, f"special[{i}].b")
        if (a.kind, b.kind) != pair:
            raise item.error("a", f"shapes are {a.kind}-{b.kind} but the family's pair is {pair[0]}-{pair[1]}")
        extra = dict(item.table_("found", default={}).table)
        specials.append(Case(f"{name}/special/{label}", name, pair, "special", a, b, extra))
    ids = [c.case_id for c in specials]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise ValueError(f"{source}: special: duplicate name {dup.rsplit('/', 1)[-1]!r}")
    return CaseFamily(name, pair, path, content_hash(content), seed, per_category, categories, size_min,
                      size_max, tuple(specials))


def default_family_paths(include_found: bool = True) -> list[Path]:
    """The embedded families (``cases/families``) and the regression cases.

    The regression cases are the shipped ``cases/found`` (if any) and those the hunter and the property
    runner saved in the user's :func:`scabench.resources.found_dir`; see
    :func:`scabench.resources.default_family_dirs`. A saved file extends the shipped one of the same name
    (:func:`scabench.found.save_found_case` starts from it), so it replaces it here.
    """
    dirs = resources.default_family_dirs(include_found)
    paths = sorted(dirs[0].glob("*.toml"))
    found: dict[str, Path] = {}
    for d in dirs[1:]:
        found.update({p.name: p for p in sorted(d.glob("*.toml"))})
    return paths + list(found.values())


def load_families(paths=None) -> list[CaseFamily]:
    """Load several family files (default: :func:`default_family_paths`); names must be unique."""
    families = [load_family(p) for p in (paths or default_family_paths())]
    seen = {}
    for fam in families:
        if fam.name in seen:
            raise ValueError(f"{fam.path}: name: {fam.name!r} is also used by {seen[fam.name]}")
        seen[fam.name] = fam.path
    return families


# ------------------------------------------------------------------------------------------
# Seeded, stratified generation
# ------------------------------------------------------------------------------------------


def _extent(shape: ri.Shape) -> float:
    """Smallest half-thickness of a shape (bounds how deep a penetration can be)."""
    if shape.kind in ("sphere", "capsule"):
        return float(shape.radius)
    return float(np.min(shape.semi_axes))


def _target(category: str, rng, a: ri.Shape, b: ri.Shape) -> float:
    if category == "far":
        return float(rng.uniform(0.05, 0.5))
    if category == "near":
        return float(rng.uniform(1e-6, 0.05))
    if category == "touching":
        return 0.0
    if category == "shallow":
        return -float(rng.uniform(1e-6, min(0.01, 0.9 * min(_extent(a), _extent(b)))))
    depth_max = 0.9 * min(_extent(a), _extent(b))
    if depth_max <= 0.01:
        return -0.9 * min(_extent(a), _extent(b))  # too thin for >= 1 cm: as deep as the shapes allow
    return -float(rng.uniform(0.01, depth_max))


def place_at_distance(a: ri.Shape, b: ri.Shape, target: float, direction, iterations: int = 30) -> ri.Shape | None:
    """Translate ``b`` along ``direction`` then along the normal until ``sd(a, b) == target``.

    Returns the moved shape, or None if the iteration did not converge to 1e-13 m.
    """
    direction = np.asarray(direction, float)
    direction = direction / np.linalg.norm(direction)  # a new array: the caller's is left alone
    b = b.translated(-np.asarray(_center(b)) + np.asarray(_center(a)) + direction)
    for _ in range(iterations):
        res = ri.signed_distance(a, b)
        err = target - res.distance
        if abs(err) < 1e-13:
            return b
        b = b.translated(err * res.normal)
    return None


def _center(shape: ri.Shape):
    return 0.5 * (shape.a + shape.b) if shape.kind == "capsule" else shape.center


def generate_cases(family: CaseFamily, per_category: int, seed: int) -> list[Case]:
    """``per_category`` seeded pairs for each of the family's categories.

    The sequence depends only on (seed, family name, category), so adding a category or changing
    another family's count never changes these cases.
    """
    cases = []
    for category in family.categories:
        key = [seed, CATEGORIES.index(category)] + [ord(ch) for ch in family.name]
        rng = np.random.default_rng(key)
        made = 0
        attempts = 0
        while made < per_category:
            attempts += 1
            if attempts > 20 * per_category + 20:
                raise ValueError(f"{family.path}: categories: could not place {category} "
                                 f"{family.pair[0]}-{family.pair[1]} pairs with sizes {family.size_min_m:g} to "
                                 f"{family.size_max_m:g} m in {attempts - 1} attempts; widen size_min_m / "
                                 "size_max_m or drop the category")
            a = random_shape(family.pair[0], rng, family.size_min_m, family.size_max_m)
            b = random_shape(family.pair[1], rng, family.size_min_m, family.size_max_m)
            a = a.translated(rng.normal(size=3) * 0.1)
            target = _target(category, rng, a, b)
            moved = place_at_distance(a, b, target, rng.normal(size=3))
            if moved is None or categorize(ri.signed_distance(a, moved).distance) != category:
                continue
            cases.append(Case(f"{family.name}/{category}/{made:04d}", family.name, family.pair, category, a, moved))
            made += 1
    return cases
