"""The humanoid model file (``cases/humanoid.toml``): loading, validation and the model object.

The file describes a kinematic tree of revolute and fixed joints, named landmarks on its bodies,
collision volumes (the four primitives of :mod:`reference_impl`) attached to bodies, and the rules
that select the collision pairs. Every number is a named parameter marked ``given`` (the paper) or
``assumption`` (with a rationale); geometry refers to parameters by name in small arithmetic
expressions. :func:`load_humanoid` validates all of it and raises ``ValueError("<file>: <field>:
...")`` on the first problem.
"""

from __future__ import annotations

import ast
import functools
import math
import operator
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from scabench import resources
from scabench._toml import Fields, content_hash, read_toml
from scabench.geometry import frame_from_axis

__all__ = ["Parameter", "Joint", "Volume", "Humanoid", "load_humanoid", "DEFAULT_MODEL", "VOLUME_KINDS"]

DEFAULT_MODEL = resources.humanoid_model()

#: Volume kinds, named as :data:`reference_impl.PAIR_KINDS` names them.
VOLUME_KINDS = ("sphere", "capsule", "ellipsoid", "elliptical_capsule")

_SEGMENTS = ("arm_left", "arm_right", "torso", "head_neck", "leg_left", "leg_right")
_ROOT = "pelvis"


@dataclass(frozen=True)
class Parameter:
    """A named number of the model file with its provenance (exactly one of given/assumption)."""

    name: str
    value: float
    given: str | None
    assumption: str | None


@dataclass(frozen=True, eq=False)
class Joint:
    """A joint creating body ``child`` on body ``parent``.

    Attributes
    ----------
    name, type, parent, child : str
        ``type`` is ``"revolute"`` or ``"fixed"``.
    origin : ndarray, shape (3,)
        Joint position in the parent frame, metres.
    axis : ndarray, shape (3,)
        Unit rotation axis in the parent frame (zeros for fixed joints).
    lower, upper : float
        Limits in radians (0 for fixed joints).
    rationale : str
        Where the limits come from.
    dof : int
        Index into q, or -1 for a fixed joint.
    """

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    rationale: str
    dof: int


@dataclass(frozen=True, eq=False)
class Volume:
    """A collision volume rigidly attached to a body, in the body's frame.

    Every kind is stored as centre, rotation (columns: local axes; local z is the axis of a
    capsule) and sizes, so that world poses of all volumes are one batched transform.

    Attributes
    ----------
    name, segment, role, body, kind : str
        ``role`` is ``"segment"`` or ``"joint"`` (a joint sphere); ``kind`` one of :data:`VOLUME_KINDS`.
    center : ndarray, shape (3,)
    rotation : ndarray, shape (3, 3)
    semi_axes : ndarray, shape (3,)
        Ellipsoid / elliptical capsule semi-axes; ``(r, r, r)`` for spheres and capsules.
    half_length : float
        Half the length of a capsule's segment or an elliptical capsule's cylinder; 0 otherwise.
    radius : float
        Sphere / capsule radius; NaN for the ellipsoidal kinds.
    attached_to : str or None
        The volume this one hangs from (never paired with it).
    """

    name: str
    segment: str
    role: str
    body: str
    kind: str
    center: np.ndarray
    rotation: np.ndarray
    semi_axes: np.ndarray
    half_length: float
    radius: float
    attached_to: str | None


