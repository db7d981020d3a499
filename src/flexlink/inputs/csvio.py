"""CSV and .opt files in the FMI cross-check layout.

CSV: comma-separated, a header of quoted variable names, time first and non-decreasing (a
repeated time marks an event), SI values, no units and no comments. Every read checks that
and names the file and row of the first violation.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from .errors import HarnessInputError

TIME = "time"


def read_csv(path: Path, required: list[str] = (), strictly_increasing: bool = False):
    """Structured array with a float column per header name. Row numbers in messages are the
    file's line numbers (the header is line 1)."""
    path = Path(path)
    if not path.is_file():
        raise HarnessInputError(path, "file not found")
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    if not rows or not rows[0]:
        raise HarnessInputError(f"{path}:1", "empty file, expected a header row")
    header = [name.strip() for name in rows[0]]
    if header[0] != TIME:
        raise HarnessInputError(f"{path}:1", f"the first column must be 'time', found {header[0]!r}")
    for name in required:
        if name not in header:
            raise HarnessInputError(f"{path}:1", f"missing column {name!r} (columns: {', '.join(header)})")
    values = [_parse_row(path, number, row, header) for number, row in enumerate(rows[1:], start=2)
              if row]
    if not values:
        raise HarnessInputError(path, "no data rows")
    table = np.array([tuple(v) for v in values], dtype=[(name, float) for name in header])
    _check_time(path, table[TIME], strictly_increasing)
    return table


def _parse_row(path, number, row, header):
    if len(row) != len(header):
        raise HarnessInputError(f"{path}:{number}", f"{len(row)} cells, the header has {len(header)}")
    parsed = []
    for name, cell in zip(header, row):
        try:
            value = float(cell)
        except ValueError:
            raise HarnessInputError(f"{path}:{number}", f"column {name!r}: {cell!r} is not a number") from None
        if not math.isfinite(value):
            raise HarnessInputError(f"{path}:{number}", f"column {name!r}: {cell!r} is not finite")
        parsed.append(value)
    return parsed


def _check_time(path, time, strictly_increasing):
    steps = np.diff(time)
    bad = np.flatnonzero(steps <= 0 if strictly_increasing else steps < 0)
    if bad.size:
        row = int(bad[0]) + 3  # header is line 1, first data row line 2; bad[0] indexes the earlier row
        kind = "increasing" if strictly_increasing else "non-decreasing"
        later, earlier = float(time[bad[0] + 1]), float(time[bad[0]])  # numpy's repr is np.float64(..)
        raise HarnessInputError(f"{path}:{row}", f"time {later!r} after {earlier!r}: "
                                f"time must be {kind}")


def write_csv(path: Path, table: np.ndarray) -> None:
    """Full precision (repr) so that a reference written and read back is bit-identical."""
    names = table.dtype.names
    with Path(path).open("w", newline="") as handle:
        handle.write(",".join(f'"{name}"' for name in names) + "\n")
        for row in table:
            handle.write(",".join(repr(float(value)) for value in row) + "\n")


def write_opt(path: Path, start: float, stop: float, step: float, rel_tol: float) -> None:
    """The cross-check options file; no comments, fmpy's reader splits on ',' only."""
    Path(path).write_text(f"StartTime,{start!r}\nStopTime,{stop!r}\nStepSize,{step!r}\n"
                          f"RelTol,{rel_tol!r}\n")


def read_opt(path: Path) -> dict[str, float]:
    from fmpy.util import read_ref_opt_file
    try:
        return read_ref_opt_file(str(path))
    except Exception as error:  # fmpy raises plain Exception for a missing or bad element
        raise HarnessInputError(path, str(error)) from None
