"""The server the case workers fork from (multiprocessing's forkserver), kept apart from the
runner so that the CLI can start it before it imports anything heavy: the server's own
imports (about 2 s) are what the first case waits for."""
from __future__ import annotations

import multiprocessing
import os
from pathlib import Path

from ..sweep_server import EXIT as SERVER_EXIT  # the same server: the same last preload

# scipy.ndimage and scipy.interpolate: fmpy's validate_signal; the harness modules a worker
# unpickles its case with and runs it by (0.7 s of imports a case otherwise). The pythonfmu
# FMUs carry their runtime under their own package names, so nothing here shadows an FMU's code.
PRELOAD = ("matplotlib", "fmpy.simulation", "fmpy.util", "scipy.ndimage",
           "scipy.interpolate", "flexlink.harness.cases", "flexlink.harness.report",
           "flexlink.harness.metrics", "flexlink.inputs.fmu_archive")
# what drawing a case's plot needs besides (0.5-0.8 s of imports)
DRAWING = ("matplotlib.pyplot",)


def worker_context(draw: bool = True):
    """Workers fork from a fresh server process, not from the caller: a caller that has
    loaded a pythonfmu FMU itself (a test suite, a notebook) would otherwise hand its
    imported FMU modules to every worker, and a rebuilt FMU of the same name would run the
    old code. The server imports matplotlib, fmpy and scipy once for all workers, and pyplot
    with `draw` (a server already running keeps what it imported)."""
    os.environ.setdefault("MPLBACKEND", "Agg")  # the server imports pyplot: no display
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(PRELOAD + (DRAWING if draw else ()) + SERVER_EXIT))
    return context


def start_workers(report: Path | str | None = None) -> None:
    """Start the server now: its imports (1.5-2 s) overlap the caller's reading of the cases.

    A run into a report folder that holds plots of an earlier run (a key beside them,
    figure_cache.py) most likely draws none of them again: the server then leaves pyplot
    out, which the first case would otherwise wait for, and a worker that does draw imports
    it itself."""
    from .figure_cache import holds_plots
    worker_context(draw=not holds_plots(report))
    from multiprocessing import forkserver
    forkserver.ensure_running()

