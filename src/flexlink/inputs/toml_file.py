"""TOML files (scenarios and sweep specs) and the checks of the values in them. Every
problem raises InputError naming the file, the line where it is known, and the key."""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

from .errors import InputError, at_key
from .files import read_text


def read_toml(path: Path) -> dict:
    path = Path(path)
    text = read_text(path, "toml_bytes", "TOML")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        # tomllib's message ends with "(at line L, column C)"
        raise InputError(path, f"TOML syntax error: {error}") from None
    except RecursionError:
        # tomllib parses nested arrays and inline tables recursively
        raise InputError(path, "arrays or inline tables nested too deeply to read") from None


def number(path, data, table, key, default=None) -> float:
    """data[key] as a finite float (`default` when absent; absent without one: an error)."""
    value = data.get(key, default)
    if value is None:
        raise InputError(at_key(path, table), f"missing key {key!r}")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(at_key(path, table, key), f"{value!r} is not a finite number")
    return float(value)


def positive(path, data, table, key, default=None) -> float:
    value = number(path, data, table, key, default)
    if value <= 0:
        raise InputError(at_key(path, table, key), f"{value!r} must be positive")
    return value


def table_at(path, data, key) -> dict:
    """data[key] as a table (empty when absent)."""
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise InputError(at_key(path, "", key), "must be a table")
    return value
