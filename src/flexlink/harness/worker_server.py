"""The server the case workers fork from (multiprocessing's forkserver), kept apart from the
runner so that the CLI can start it before it imports anything heavy: the server's own
imports (about 2 s) are what the first case waits for."""
from __future__ import annotations

import multiprocessing
import os

# scipy.ndimage and scipy.interpolate: fmpy's validate_signal; the harness modules a worker
# unpickles its case with and runs it by (0.7 s of imports a case otherwise). The pythonfmu
# FMUs carry their runtime under their own package names, so nothing here shadows an FMU's code.
PRELOAD = ("matplotlib", "fmpy.simulation", "fmpy.util", "matplotlib.pyplot", "scipy.ndimage",
           "scipy.interpolate", "flexlink.harness.cases", "flexlink.harness.report",
           "flexlink.harness.metrics", "flexlink.inputs.fmu_archive")


def worker_context():
    """Workers fork from a fresh server process, not from the caller: a caller that has
    loaded a pythonfmu FMU itself (a test suite, a notebook) would otherwise hand its
    imported FMU modules to every worker, and a rebuilt FMU of the same name would run the
    old code. The server imports matplotlib, fmpy and scipy once for all workers."""
    os.environ.setdefault("MPLBACKEND", "Agg")  # the server imports pyplot: no display
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(PRELOAD))
    return context


def start_workers() -> None:
    """Start the server now: its imports (2 s) overlap the caller's reading of the cases."""
    worker_context()
    from multiprocessing import forkserver
    forkserver.ensure_running()
