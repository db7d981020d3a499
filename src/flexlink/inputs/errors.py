"""The one error for unusable input (exit status 2): it always names the file and the line,
row or key, and the offending value."""
from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """A scenario, CSV or option the harness cannot use. `where` is 'file:line' or 'file: key'."""

    def __init__(self, where: str | Path, message: str):
        super().__init__(f"{where}: {message}")


def line_of_key(path: Path, table: str, key: str | None = None) -> int | None:
    """1-based line of `key = ...` inside TOML table `[table]` (or of the table header), so that
    semantic errors point at a line like syntax errors do. None when it cannot be found (for
    example a key written in dotted or inline form)."""
    try:
        lines = Path(path).read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return None
    current = ""
    for number, raw in enumerate(lines, start=1):
        line = raw.split("#", 1)[0].strip()
        if line.startswith("[") and line.endswith("]"):
            current = line.strip("[] ").replace('"', "").replace(" ", "")
            if key is None and current == table:
                return number
            continue
        if key is not None and current == table and line.split("=", 1)[0].strip() == key:
            return number
    return None


def at_key(path: Path, table: str, key: str | None = None) -> str:
    """'file:line: [table] key' when the line is known, else 'file: [table] key'."""
    line = line_of_key(path, table, key)
    name = f"[{table}]" if table else ""
    name = f"{name} {key}".strip() if key else name
    return f"{path}:{line}: {name}" if line else f"{path}: {name}"
