"""Shared fixtures: the shipped clips, loaded from a local copy only (tests never download)."""

import pytest

from scabench.motion.data import ClipNotFoundError, load_clip


@pytest.fixture(scope="package")
def shipped_clip():
    """Load a registered clip from a local copy (never downloads); skip if there is none."""
    cache = {}

    def get(name):
        if name not in cache:
            try:
                cache[name] = load_clip(name, download=False)
            except ClipNotFoundError as exc:
                pytest.skip(f"clip not available locally: {exc}")
        return cache[name]

    return get
