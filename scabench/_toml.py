"""Reading the TOML files under ``cases/`` with errors that name the file and the field.

Every loader calls :func:`read_toml` and then the ``check_*`` helpers with a dotted field path
(``joints[3].axis``), so a bad file fails at load time with ``ValueError: <file>: <field>: ...``.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import math
import os
import tomllib
from pathlib import Path

__all__ = ["read_toml", "content_hash", "Fields"]


def read_toml(path: str | os.PathLike) -> dict:
    """Parse a TOML file; every problem becomes a ValueError naming the file.

    A missing or unreadable file, a file that is not UTF-8 text, a syntax error (with tomllib's
    line), and values the case files never hold: dates and times, NaN and infinities (with the
    dotted field path).
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            content = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: invalid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a UTF-8 text file (undecodable byte at offset {exc.start})") from None
    except IsADirectoryError:
        raise ValueError(f"{path}: is a folder, expected a TOML file") from None
    except OSError as exc:
        raise ValueError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    _check_values(content, str(path), "")
    return content


def _check_values(value, source: str, field: str) -> None:
    if isinstance(value, dict):
        for key, item in value.items():
            _check_values(item, source, f"{field}.{key}" if field else key)
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _check_values(item, source, f"{field}[{i}]")
    elif isinstance(value, (datetime.date, datetime.time)):
        raise ValueError(f"{source}: {field}: a TOML date or time is not a valid value here, got {value}")
    elif isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{source}: {field}: expected a finite number, got {value!r}")


def content_hash(content: dict) -> str:
    """sha256 (hex) of the canonical JSON of parsed content: sorted keys, no whitespace."""
    text = json.dumps(content, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def _short(value) -> str:
    """``repr`` of a value, cut short (a 300-digit integer is named, not printed whole)."""
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:20]}...({len(text)} characters)"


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

    def number(self, key: str, default=..., positive: bool = False, minimum=None, maximum=None) -> float:
        value = self.raw(key, default)
        if value is default and default is not ...:
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)) or abs(value) > 1e300 \
                or not math.isfinite(value):
            raise self.error(key, f"expected a finite number, got {_short(value)}")
        if positive and value <= 0:
            raise self.error(key, f"must be > 0, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.error(key, f"must be >= {minimum}, got {value!r}")
        if maximum is not None and value > maximum:
            raise self.error(key, f"must be <= {maximum}, got {value!r}")
        return float(value)

    def integer(self, key: str, default=..., minimum: int | None = None, maximum: int | None = None) -> int:
        """An integer (``2.9`` and ``true`` are refused, not truncated or read as 1)."""
        value = self.raw(key, default)
        if value is default and default is not ...:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"expected an integer, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.error(key, f"must be >= {minimum}, got {value!r}")
        if maximum is not None and value > maximum:
            raise self.error(key, f"must be <= {maximum}, got {_short(value)}")
        return value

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
