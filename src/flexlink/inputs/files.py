"""Reading a user's text file: bounded in size, UTF-8 or a clear error with the line."""
from __future__ import annotations

import tempfile
from pathlib import Path

from .errors import InputError
from .limits import check, limit

ZIP_MAGIC = b"PK\x03\x04"


def read_text(path: Path, size_limit: str, kind: str) -> str:
    """The file's text. Refused: a missing file or a folder, more bytes than the limit (read
    no further, so /dev/zero ends too), a zip archive (an FMU given where `kind` was
    expected), and bytes that are not UTF-8."""
    path = Path(path)
    if path.is_dir():
        raise InputError(path, f"is a folder, expected a {kind} file")
    bound = limit(size_limit)
    try:
        with path.open("rb") as handle:
            data = handle.read(bound + 1)
    except OSError as error:
        raise InputError(path, f"cannot read: {error.strerror}") from None
    check(size_limit, len(data), path)
    if data.startswith(ZIP_MAGIC):
        raise InputError(path, f"is a zip archive (an FMU?), expected a {kind} file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        raise InputError(f"{path}:{line}", f"byte 0x{data[error.start]:02x} is not UTF-8 text; "
                         f"save the {kind} file as UTF-8") from None


def check_creatable(folder: Path, option: str) -> None:
    """Before anything runs: that an output folder can be written, or made, leaving no trace.
    A probe folder is made and removed in it, or in its nearest existing parent."""
    folder = Path(folder).absolute()
    if folder.exists() and not folder.is_dir():
        raise InputError(option, f"{folder} exists and is not a folder")
    parent = next(p for p in (folder, *folder.parents) if p.exists())
    try:
        Path(tempfile.mkdtemp(prefix=".flexlink-probe-", dir=parent)).rmdir()
    except OSError as error:
        what = "write into" if parent == folder else "create"
        raise InputError(option, f"cannot {what} the folder {folder}: {error.strerror} in {parent}") from None
