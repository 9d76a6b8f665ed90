"""Reading the TOML files under ``cases/`` with errors that name the file and the field.

Every loader calls :func:`read_toml` and then the ``check_*`` helpers with a dotted field path
(``joints[3].axis``), so a bad file fails at load time with ``ValueError: <file>: <field>: ...``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tomllib
from pathlib import Path

__all__ = ["read_toml", "content_hash", "Fields"]


def read_toml(path: str | os.PathLike) -> dict:
    """Parse a TOML file; syntax errors become ValueError naming the file (and tomllib's line)."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: invalid TOML: {exc}") from None


def content_hash(content: dict) -> str:
    """sha256 (hex) of the canonical JSON of parsed content: sorted keys, no whitespace."""
    text = json.dumps(content, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


class Fields:
    """Typed access to one table of a parsed file, raising ``ValueError("<file>: <field>: ...")``."""

    def __init__(self, table: dict, source: str, prefix: str = ""):
        if not isinstance(table, dict):
            raise ValueError(f"{source}: {prefix or '<top>'}: expected a table, got {type(table).__name__}")
        self.table = table
        self.source = source
        self.prefix = prefix

    def path(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, message: str) -> ValueError:
        return ValueError(f"{self.source}: {self.path(key)}: {message}")

    def has(self, key: str) -> bool:
        return key in self.table

    def raw(self, key: str, default=...):
        if key not in self.table:
            if default is ...:
                raise self.error(key, "missing")
            return default
        return self.table[key]

    def str(self, key: str, default=..., choices=None) -> str:
        value = self.raw(key, default)
        if value is default and default is not ...:
            return value
        if not isinstance(value, str) or not value:
            raise self.error(key, f"expected a non-empty string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.error(key, f"expected one of {', '.join(map(str, choices))}, got {value!r}")
        return value

    def number(self, key: str, default=..., positive: bool = False, minimum=None) -> float:
        value = self.raw(key, default)
        if value is default and default is not ...:
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.error(key, f"expected a finite number, got {value!r}")
        if positive and value <= 0:
            raise self.error(key, f"must be > 0, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.error(key, f"must be >= {minimum}, got {value!r}")
        return float(value)

    def bool(self, key: str, default=...) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {value!r}")
        return value

    def list(self, key: str, default=..., length: int | None = None) -> list:
        value = self.raw(key, default)
        if value is default and default is not ...:
            return value
        if not isinstance(value, list):
            raise self.error(key, f"expected an array, got {value!r}")
        if length is not None and len(value) != length:
            raise self.error(key, f"expected {length} entries, got {len(value)}")
        return value

    def table_(self, key: str, default=...) -> Fields:
        value = self.raw(key, default)
        if value is default and default is not ...:
            value = {}
        return Fields(value, self.source, self.path(key))

    def tables(self, key: str) -> list[Fields]:
        value = self.list(key)
        return [Fields(item, self.source, f"{self.path(key)}[{i}]") for i, item in enumerate(value)]

    def unknown(self, allowed) -> None:
        """Reject keys not in ``allowed`` (catches typos such as ``raduis``)."""
        extra = sorted(set(self.table) - set(allowed))
        if extra:
            raise self.error(extra[0], f"unknown field (allowed: {', '.join(sorted(allowed))})")
