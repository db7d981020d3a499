"""Let a process that loaded this pythonfmu FMU exit without corrupting its heap.

pythonfmu 0.7.0's binary can stay loaded until the process exits (the first copy in a process
binds the C++ unique symbols of all later copies, and glibc then never unloads it). At exit its
two exit hooks run in the wrong order: exit() first destroys the binary's static handle to its
interpreter state, then the loader's _dl_fini calls `finalizePythonInterpreter`, which resets
that destroyed handle again and so writes to freed memory (valgrind: "Invalid read of size 4
... inside a block of size 128 free'd"). Depending on what the heap holds by then, glibc aborts
("corrupted double-linked list", exit code 134) or nothing shows. Calling
`finalizePythonInterpreter` once while Python shuts down, before exit() runs any of the two,
empties the handle, after which both hooks have nothing to release.
"""
from __future__ import annotations

import atexit
import ctypes
import os
import sys
from pathlib import Path

_guarded: set[str] = set()


def binary_path(resources: str, model_identifier: str) -> Path:
    """The FMU's Linux binary, beside its resources folder."""
    return Path(resources).parent / "binaries" / "linux64" / f"{model_identifier}.so"


def release(binary: str) -> bool:
    """Call the binary's finalizePythonInterpreter if it is still loaded; whether it was."""
    try:
        library = ctypes.CDLL(binary, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
        hook = library.finalizePythonInterpreter
    except (OSError, AttributeError):  # unloaded already, or not a pythonfmu binary
        return False
    hook.restype = None
    hook()
    return True


def guard(resources: str | None, model_identifier: str) -> None:
    """Release this FMU's binary when Python shuts down (once per binary and process). Never
    raises: it runs inside fmi2Instantiate, where an exception is a fatal error."""
    if not resources or not sys.platform.startswith("linux"):  # the hook order is glibc's
        return
    try:
        binary = str(binary_path(resources, model_identifier))
    except (TypeError, ValueError):
        return
    if binary not in _guarded:
        _guarded.add(binary)
        atexit.register(release, binary)
