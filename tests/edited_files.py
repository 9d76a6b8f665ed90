"""Input files with one edit, for the tests of what a loader says about bad input."""

from __future__ import annotations

from pathlib import Path

import pytest


def edited_file_error(load, path: Path, text: str, old: str, new: str) -> str:
    """The ``ValueError`` message of ``load(path)`` once ``path`` holds ``text`` with its first ``old``
    replaced by ``new``; ``old`` must occur in ``text`` (an edit that changes nothing tests nothing)."""
    assert old in text, old
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ValueError) as info:
        load(path)
    return str(info.value)
