"""Numba kernels behind the public API (private: no validation, no I/O).

numba's on-disk cache does not notice when a jitted function *called* from another module
changes, so a stale cache can silently run old code. The cache therefore lives in a folder keyed
by a hash of every kernel source file: any edit to any kernel starts a fresh cache.
"""

import hashlib
import os
from pathlib import Path

import numba


def _cache_dir() -> str:
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    base = os.environ.get("SCABENCH_NUMBA_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "scabench", "numba"
    )
    return os.path.join(base, digest.hexdigest()[:16])


if not os.environ.get("NUMBA_CACHE_DIR"):
    numba.config.CACHE_DIR = _cache_dir()
