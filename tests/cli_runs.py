"""Running the ``scabench`` command in-process in tests, and the small inputs those runs share."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

from scabench import cli

#: A case family of one sphere pair (or two, with :data:`OVERLAPPING_SPECIAL` appended).
TINY_FAMILY = """\
schema_version = 1
name = "tiny"
pair = ["sphere", "sphere"]
description = "special cases"

[[special]]
name = "apart"
a = { kind = "sphere", center = [0.0, 0.0, 0.0], radius = 0.1 }
b = { kind = "sphere", center = [0.5, 0.0, 0.0], radius = 0.1 }
"""
OVERLAPPING_SPECIAL = """
[[special]]
name = "overlapping"
a = { kind = "sphere", center = [0.0, 0.0, 0.0], radius = 0.1 }
b = { kind = "sphere", center = [0.15, 0.0, 0.0], radius = 0.1 }
"""


def run_cli(args: list[str]) -> tuple[int, str, str]:
    """``scabench ARGS`` in this process: the exit code, stdout and stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(args)
    return code, out.getvalue(), err.getvalue()


def quick_run_args(root: Path, name: str, *extra: str) -> list[str]:
    """The arguments of a quick ``scabench run`` into ``root/name``, without progress bars."""
    return ["run", "--quick", "--no-progress", "--out", str(root), "--name", name, *extra]
