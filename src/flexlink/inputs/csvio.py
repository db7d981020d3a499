"""CSV and .opt files in the FMI cross-check layout.

CSV: comma-separated, a header of quoted variable names, time first and non-decreasing (a
repeated time marks an event), SI values, no units and no comments. Every read checks that
and names the file and row of the first violation.
"""
from __future__ import annotations

import array
import csv
import io
import math
from pathlib import Path

import numpy as np

from .errors import InputError
from .files import read_text
from .limits import check

TIME = "time"


def read_csv(path: Path, required: list[str] = (), strictly_increasing: bool = False):
    """Structured array with a float column per header name. Row numbers in messages are the
    file's line numbers (the header is line 1). The file's size and row count are bounded
    (inputs/limits.py)."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "file not found")
    text = read_text(path, "csv_bytes", "CSV")
    # lines after the header, counted before any is parsed: at least the data rows
    check("csv_rows", text.count("\n", text.find("\n") + 1), path)
    rows = csv.reader(io.StringIO(text, newline=""))
    header = [name.strip() for name in next(rows, [])]
    if not header:
        raise InputError(f"{path}:1", "empty file, expected a header row")
    if header[0] != TIME:
        raise InputError(f"{path}:1", f"the first column must be 'time', found {header[0]!r}")
    for name in required:
        if name not in header:
            raise InputError(f"{path}:1", f"missing column {name!r} (columns: {', '.join(header)})")
    table = _fast_table(text, len(header))
    if table is None:  # anything unusual: row by row, to name the first bad cell
        values = array.array("d")   # 8 bytes a value, however many rows
        count = 0
        for number, row in enumerate(rows, start=2):
            if row:
                count += 1
                values.extend(_parse_row(path, number, row, header))
        if not count:
            raise InputError(path, "no data rows")
        table = np.frombuffer(values, dtype=float).reshape(count, len(header)).copy()
    count = len(table)
    table = table.view([(name, float) for name in header]).reshape(count)
    _check_time(path, table[TIME], strictly_increasing)
    return table


def _fast_table(text: str, width: int) -> np.ndarray | None:
    """The data rows as a count x width array when every one is plain: no quote, `width`
    comma-separated cells that float() reads, all finite; else None (the row-by-row reader
    then finds the first bad cell). The same float() of the same cells as that reader, so the
    values are the same; about ten times faster on a reference file."""
    body = text[text.find("\n") + 1:] if "\n" in text else ""
    if '"' in body or "\r" in body:
        return None
    lines = [line for line in body.split("\n") if line]
    if not lines or any(line.count(",") != width - 1 for line in lines):
        return None
    try:
        values = list(map(float, ",".join(lines).split(",")))
    except ValueError:
        return None
    table = np.array(values, dtype=float).reshape(len(lines), width)
    return table if np.isfinite(table).all() else None


def _parse_row(path, number, row, header):
    if len(row) != len(header):
        raise InputError(f"{path}:{number}", f"{len(row)} cells, the header has {len(header)}")
    parsed = []
    for name, cell in zip(header, row):
        try:
            value = float(cell)
        except ValueError:
            raise InputError(f"{path}:{number}", f"column {name!r}: {cell!r} is not a number") from None
        if not math.isfinite(value):
            raise InputError(f"{path}:{number}", f"column {name!r}: {cell!r} is not finite")
        parsed.append(value)
    return parsed


def _check_time(path, time, strictly_increasing):
    steps = np.diff(time)
    bad = np.flatnonzero(steps <= 0 if strictly_increasing else steps < 0)
    if bad.size:
        row = int(bad[0]) + 3  # header is line 1, first data row line 2; bad[0] indexes the earlier row
        kind = "increasing" if strictly_increasing else "non-decreasing"
        later, earlier = float(time[bad[0] + 1]), float(time[bad[0]])  # numpy's repr is np.float64(..)
        raise InputError(f"{path}:{row}", f"time {later!r} after {earlier!r}: "
                         f"time must be {kind}")


def write_csv(path: Path, table: np.ndarray) -> None:
    """Full precision (repr) so that a reference written and read back is bit-identical."""
    names = table.dtype.names
    # one column at a time as Python floats: 10 times faster than float() of each cell
    columns = [np.asarray(table[name], dtype=float).tolist() for name in names]
    with Path(path).open("w", newline="") as handle:
        handle.write(",".join(f'"{name}"' for name in names) + "\n")
        handle.writelines(",".join(map(repr, row)) + "\n" for row in zip(*columns))


def write_opt(path: Path, start: float, stop: float, step: float, rel_tol: float) -> None:
    """The cross-check options file; no comments, fmpy's reader splits on ',' only."""
    Path(path).write_text(f"StartTime,{start!r}\nStopTime,{stop!r}\nStepSize,{step!r}\n"
                          f"RelTol,{rel_tol!r}\n")


def read_opt(path: Path) -> dict[str, float]:
    from fmpy.util import read_ref_opt_file
    try:
        return read_ref_opt_file(str(path))
    except Exception as error:  # fmpy raises plain Exception for a missing or bad element
        raise InputError(path, str(error)) from None
