"""The exact reference, :func:`reference_impl.signed_distance`, as a backend.

A thin wrapper: the reference already speaks the suite's convention and has a batch API.
A ``NotImplementedError`` from the reference (while a kernel is unwritten) becomes
:class:`~scabench.backends.base.Unsupported` with the reference's message, so a harness run
reports the gap instead of crashing or inventing a number.
"""

from __future__ import annotations

from importlib import metadata

from reference_impl.result import DistanceResult
from reference_impl.shapes import Shape
from scabench.backends.base import BackendBase, BatchResult, Outcome, Unsupported, check_pair

__all__ = ["ReferenceBackend", "package_version"]


def package_version() -> str:
    """Version of the installed ``scabench`` distribution (which ships ``reference_impl``)."""
    try:
        return metadata.version("scabench")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        return "unknown"


class ReferenceBackend(BackendBase):
    """Exact signed distance from :mod:`reference_impl`.

    Parameters
    ----------
    name : str
        Registry name.
    function : callable, optional
        ``signed_distance(A, B)``; defaults to :func:`reference_impl.signed_distance`,
        resolved at call time (so a reloaded or patched module is honoured).
    method : str
        Description recorded in :attr:`info`.
    """

    def __init__(self, name: str = "reference", function=None, method: str = "exact"):
        self.name = name
        self._function = function
        self._method = method
        self.version = f"reference_impl (scabench {package_version()})"

    def _fn(self):
        if self._function is not None:
            return self._function
        import reference_impl

        return reference_impl.signed_distance

    @property
    def info(self) -> dict:
        return {"method": self._method}

    def _distance(self, A: Shape, B: Shape) -> Outcome:
        try:
            res = self._fn()(A, B)
        except NotImplementedError as exc:
            return Unsupported(f"{self.name}: not implemented ({exc})", self.name)
        return DistanceResult(float(res.distance), res.point_a, res.point_b, res.normal)

    def distance_batch(self, A: Shape, B: Shape) -> BatchResult:
        """Both batches in one call of the batch API.

        Parameters
        ----------
        A, B : Shape
            Batches of equal N.

        Returns
        -------
        result : BatchResult
        """
        check_pair(A, B, batched=True)
        reason = self._unsupported_reason(A.kind, B.kind)
        if reason is not None:
            return BatchResult.all_marked(len(A), Unsupported(reason, self.name))
        try:
            res = self._fn()(A, B)
        except NotImplementedError as exc:
            return BatchResult.all_marked(len(A), Unsupported(f"{self.name}: not implemented ({exc})", self.name))
        return BatchResult.from_result(res)