@dataclass(frozen=True, eq=False)
class Humanoid:
    """A validated humanoid model. Build it with :func:`load_humanoid`.

    Attributes
    ----------
    name, description, source : str
    content_hash : str
        sha256 of the canonical JSON of the parsed file (changes with any value, not with comments).
    parameters : dict of str to Parameter
    bodies : tuple of str
        ``bodies[0]`` is the base (``"pelvis"``); ``bodies[k + 1]`` is created by ``joints[k]``.
    joints : tuple of Joint
        Parents before children.
    dof_names : tuple of str, length n_dof
        Revolute joints in tree order; q follows this order.
    lower, upper : ndarray, shape (n_dof,)
        Joint limits in radians.
    landmark_names : tuple of str
    landmark_body : ndarray of int, shape (L,)
    landmark_local : ndarray, shape (L, 3)
    volumes : tuple of Volume
    pairs : ndarray of int, shape (P, 2)
        Volume indices of the collision pairs (i < j).
    joint_parent_body, joint_dof : ndarray of int, shape (n_joints,)
    joint_origin, joint_axis : ndarray, shape (n_joints, 3)
    body_joint_mask : ndarray of bool, shape (n_bodies, n_joints)
        ``[b, j]``: joint j moves body b (j is on the path from the base to b).
    """

    name: str
    description: str
    source: str
    content_hash: str
    parameters: dict
    bodies: tuple
    joints: tuple
    dof_names: tuple
    lower: np.ndarray
    upper: np.ndarray
    landmark_names: tuple
    landmark_body: np.ndarray
    landmark_local: np.ndarray
    volumes: tuple
    pairs: np.ndarray
    joint_parent_body: np.ndarray
    joint_dof: np.ndarray
    joint_origin: np.ndarray
    joint_axis: np.ndarray
    body_joint_mask: np.ndarray
    include_joint_spheres: bool
    _notes: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        for name in ("lower", "upper", "landmark_body", "landmark_local", "pairs", "joint_parent_body",
                     "joint_dof", "joint_origin", "joint_axis", "body_joint_mask"):
            getattr(self, name).setflags(write=False)

    @property
    def n_dof(self) -> int:
        return len(self.dof_names)

    @property
    def n_bodies(self) -> int:
        return len(self.bodies)

    def _index(self, names, name: str, what: str, plural: str) -> int:
        """Position of ``name`` in ``names``; ``KeyError`` naming the model file and every ``what`` otherwise."""
        try:
            return names.index(name)
        except ValueError:
            raise KeyError(f"{self.source}: no {what} {name!r}; {plural}: {', '.join(names)}") from None

    def dof_index(self, name: str) -> int:
        return self._index(self.dof_names, name, "joint", "joints")

    def dof_indices(self, names) -> np.ndarray:
        return np.array([self.dof_index(n) for n in names], dtype=np.int64)

    def body_index(self, name: str) -> int:
        return self._index(self.bodies, name, "body", "bodies")

    def landmark_index(self, name: str) -> int:
        return self._index(self.landmark_names, name, "landmark", "landmarks")

    def landmark_indices(self, names) -> np.ndarray:
        return np.array([self.landmark_index(n) for n in names], dtype=np.int64)

    def volume_index(self, name: str) -> int:
        return self._index(self.volume_names, name, "volume", "volumes")

    @functools.cached_property
    def volume_names(self) -> tuple:
        return tuple(v.name for v in self.volumes)

    @functools.cached_property
    def pair_names(self) -> tuple:
        """Collision pairs as ``(volume_a, volume_b)`` names, in :attr:`pairs` order."""
        return tuple((self.volumes[i].name, self.volumes[j].name) for i, j in self.pairs)

    def param(self, name: str) -> float:
        return self.parameters[name].value

    def clip_to_limits(self, q) -> np.ndarray:
        """``q`` clamped to the joint limits, shape as given (..., n_dof)."""
        return np.clip(np.asarray(q, dtype=np.float64), self.lower, self.upper)

    def check_q(self, q, name: str = "q") -> np.ndarray:
        """Validate joint angles: float64 array of shape (n_dof,) or (T, n_dof), finite."""
        try:
            array = np.asarray(q, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name}: expected numbers, got {q!r}") from exc
        if array.ndim not in (1, 2) or array.shape[-1] != self.n_dof:
            raise ValueError(f"{name}: expected shape ({self.n_dof},) or (T, {self.n_dof}), got {array.shape}")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name}: must be finite (no NaN or inf)")
        return array

    def assumptions(self) -> list[tuple[str, str]]:
        """Every value the paper does not give, with its rationale, as ``(what, rationale)``."""
        out = [(f"parameters.{p.name} = {p.value:g}", p.assumption) for p in self.parameters.values() if p.assumption]
        out += [
            (f"joints.{j.name}.limits_deg = [{math.degrees(j.lower):g}, {math.degrees(j.upper):g}]", j.rationale)
            for j in self.joints
            if j.type == "revolute"
        ]
        out += [(k, v) for k, v in self._notes.items()]
        return out

    def zero_posture(self) -> np.ndarray:
        """q = 0 clamped to the limits, shape (n_dof,)."""
        return self.clip_to_limits(np.zeros(self.n_dof))


