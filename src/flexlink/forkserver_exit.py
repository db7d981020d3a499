"""Imported by the forkserver that flexlink's local workers fork from (the sweep's Dask
workers and the harness's case workers), last in its preload, and nowhere else.

The server exits when the process that started it does. Finalising an interpreter that holds
numpy, matplotlib and distributed takes it about 0.3 s, and whoever reads the command's
output through a pipe (a script, CI) waits that long after the command itself has ended: the
server holds the same stdout and stderr. It has nothing to clean up, so it leaves at once.
Its children, the workers, already end by os._exit (multiprocessing's forkserver), so they
never run this.
"""
from __future__ import annotations

import atexit
import os
import sys


def _leave_now() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # closed, or its reader gone: nothing left to say there
            pass
    os._exit(0)


atexit.register(_leave_now)  # registered last, run first: the server's other handlers are skipped
