"""The server a sweep's local Dask workers fork from (multiprocessing's forkserver), kept out
of flexlink.sweep (whose import pulls numpy, pandas and the rest) so that the CLI can start it
first: the server's imports then overlap the CLI's own, instead of delaying the cluster.

A spawned Dask worker is a fresh interpreter importing distributed, numpy, fmpy and matplotlib
(about 1.3 s of a core each) and finalising a full interpreter when it closes; a fork of this
server, which imported them once, starts at once and exits at once. The server is one per
process and keeps the preload it started with (the harness's case workers fork from it too,
flexlink.harness.worker_server); a worker imports whatever is missing itself.
"""
from __future__ import annotations

import multiprocessing
import os

PRELOAD = ("distributed", "numpy", "fmpy.fmi2", "flexlink.sweep.batch", "flexlink.sweep.fast",
           "flexlink.sweep.cluster")
PLOT_PRELOAD = ("matplotlib.pyplot",)  # importing pyplot loads no backend: the workers choose Agg
EXIT = ("flexlink.forkserver_exit",)  # last: the server leaves at once when its parent has
# what Dask's nanny sets before it starts a worker (distributed.nanny.pre-spawn-environ); a
# forked worker has the server's environment, so the server must start with them
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def available() -> bool:
    return "forkserver" in multiprocessing.get_all_start_methods()


def prepare(plots: bool) -> None:
    """The preload (with `plots`, pyplot too) and environment of the server, if it has not
    started yet."""
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"
    multiprocessing.get_context("forkserver").set_forkserver_preload(list(PRELOAD + (PLOT_PRELOAD if plots else ()) + EXIT))


def start(plots: bool) -> None:
    """Start the server now (where the platform has one): its imports run while the caller
    reads the spec and builds the FMU."""
    if available():
        prepare(plots)
        from multiprocessing import forkserver
        forkserver.ensure_running()
