"""scabench: benchmark and verification suite for humanoid self-collision distance models.

The exact kernels are the separate package :mod:`reference_impl` (numpy and numba only); this
package is the harness (backends, case families, the mocap case study, the report) and the
``scabench`` command line. Shipped data and user folders: :mod:`scabench.resources`.
"""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

try:
    #: The installed distribution's version (pyproject.toml is the single source).
    __version__ = _version("scabench")
except PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
