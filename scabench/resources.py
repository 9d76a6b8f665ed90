"""Where scabench finds the data it ships and where it writes its own files.

Shipped data
    The repository's ``cases/`` folder (case families, ``humanoid.toml``, ``clips.toml``, skeleton
    maps, and ``found/`` regression cases if any) is installed as the data package
    :data:`SHIPPED_PACKAGE` and read through :mod:`importlib.resources`. An editable install (``make
    setup``) maps the same package name onto the checkout's ``cases/``, so a checkout and an installed
    wheel find their files through the same code path. Files a user passes on the command line stay
    plain paths.

User folders
    Nothing is written into the installed package or, by default, the source tree. Files that outlive a
    run go to per-user folders (``platformdirs``; on Linux ``~/.local/share/scabench`` and
    ``~/.cache/scabench``), which ``$SCABENCH_DATA_DIR`` and ``$SCABENCH_CACHE_DIR`` override:

    - :func:`found_dir`: counterexamples saved by ``scabench hunt`` / ``scabench properties``
      (user data: they are results worth keeping, replayed by ``scabench accuracy``);
    - :func:`download_dir`: mocap clips downloaded when no local copy exists;
    - :func:`hypothesis_dir`: hypothesis' storage folder;
    - the numba cache of the kernels (see :mod:`reference_impl._kernels`, which cannot import this
      module: the kernels depend on numpy and numba only).

Everything else a command writes goes under its ``--out``.
"""

from __future__ import annotations

import importlib.resources
import os
from functools import cache
from pathlib import Path

__all__ = [
    "SHIPPED_PACKAGE",
    "DATA_DIR_ENV_VAR",
    "CACHE_DIR_ENV_VAR",
    "shipped_root",
    "shipped_file",
    "families_dir",
    "shipped_found_dir",
    "skeleton_maps_dir",
    "clips_registry",
    "humanoid_model",
    "checkout_root",
    "user_data_dir",
    "user_cache_dir",
    "found_dir",
    "download_dir",
    "hypothesis_dir",
    "default_family_dirs",
]

#: Import name of the data package holding the repository's ``cases/`` folder.
SHIPPED_PACKAGE = "scabench._shipped"
#: Overrides :func:`user_data_dir` (found counterexamples).
DATA_DIR_ENV_VAR = "SCABENCH_DATA_DIR"
#: Overrides :func:`user_cache_dir` (downloads, hypothesis).
CACHE_DIR_ENV_VAR = "SCABENCH_CACHE_DIR"

_MARKER = "humanoid.toml"  # a file every copy of cases/ has


@cache
def shipped_root() -> Path:
    """The folder holding the shipped ``cases/`` files.

    Returns
    -------
    path : Path
        ``<site-packages>/scabench/_shipped`` when installed, the checkout's ``cases/`` in an editable
        install.

    Raises
    ------
    FileNotFoundError
        If the data package is missing or not on the file system (e.g. imported from a zip file).
    """
    try:
        root = importlib.resources.files(SHIPPED_PACKAGE)
    except ModuleNotFoundError:
        root = None
    marker = root.joinpath(_MARKER) if root is not None else None
    if not isinstance(marker, Path) or not marker.is_file():
        raise FileNotFoundError(
            f"scabench's shipped data ({SHIPPED_PACKAGE}, the repository's cases/ folder) was not found: the "
            "package is installed incompletely; reinstall it (pip install scabench, or `make setup` in a checkout)")
    return marker.parent


def shipped_file(*parts: str) -> Path:
    """A file or folder of the shipped data, e.g. ``shipped_file("families", "sphere-sphere.toml")``."""
    return shipped_root().joinpath(*parts)


def families_dir() -> Path:
    """The embedded case families (``cases/families``)."""
    return shipped_file("families")


def shipped_found_dir() -> Path:
    """Regression cases shipped with the package (``cases/found``; may not exist)."""
    return shipped_file("found")


def skeleton_maps_dir() -> Path:
    """The shipped skeleton maps (``cases/skeleton_maps``)."""
    return shipped_file("skeleton_maps")


def clips_registry() -> Path:
    """The registry of the shipped mocap clips (``cases/clips.toml``)."""
    return shipped_file("clips.toml")


def humanoid_model() -> Path:
    """The Table II humanoid (``cases/humanoid.toml``)."""
    return shipped_file("humanoid.toml")


def checkout_root() -> Path | None:
    """The repository root when scabench runs from a source checkout (an editable install), else None.

    Only for what exists in a checkout alone (``.benchmarks/`` of ``make bench``); shipped data is read
    through :func:`shipped_root` in both cases.
    """
    root = Path(__file__).resolve().parents[1]
    return root if (root / "pyproject.toml").is_file() and (root / "cases" / _MARKER).is_file() else None


def _env_dir(var: str) -> Path | None:
    value = os.environ.get(var, "").strip()
    return Path(value).expanduser() if value else None


def _user_dir(var: str, platform_dir: str) -> Path:
    """``$var`` if set, else ``platformdirs.<platform_dir>("scabench")`` (platformdirs imported only then)."""
    env = _env_dir(var)
    if env is not None:
        return env
    import platformdirs

    return Path(getattr(platformdirs, platform_dir)("scabench", appauthor=False))


def user_data_dir() -> Path:
    """The per-user data folder, ``$SCABENCH_DATA_DIR`` or ``platformdirs.user_data_dir("scabench")``.

    Not created here; writers create what they need.
    """
    return _user_dir(DATA_DIR_ENV_VAR, "user_data_dir")


def user_cache_dir() -> Path:
    """The per-user cache folder, ``$SCABENCH_CACHE_DIR`` or ``platformdirs.user_cache_dir("scabench")``.

    Not created here; writers create what they need.
    """
    return _user_dir(CACHE_DIR_ENV_VAR, "user_cache_dir")


def found_dir() -> Path:
    """Where the hunter and the property runner save counterexamples by default (``<user data>/found``)."""
    return user_data_dir() / "found"


def download_dir() -> Path:
    """Where downloaded mocap clips are kept (``<user cache>``, pooch's ``os_cache("scabench")`` layout)."""
    return user_cache_dir()


def hypothesis_dir() -> Path:
    """Hypothesis' storage folder for scabench's searches (``<user cache>/hypothesis``)."""
    return user_cache_dir() / "hypothesis"


def default_family_dirs(include_found: bool = True) -> list[Path]:
    """Folders whose ``*.toml`` files are the default case families, in order.

    Parameters
    ----------
    include_found : bool
        Also the regression cases: the shipped ``cases/found`` and the user's :func:`found_dir`.

    Returns
    -------
    list of Path
        Existing folders only; the shipped families first.
    """
    dirs = [families_dir()]
    if include_found:
        dirs += [shipped_found_dir(), found_dir()]
    out: list[Path] = []
    for d in dirs:
        if d.is_dir() and all(d.resolve() != o.resolve() for o in out):
            out.append(d)
    return out
