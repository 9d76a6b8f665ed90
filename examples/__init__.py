"""Worked examples: ``examples.naive_backend`` is a user backend validated by the harness.

Run from the repository root so that ``examples`` is importable, e.g.
``scabench accuracy --backends examples.naive_backend:make_backend --quick``.
"""
