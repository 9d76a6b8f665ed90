"""Numba kernels behind the public API (private: no validation, no I/O).

Where the compiled kernels are cached
-------------------------------------
The kernels are compiled on first use and cached on disk (``cache=True``) in

1. ``$SCABENCH_NUMBA_CACHE`` if set, else
2. ``$NUMBA_CACHE_DIR/scabench`` if the user set numba's own variable, else
3. the user cache folder: ``$XDG_CACHE_HOME/scabench/numba`` (default ``~/.cache/scabench/numba``) on
   Linux, ``~/Library/Caches/scabench/numba`` on macOS, ``%LOCALAPPDATA%\\scabench\\Cache\\numba`` on
   Windows,

in a sub-folder keyed by a hash of every kernel source file, the input checks' kernel
(``reference_impl._check``), the tolerances and the numba version. numba's cache does
not notice when a jitted function *called* from another module changes, so a stale cache could
silently run old code; with the key, any edit to any kernel starts a fresh cache. Never inside the
installed package or the source tree.

Importing the kernels changes no numba setting: ``numba.config.CACHE_DIR`` and the environment are
left alone, so the user's own ``cache=True`` functions cache where they did before. The folder is
chosen by a cache locator that numba consults first and that answers only for the files of this
folder and of the package's own (``reference_impl/*.py``: the input checks' kernel). With a numba
that has no such hook, the fallback is numba's own variable: ``NUMBA_CACHE_DIR`` is set to the folder
above, and only if the user has not set it.
"""

import hashlib
import os
import sys
from functools import cache
from pathlib import Path

_HERE = Path(__file__).resolve().parent

#: Overrides the cache folder of the kernels (the hash-keyed sub-folder is added).
CACHE_ENV_VAR = "SCABENCH_NUMBA_CACHE"


def _user_cache_base() -> str:
    home = os.path.expanduser("~")
    if sys.platform == "darwin":
        return os.path.join(home, "Library", "Caches", "scabench", "numba")
    if sys.platform.startswith("win"):
        local = os.environ.get("LOCALAPPDATA") or os.path.join(home, "AppData", "Local")
        return os.path.join(local, "scabench", "Cache", "numba")
    return os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.join(home, ".cache"), "scabench", "numba")


@cache
def _source_key(numba_version: str) -> str:
    digest = hashlib.sha256(numba_version.encode())
    # the tolerances are compiled into the kernels as constants, so they are part of the key too
    for path in [*sorted(_HERE.glob("*.py")), _HERE.parent / "_check.py", _HERE.parent / "tolerance.py"]:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def cache_dir() -> str:
    """The folder the kernels' compiled code is cached in (see the module docstring).

    Returns
    -------
    str
        An absolute path; created by numba when the first kernel compiles.
    """
    import numba

    base = os.environ.get(CACHE_ENV_VAR)
    if not base:
        user_numba = os.environ.get("NUMBA_CACHE_DIR")
        base = os.path.join(user_numba, "scabench") if user_numba else _user_cache_base()
    return os.path.join(os.path.abspath(os.path.expanduser(base)), _source_key(numba.__version__))


def _install_locator() -> bool:
    """Put the kernels' cache locator first in numba's list; False if this numba has no such hook."""
    try:
        from numba.core import caching
    except ImportError:
        return False
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    base = getattr(caching, "_CacheLocator", None)
    mixin = getattr(caching, "_SourceFileBackedLocatorMixin", None)
    if impl is None or base is None or mixin is None or not isinstance(getattr(impl, "_locator_classes", None), list):
        return False
    # one locator per copy of the package: a second copy in the same process (another checkout, an
    # installed one) answers for its own files, or numba would cache them in its source tree
    if any(getattr(cls, "_scabench_kernels", None) == str(_HERE) for cls in impl._locator_classes):
        return True

    class KernelCacheLocator(mixin, base):
        """numba cache locator for the functions defined in this folder and the package's own files only
        (None for any other)."""

        _scabench_kernels = str(_HERE)

        def __init__(self, py_func, py_file):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = cache_dir()

        def get_cache_path(self):
            return self._cache_path

        @classmethod
        def from_function(cls, py_func, py_file):
            try:
                if Path(py_file).resolve().parent not in (_HERE, _HERE.parent):
                    return None
            except OSError:
                return None
            return super().from_function(py_func, py_file)

    impl._locator_classes.insert(0, KernelCacheLocator)
    return True


if not _install_locator() and not os.environ.get("NUMBA_CACHE_DIR"):
    os.environ["NUMBA_CACHE_DIR"] = cache_dir()
