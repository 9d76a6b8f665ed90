"""Finding backends by name: the built-in adapters, their availability, and user backends.

Built-in names: ``reference``, ``paper``, ``fcl``, ``fcl-unsigned``, ``coal``, ``mujoco``, ``pybullet``,
``drake``, ``distance3d-gjk``, ``distance3d-gjk-epa``, ``distance3d-gjk-mpr`` and the tessellated
``fcl-mesh``, ``fcl-hull``, ``coal-mesh``, ``coal-hull``, ``mujoco-hull``, ``pybullet-hull``,
``drake-hull``, ``distance3d-hull``, which take a level suffix ``@coarse`` / ``@medium`` / ``@fine`` / ``@xfine`` (default ``@medium``).
``package.module:factory`` loads a user backend (looked for in the current working directory too),
wrapped in :class:`UserBackend`, which validates what it returns.

A backend whose library is not installed is listed by :func:`available_backends` as unavailable
with the reason; :func:`get_backend` raises :class:`BackendUnavailable` for it. Adapter modules
are imported lazily, so importing :mod:`scabench.backends` never imports a collision library.
Details: docs/peers.md#backend-names
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

import numpy as np

from reference_impl.result import DistanceResult
from reference_impl.shapes import Shape
from scabench.backends.base import Backend, BatchResult, NoSignedDistance, Outcome, Unsupported, check_kind, check_pair
from scabench.backends.tessellation import DEFAULT_LEVEL, LEVEL_ORDER

__all__ = [
    "BackendUnavailable",
    "BackendStatus",
    "BUILTIN_BACKENDS",
    "TESSELLATED_BACKENDS",
    "UserBackend",
    "at_default_level",
    "available_backends",
    "get_backend",
]


class BackendUnavailable(RuntimeError):
    """The backend exists but cannot run here (its library is missing or fails to import)."""

    def __init__(self, name: str, reason: str):
        super().__init__(f"backend {name!r} is unavailable: {reason}")
        self.name = name
        self.reason = reason


@dataclass(frozen=True)
class _Entry:
    module: str  # adapter module, relative to this package
    factory: str  # class in that module
    kwargs: tuple  # fixed keyword arguments, as (key, value) pairs
    library: str  # import name whose absence makes the backend unavailable
    extra: str  # how to install it
    tessellated: bool = False


BUILTIN = {
    "reference": _Entry("reference", "ReferenceBackend", (), "reference_impl", "part of scabench"),
    "paper": _Entry("paper", "PaperBackend", (), "reference_impl", "part of scabench"),
    "fcl": _Entry("fcl_backend", "FCLPrimitiveBackend", (("signed", True),), "fcl", "pip install python-fcl"),
    "fcl-unsigned": _Entry("fcl_backend", "FCLPrimitiveBackend", (("signed", False),), "fcl",
                           "pip install python-fcl"),
    "fcl-mesh": _Entry("fcl_backend", "FCLMeshBackend", (("hull", False),), "fcl", "pip install python-fcl", True),
    "fcl-hull": _Entry("fcl_backend", "FCLMeshBackend", (("hull", True),), "fcl", "pip install python-fcl", True),
    "coal": _Entry("coal_backend", "CoalPrimitiveBackend", (), "coal", "pip install coal"),
    "coal-mesh": _Entry("coal_backend", "CoalMeshBackend", (("hull", False),), "coal", "pip install coal", True),
    "coal-hull": _Entry("coal_backend", "CoalMeshBackend", (("hull", True),), "coal", "pip install coal", True),
    "mujoco": _Entry("mujoco_backend", "MujocoPrimitiveBackend", (), "mujoco", "pip install 'scabench[mujoco]'"),
    "mujoco-hull": _Entry("mujoco_backend", "MujocoMeshBackend", (), "mujoco", "pip install 'scabench[mujoco]'",
                          True),
    "pybullet": _Entry("pybullet_backend", "PybulletPrimitiveBackend", (), "pybullet",
                       "pip install 'scabench[pybullet]'"),
    "pybullet-hull": _Entry("pybullet_backend", "PybulletHullBackend", (), "pybullet",
                            "pip install 'scabench[pybullet]'", True),
    "drake": _Entry("drake_backend", "DrakePrimitiveBackend", (), "pydrake", "pip install 'scabench[drake]'"),
    "drake-hull": _Entry("drake_backend", "DrakeHullBackend", (), "pydrake", "pip install 'scabench[drake]'", True),
    "distance3d-gjk": _Entry("distance3d_backend", "Distance3dPrimitiveBackend", (("solver", "gjk"),), "distance3d",
                             "pip install 'scabench[distance3d]'"),
    "distance3d-gjk-epa": _Entry("distance3d_backend", "Distance3dPrimitiveBackend", (("solver", "gjk-epa"),),
                                 "distance3d", "pip install 'scabench[distance3d]'"),
    "distance3d-gjk-mpr": _Entry("distance3d_backend", "Distance3dPrimitiveBackend", (("solver", "gjk-mpr"),),
                                 "distance3d", "pip install 'scabench[distance3d]'"),
    "distance3d-hull": _Entry("distance3d_backend", "Distance3dHullBackend", (("solver", "gjk-epa"),), "distance3d",
                              "pip install 'scabench[distance3d]'", True),
}

#: Built-in backend names, in report order.
BUILTIN_BACKENDS = tuple(BUILTIN)
#: The names that take a ``@level`` suffix.
TESSELLATED_BACKENDS = tuple(k for k, v in BUILTIN.items() if v.tessellated)


@dataclass(frozen=True)
class BackendStatus:
    """Availability of one built-in backend.

    Attributes
    ----------
    name : str
    available : bool
    reason : str or None
        Why it is unavailable (None when available).
    version : str or None
        The library version when available.
    """

    name: str
    available: bool
    reason: str | None = None
    version: str | None = None


def _library_error(entry: _Entry) -> str | None:
    """None if the adapter module imports, else the reason it does not."""
    try:
        importlib.import_module(f"{__package__}.{entry.module}")
    except ImportError as exc:
        return f"{entry.library} is not installed or fails to import ({exc}); install with: {entry.extra}"
    return None


def _split(name: str) -> tuple[str, str | None]:
    if not isinstance(name, str) or not name:
        raise ValueError(f"name: expected a backend name, got {name!r}")
    base, sep, level = name.partition("@")
    return base, (level if sep else None)


def at_default_level(names) -> list[str]:
    """The names less the other levels of each tessellated backend whose default level is among them.

    Parameters
    ----------
    names : iterable of str
        Backend names as tables spell them (``coal-hull@fine``, ``fcl``, ``module:factory``).

    Returns
    -------
    list of str
        In the given order; a level kept where its backend's default level is not there.
    """
    names = [str(n) for n in names]
    present = set(names)

    def shown(name: str) -> bool:
        base, _, level = name.partition("@")
        return not level or level == DEFAULT_LEVEL or f"{base}@{DEFAULT_LEVEL}" not in present

    return [n for n in names if shown(n)]


def available_backends(levels: bool = False) -> dict[str, BackendStatus]:
    """Every built-in backend and whether it can run here.

    Parameters
    ----------
    levels : bool
        List every ``name@level`` of the tessellated backends instead of just the default level.

    Returns
    -------
    status : dict of name -> BackendStatus
    """
    out = {}
    for base, entry in BUILTIN.items():
        names = [base]
        if entry.tessellated:
            names = [f"{base}@{lv}" for lv in (LEVEL_ORDER if levels else (DEFAULT_LEVEL,))]
        error = _library_error(entry)
        version = None
        if error is None:
            module = importlib.import_module(f"{__package__}.{entry.module}")
            version = (module.library_version() if hasattr(module, "library_version")
                       else get_backend(base).version)
        for n in names:
            out[n] = BackendStatus(n, error is None, error, version)
    return out


def get_backend(name: str, **options) -> Backend:
    """Build a backend by name.

    Parameters
    ----------
    name : str
        A built-in name (optionally ``name@level`` for the tessellated ones) or
        ``package.module:factory`` for a user backend.
    **options
        Keyword options for the backend (e.g. ``epa_tolerance=1e-10`` for coal, ``level="fine"``
        for a tessellated backend) or for the user factory.

    Returns
    -------
    backend : Backend

    Raises
    ------
    ValueError
        Unknown name, bad level or bad options.
    BackendUnavailable
        The backend's library is not installed.
    """
    if isinstance(name, str) and ":" in name:
        return _load_user(name, options)
    base, level = _split(name)
    if base not in BUILTIN:
        raise ValueError(f"name: unknown backend {name!r}; known: {', '.join(BUILTIN_BACKENDS)} "
                         "(or package.module:factory for a user backend)")
    entry = BUILTIN[base]
    if level is not None:
        if not entry.tessellated:
            raise ValueError(f"name: {base!r} takes no @level (only {', '.join(TESSELLATED_BACKENDS)} do)")
        if "level" in options and options["level"] != level:
            raise ValueError(f"level: given both as {name!r} and level={options['level']!r}")
        options = {**options, "level": level}
    error = _library_error(entry)
    if error is not None:
        raise BackendUnavailable(name, error)
    module = importlib.import_module(f"{__package__}.{entry.module}")
    return getattr(module, entry.factory)(**dict(entry.kwargs), **options)


def _load_user(spec: str, options: dict) -> UserBackend:
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ValueError(f"name: a user backend is 'package.module:factory', got {spec!r}")
    try:
        module = _import_user_module(module_name)
    except ImportError as exc:
        raise BackendUnavailable(spec, f"cannot import {module_name!r} ({exc})") from exc
    except Exception as exc:  # the module's own code raised while it was imported
        raise BackendUnavailable(spec, f"importing {module_name!r} raised {type(exc).__name__}: {exc}") from exc
    factory = module
    for part in attr.split("."):
        try:
            factory = getattr(factory, part)
        except AttributeError as exc:
            raise ValueError(f"name: {module_name!r} has no attribute {attr!r}") from exc
    if not callable(factory):
        raise ValueError(f"name: {spec!r} is not callable")
    try:
        inner = factory(**options)
    except (TypeError, ValueError) as exc:  # bad options: the caller's mistake, named as such
        raise ValueError(f"{spec}: {exc}") from exc
    except Exception as exc:
        raise BackendUnavailable(spec, f"the factory raised {type(exc).__name__}: {exc}") from exc
    return UserBackend(inner, spec)


def _import_user_module(module_name: str):
    """Import ``module_name``; if its top-level package is missing, retry with the working directory
    on ``sys.path`` (a console script, unlike ``python -m``, does not put it there)."""
    import os
    import sys

    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        cwd = os.getcwd()
        top = module_name.split(".")[0]
        if exc.name != top or cwd in sys.path or not (os.path.isdir(os.path.join(cwd, top))
                                                      or os.path.isfile(os.path.join(cwd, f"{top}.py"))):
            raise
        sys.path.insert(0, cwd)
        try:
            return importlib.import_module(module_name)
        finally:  # the module keeps its place in sys.modules; later imports do not look in cwd first
            if cwd in sys.path:
                sys.path.remove(cwd)


class UserBackend:
    """A user backend behind a validating wrapper.

    Checks the protocol once, then every result: a returned object must be a
    :class:`DistanceResult` (or have its four fields), :class:`Unsupported` or
    :class:`NoSignedDistance`; anything else (a bare float, None, a NaN distance) raises
    ``TypeError`` / ``ValueError`` naming the backend, rather than entering the tables.

    Parameters
    ----------
    inner : object
        What the factory returned.
    spec : str
        The ``package.module:factory`` string it was loaded from.
    """

    def __init__(self, inner, spec: str):
        missing = [a for a in ("name", "supports", "distance") if not hasattr(inner, a)]
        if missing:
            raise ValueError(f"{spec}: the factory's object lacks {missing} (see scabench.backends.Backend)")
        self.inner = inner
        self.spec = spec
        self.name = str(inner.name)
        self.version = str(getattr(inner, "version", "unknown"))

    @property
    def info(self) -> dict | None:
        return getattr(self.inner, "info", None)

    def supports(self, kind_a: str, kind_b: str) -> bool:
        return bool(self.inner.supports(check_kind(kind_a), check_kind(kind_b)))

    def _conform(self, out) -> Outcome:
        if isinstance(out, (Unsupported, NoSignedDistance)):
            return out
        if all(hasattr(out, f) for f in ("distance", "point_a", "point_b", "normal")):
            res = DistanceResult(float(out.distance), np.asarray(out.point_a, dtype=np.float64).reshape(3),
                                 np.asarray(out.point_b, dtype=np.float64).reshape(3),
                                 np.asarray(out.normal, dtype=np.float64).reshape(3))
            if not all(np.all(np.isfinite(x)) for x in res):
                raise ValueError(f"backend {self.name!r} ({self.spec}) returned a non-finite result: {res}")
            return res
        raise TypeError(f"backend {self.name!r} ({self.spec}) returned {type(out).__name__}; expected a "
                        "DistanceResult, Unsupported or NoSignedDistance")

    def distance(self, A: Shape, B: Shape) -> Outcome:
        check_pair(A, B)
        if not self.supports(A.kind, B.kind):
            return Unsupported(f"{self.name} does not support {A.kind}-{B.kind}", self.name)
        return self._conform(self.inner.distance(A, B))

    def distance_batch(self, A: Shape, B: Shape) -> BatchResult:
        check_pair(A, B, batched=True)
        native = getattr(self.inner, "distance_batch", None)
        if callable(native):
            return native(A, B)
        return BatchResult.from_outcomes([self.distance(A[i], B[i]) for i in range(len(A))])

    def pair_info(self, A: Shape, B: Shape) -> dict | None:
        fn = getattr(self.inner, "pair_info", None)
        return fn(A, B) if callable(fn) else None