# --- expressions --------------------------------------------------------------------------------

_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}
_UNARY = {ast.USub: operator.neg, ast.UAdd: operator.pos}


def _evaluate(expr: str, params: dict[str, float], where: Fields, key: str) -> float:
    try:
        tree = ast.parse(expr, mode="eval")
    except SyntaxError:
        raise where.error(key, f"cannot parse expression {expr!r}") from None

    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return _BINOPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
            return _UNARY[type(node.op)](ev(node.operand))
        if isinstance(node, ast.Name):
            if node.id not in params:
                raise where.error(key, f"unknown parameter {node.id!r} in {expr!r}")
            return params[node.id]
        if isinstance(node, ast.Constant) and type(node.value) is int:
            return float(node.value)
        if isinstance(node, ast.Constant) and isinstance(node.value, float):
            raise where.error(key, f"literal {node.value!r} in {expr!r}: give it a name in [parameters]")
        raise where.error(key, f"unsupported syntax in {expr!r} (names, integers, + - * / and parentheses only)")

    try:
        value = ev(tree)
    except ZeroDivisionError:
        raise where.error(key, f"division by zero in {expr!r}") from None
    return float(value)


def _geometry_value(value, params, where: Fields, key: str) -> float:
    """A geometry number: a parameter expression (string) or a literal 0."""
    if isinstance(value, str):
        return _evaluate(value, params, where, key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise where.error(key, f"expected a parameter expression or 0, got {value!r}")
    if value != 0:
        raise where.error(key, f"literal {value!r}: put the number in [parameters] (given or assumption) and refer to it")
    return 0.0


def _vector(f: Fields, key: str, params, default=None) -> np.ndarray:
    if default is not None and not f.has(key):
        return np.array(default, dtype=np.float64)
    items = f.list(key, length=3)
    return np.array([_geometry_value(v, params, f, f"{key}[{i}]") for i, v in enumerate(items)])


def _scalar(f: Fields, key: str, params, positive=False, allow_zero=False) -> float:
    value = _geometry_value(f.raw(key), params, f, key)
    if positive and (value < 0 or (value == 0 and not allow_zero)):
        raise f.error(key, f"must be {'>= 0' if allow_zero else '> 0'}, got {value:g}")
    return value


# --- loader -------------------------------------------------------------------------------------


def _load_parameters(f: Fields) -> dict[str, Parameter]:
    table = f.table_("parameters")
    out = {}
    for name in table.table:
        if not name.isidentifier():
            raise table.error(name, "parameter names must be identifiers (letters, digits, _)")
        p = table.table_(name)
        p.unknown({"value", "given", "assumption"})
        value = p.number("value")
        given = p.str("given", None)
        assumption = p.str("assumption", None)
        if (given is None) == (assumption is None):
            raise p.error("given", "each parameter needs exactly one of `given` (source in the paper) or `assumption` (rationale)")
        out[name] = Parameter(name, value, given, assumption)
    return out


def _load_joints(f: Fields, params) -> list[Joint]:
    raw = []
    for jf in f.tables("joints"):
        jf.unknown({"name", "type", "parent", "child", "origin", "axis", "limits_deg", "limits_rationale"})
        jtype = jf.str("type", "revolute", choices=("revolute", "fixed"))
        origin = _vector(jf, "origin", params, default=(0.0, 0.0, 0.0))
        if jtype == "revolute":
            axis_list = jf.list("axis", length=3)
            if any(isinstance(a, bool) or not isinstance(a, (int, float)) for a in axis_list):
                raise jf.error("axis", f"expected 3 numbers, got {axis_list!r}")
            axis = np.array(axis_list, dtype=np.float64)
            norm = np.linalg.norm(axis)
            if not np.isfinite(norm) or norm < 1e-12:
                raise jf.error("axis", f"must be a non-zero vector, got {axis_list!r}")
            axis = axis / norm
            limits = jf.list("limits_deg", length=2)
            if any(isinstance(a, bool) or not isinstance(a, (int, float)) or not math.isfinite(a) for a in limits):
                raise jf.error("limits_deg", f"expected 2 finite numbers, got {limits!r}")
            lower, upper = (math.radians(a) for a in limits)
            if not lower < upper:
                raise jf.error("limits_deg", f"lower must be < upper, got {limits!r}")
            rationale = jf.str("limits_rationale")
        else:
            for key in ("axis", "limits_deg", "limits_rationale"):
                if jf.has(key):
                    raise jf.error(key, "a fixed joint has no axis or limits")
            axis, lower, upper, rationale = np.zeros(3), 0.0, 0.0, ""
        raw.append((jf, Joint(jf.str("name"), jtype, jf.str("parent"), jf.str("child"), origin, axis, lower, upper, rationale, -1)))

    names = [j.name for _, j in raw]
    children = {}
    for jf, j in raw:
        if names.count(j.name) > 1:
            raise jf.error("name", f"duplicate joint name {j.name!r}")
        if j.child == _ROOT or j.child in children:
            raise jf.error("child", f"body {j.child!r} is already created by another joint (or is the base)")
        children[j.child] = (jf, j)
    # Tree order (parents first), otherwise file order: q follows the file for a file in tree order.
    ordered, known, pending = [], {_ROOT}, list(raw)
    while pending:
        ready = next((item for item in pending if item[1].parent in known), None)
        if ready is None:
            jf, j = pending[0]
            raise jf.error("parent", f"body {j.parent!r} is not the base {_ROOT!r} nor created by any joint")
        pending.remove(ready)
        ordered.append(ready[1])
        known.add(ready[1].child)
    dof = 0
    out = []
    for j in ordered:
        if j.type == "revolute":
            j = Joint(j.name, j.type, j.parent, j.child, j.origin, j.axis, j.lower, j.upper, j.rationale, dof)
            dof += 1
        out.append(j)
    return out


def _load_volume(vf: Fields, params, bodies) -> Volume:
    vf.unknown({"name", "segment", "role", "body", "shape", "center", "rotation", "semi_axes", "half_length",
                "radius", "a", "b", "attached_to"})
    name = vf.str("name")
    kind = vf.str("shape", choices=VOLUME_KINDS)
    body = vf.str("body")
    if body not in bodies:
        raise vf.error("body", f"unknown body {body!r}; bodies: {', '.join(bodies)}")
    segment = vf.str("segment", choices=_SEGMENTS)
    role = vf.str("role", "segment", choices=("segment", "joint"))
    rotation = np.eye(3)
    if vf.has("rotation"):
        rows = vf.list("rotation", length=3)
        try:
            rotation = np.array(rows, dtype=np.float64).reshape(3, 3)
        except (TypeError, ValueError):
            raise vf.error("rotation", "expected a 3x3 array of numbers (columns = local axes)") from None
        if np.abs(rotation.T @ rotation - np.eye(3)).max() > 1e-9 or abs(np.linalg.det(rotation) - 1) > 1e-9:
            raise vf.error("rotation", "must be orthonormal with det +1")
    allowed = {
        "sphere": {"center", "radius"},
        "capsule": {"a", "b", "radius"},
        "ellipsoid": {"center", "semi_axes", "rotation"},
        "elliptical_capsule": {"center", "semi_axes", "half_length", "rotation"},
    }[kind]
    for key in ("center", "rotation", "semi_axes", "half_length", "radius", "a", "b"):
        if vf.has(key) and key not in allowed:
            raise vf.error(key, f"not a field of a {kind} (its fields: {', '.join(sorted(allowed))})")
        if key in allowed and key != "rotation" and not vf.has(key):
            raise vf.error(key, f"missing (a {kind} needs {', '.join(sorted(allowed - {'rotation'}))})")
    radius, half_length = float("nan"), 0.0
    if kind == "sphere":
        center = _vector(vf, "center", params)
        radius = _scalar(vf, "radius", params, positive=True)
        semi_axes = np.full(3, radius)
    elif kind == "capsule":
        a, b = _vector(vf, "a", params), _vector(vf, "b", params)
        radius = _scalar(vf, "radius", params, positive=True)
        length = float(np.linalg.norm(b - a))
        center = 0.5 * (a + b)
        rotation = frame_from_axis((b - a) / length) if length > 0 else np.eye(3)
        half_length = 0.5 * length
        semi_axes = np.full(3, radius)
    else:
        center = _vector(vf, "center", params)
        semi_axes = _vector(vf, "semi_axes", params)
        if np.any(semi_axes <= 0):
            raise vf.error("semi_axes", f"every semi-axis must be > 0, got {semi_axes.tolist()}")
        if kind == "elliptical_capsule":
            half_length = _scalar(vf, "half_length", params, positive=True, allow_zero=True)
    return Volume(name, segment, role, body, kind, center, rotation, semi_axes, half_length, radius,
                  vf.str("attached_to", None))


def _ancestor_joints(joint_parent_body: np.ndarray, n_bodies: int) -> np.ndarray:
    """``mask[b, k]``: joint k moves body b, shape (bodies, joints); joint k's child is body k + 1."""
    mask = np.zeros((n_bodies, len(joint_parent_body)), dtype=bool)
    for k, parent in enumerate(joint_parent_body):
        mask[k + 1] = mask[parent]
        mask[k + 1, k] = True
    return mask


def _load_landmarks(f: Fields, values: dict, bodies: tuple) -> tuple[list, list, list]:
    """The ``[landmarks]`` table: names, body indices and body-local positions (m)."""
    lm_table = f.table_("landmarks")
    names, body_of, local = [], [], []
    for name in lm_table.table:
        lf = lm_table.table_(name)
        lf.unknown({"body", "position"})
        body = lf.str("body")
        if body not in bodies:
            raise lf.error("body", f"unknown body {body!r}; bodies: {', '.join(bodies)}")
        names.append(name)
        body_of.append(bodies.index(body))
        local.append(_vector(lf, "position", values))
    return names, body_of, local


def _load_volumes(f: Fields, values: dict, bodies: tuple) -> list[Volume]:
    """The ``[[volumes]]``, with unique names and ``attached_to`` naming one of them."""
    volumes = []
    for vf in f.tables("volumes"):
        v = _load_volume(vf, values, bodies)
        if any(v.name == other.name for other in volumes):
            raise vf.error("name", f"duplicate volume name {v.name!r}")
        volumes.append(v)
    volume_names = {v.name for v in volumes}
    for vf, v in zip(f.tables("volumes"), volumes, strict=True):
        if v.attached_to is not None and v.attached_to not in volume_names:
            raise vf.error("attached_to", f"unknown volume {v.attached_to!r}")
    return volumes


def _load_collision(f: Fields) -> tuple[list[frozenset], bool, dict]:
    """The ``[collision]`` table: segment pairs that are checked, joint spheres, and the rationale."""
    cf = f.table_("collision")
    cf.unknown({"segment_pairs", "include_joint_spheres", "joint_spheres_rationale"})
    segment_pairs = []
    for i, pair in enumerate(cf.list("segment_pairs")):
        if not (isinstance(pair, list) and len(pair) == 2 and all(p in _SEGMENTS for p in pair)):
            raise cf.error(f"segment_pairs[{i}]", f"expected two of {', '.join(_SEGMENTS)}, got {pair!r}")
        segment_pairs.append(frozenset(pair) if pair[0] != pair[1] else frozenset([pair[0]]))
    include_spheres = cf.bool("include_joint_spheres", False)
    notes = {}
    if cf.has("joint_spheres_rationale"):
        notes[f"collision.include_joint_spheres = {str(include_spheres).lower()}"] = cf.str("joint_spheres_rationale")
    return segment_pairs, include_spheres, notes


def _collision_pairs(volumes: list[Volume], segment_pairs: list[frozenset], include_spheres: bool) -> list:
    """Volume index pairs ``(i, j)``, ``i < j``, of checked segments, minus attached volumes and joint spheres."""
    pairs = []
    for i, vi in enumerate(volumes):
        for j in range(i + 1, len(volumes)):
            vj = volumes[j]
            if frozenset([vi.segment, vj.segment]) not in segment_pairs:
                continue
            if vi.attached_to == vj.name or vj.attached_to == vi.name:
                continue
            if not include_spheres and "joint" in (vi.role, vj.role):
                continue
            pairs.append((i, j))
    return pairs


def load_humanoid(path: str | os.PathLike = DEFAULT_MODEL) -> Humanoid:
    """Load and validate a humanoid model file.

    Parameters
    ----------
    path : path-like
        Default ``cases/humanoid.toml``.

    Returns
    -------
    Humanoid

    Raises
    ------
    ValueError
        ``"<file>: <field>: <problem>"`` for the first invalid field.
    """
    path = Path(path)
    content = read_toml(path)
    f = Fields(content, str(path))
    f.unknown({"schema_version", "name", "description", "parameters", "joints", "landmarks", "volumes", "collision"})
    if f.raw("schema_version", 1) != 1:
        raise f.error("schema_version", f"unsupported version {f.raw('schema_version')!r} (this code reads 1)")

    parameters = _load_parameters(f)
    values = {k: p.value for k, p in parameters.items()}
    joints = _load_joints(f, values)
    if not joints:
        raise f.error("joints", "at least one joint is needed")
    bodies = (_ROOT,) + tuple(j.child for j in joints)
    body_index = {b: i for i, b in enumerate(bodies)}
    joint_parent_body = np.array([body_index[j.parent] for j in joints], dtype=np.int64)
    landmark_names, landmark_body, landmark_local = _load_landmarks(f, values, bodies)
    volumes = _load_volumes(f, values, bodies)
    segment_pairs, include_spheres, notes = _load_collision(f)
    pairs = _collision_pairs(volumes, segment_pairs, include_spheres)
    dofs = [j for j in joints if j.type == "revolute"]
    return Humanoid(
        name=f.str("name"),
        description=f.str("description", ""),
        source=str(path),
        content_hash=content_hash(content),
        parameters=parameters,
        bodies=bodies,
        joints=tuple(joints),
        dof_names=tuple(j.name for j in dofs),
        lower=np.array([j.lower for j in dofs]),
        upper=np.array([j.upper for j in dofs]),
        landmark_names=tuple(landmark_names),
        landmark_body=np.array(landmark_body, dtype=np.int64),
        landmark_local=np.array(landmark_local, dtype=np.float64).reshape(-1, 3),
        volumes=tuple(volumes),
        pairs=np.array(pairs, dtype=np.int64).reshape(-1, 2),
        joint_parent_body=joint_parent_body,
        joint_dof=np.array([j.dof for j in joints], dtype=np.int64),
        joint_origin=np.array([j.origin for j in joints]),
        joint_axis=np.array([j.axis for j in joints]),
        body_joint_mask=_ancestor_joints(joint_parent_body, len(bodies)),
        include_joint_spheres=include_spheres,
        _notes=notes,
    )
