"""The sizes every input is held to, checked before anything is allocated or runs.

Each limit has a default that fits a 4 GiB machine with room to spare and can be raised for
one command with the environment variable named beside it (docs/errors.md lists them).
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from .errors import InputError


@dataclass(frozen=True)
class Limit:
    default: int
    variable: str       # the environment variable that raises it
    what: str           # what is counted, for the message


LIMITS = {
    "toml_bytes": Limit(1 << 20, "FLEXLINK_MAX_TOML_BYTES", "bytes in a TOML file"),
    "csv_bytes": Limit(256 << 20, "FLEXLINK_MAX_CSV_BYTES", "bytes in a CSV file"),
    "csv_rows": Limit(2_000_000, "FLEXLINK_MAX_CSV_ROWS", "data rows in a CSV file"),
    "time_points": Limit(10_000_000, "FLEXLINK_MAX_TIME_POINTS", "communication steps in a run"),
    "runs": Limit(10_000_000, "FLEXLINK_MAX_RUNS", "runs in a sweep"),
    "trajectory_values": Limit(100_000_000, "FLEXLINK_MAX_TRAJECTORY_VALUES",
                               "trajectory values kept (the envelopes' runs x trajectory_points x outputs)"),
    "fmu_bytes": Limit(1 << 30, "FLEXLINK_MAX_FMU_BYTES", "unpacked bytes in an FMU"),
    "fmu_entries": Limit(10_000, "FLEXLINK_MAX_FMU_ENTRIES", "files in an FMU"),
}


def limit(name: str) -> int:
    """The limit in force: the environment variable's value when set, else the default."""
    entry = LIMITS[name]
    text = os.environ.get(entry.variable)
    if text is None:
        return entry.default
    try:
        value = int(text)
    except ValueError:
        raise InputError(entry.variable, f"{text!r} must be a whole number") from None
    if value < 1:
        raise InputError(entry.variable, f"{value} must be at least 1")
    return value


def check(name: str, value: int, where) -> None:
    """Refuse `value` when it exceeds the limit, saying the limit and how to raise it."""
    bound = limit(name)
    if value > bound:
        entry = LIMITS[name]
        raise InputError(where, f"{value:,} {entry.what} exceeds the limit of {bound:,} "
                         f"(set {entry.variable} to raise it)")
