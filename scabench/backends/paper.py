"""The paper-faithful variant, :func:`reference_impl.paper.signed_distance`, as a backend.

Eqs (1)-(12) of Dube & Tapson as written; its documented deviations from the exact answer
are a result the suite measures. Same wrapper as :mod:`.reference` (a ``NotImplementedError``
for a pair becomes :class:`~scabench.backends.base.Unsupported`); ``supports`` says which pairs the
paper defines (:func:`reference_impl.paper.supports`: none between two ellipsoidal bodies), so the
harness lists the others as unsupported instead of querying them.
"""

from __future__ import annotations

from scabench.backends.reference import ReferenceBackend

__all__ = ["PaperBackend"]


class PaperBackend(ReferenceBackend):
    """The paper's method (eqs 1-12) from :mod:`reference_impl.paper`."""

    def __init__(self, name: str = "paper"):
        super().__init__(name=name, method="paper eqs (1)-(12), as written")

    def _fn(self):
        from reference_impl import paper

        return paper.signed_distance

    def _unsupported_reason(self, kind_a: str, kind_b: str) -> str | None:
        from reference_impl import paper

        if paper.supports(kind_a, kind_b):
            return None
        return f"{self.name}: the paper defines no distance between {kind_a} and {kind_b}"
