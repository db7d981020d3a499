"""Running a sweep's batches: in this process, or on Dask distributed (an embedded
LocalCluster with one worker process per core, or any cluster given by its scheduler address).

Every batch is one task with a fixed key, and its rows are kept by batch number, so a batch
that Dask re-runs after losing a worker gives its rows once. A batch whose task kills its
worker every time (Dask gives up with KilledWorker) is split into one task per run, so that
only the run that crashes the worker becomes a failed row.
"""
from __future__ import annotations

import logging
import math
import os
import sys
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager, nullcontext, suppress

from .batch import RunPlan, chunk_runs, run_batch
from .loop_batch import LoopPlan, run_loop_batch
from .rows import Rows, failed_rows

MAX_BATCH = 20  # a 5 s AMM run takes about 40 ms in the general path: 20 runs per task keep the tail short
MAX_FAST_BATCH_SECONDS = 2.0   # the fast path's batches: at most about this long at the floor's speed
MIN_FAST_BATCH_SECONDS = 0.05  # and at least this long: a task costs Dask some milliseconds
STEP_SECONDS = 1e-6  # an upper bound of a native doStep with set and get (bench_sweep.py)
BATCHES_PER_WORKER = 4   # of what is left: enough tasks for an even spread, few enough to keep overhead low
# one worker's fast-path tasks: this many of the largest batches each (run_batch computes them a
# chunk at a time, so memory stays that of one): a task costs Dask some ms of CPU in the worker
# and the client (measured, SLFM 7001 runs: Dask's own threads 3.7 % of the batches' CPU in
# tasks of 666 runs, 2.7 % in tasks of 2664; docs/sweeps.md)
ONE_WORKER_BATCHES = 4


def run_any_batch(plan, samples: list) -> Rows:
    """A batch of an open-loop sweep (one FMU) or of a closed-loop one (plant and controller)."""
    if isinstance(plan, LoopPlan):
        return run_loop_batch(plan, samples)
    return run_batch(plan, samples)


def batches(samples: list, size: int | None = None, workers: int = 1, plan=None) -> list[list]:
    """`samples` in batches of `size` runs, or (no size) of the default sizes: for several
    workers each batch about a quarter of each worker's share of the runs still to go, within
    the bounds of batch_bounds, so that the batches shrink towards the end and the workers
    finish together; for one worker (or none) the largest, as it has no one to wait for (the
    fewer tasks, the less of Dask's cost per task), and on the fast path ONE_WORKER_BATCHES
    of them in one task."""
    smallest, largest = batch_bounds(plan)
    if workers <= 1 and not size:
        size = largest * (ONE_WORKER_BATCHES if getattr(plan, "runner", None) is not None else 1)
    if size:
        return [samples[i:i + size] for i in range(0, len(samples), size)]
    result, first = [], 0
    while first < len(samples):
        left = len(samples) - first
        size = max(smallest, min(largest, math.ceil(left / (BATCHES_PER_WORKER * max(1, workers)))))
        result.append(samples[first:first + size])
        first += size
    return result


def batch_bounds(plan=None) -> tuple[int, int]:
    """The smallest and largest default batch (runs): at most MAX_BATCH on the general path;
    on the fast path as many runs as take MIN_ to MAX_FAST_BATCH_SECONDS at STEP_SECONDS a
    step (a per-task cost of some milliseconds is then negligible), and at most one chunk
    (batch.chunk_runs: outputs of at most 64 MB)."""
    if plan is None or getattr(plan, "runner", None) is None:
        return 1, MAX_BATCH
    run_seconds = STEP_SECONDS * max(1, plan.steps)
    largest = max(1, min(chunk_runs(plan), int(MAX_FAST_BATCH_SECONDS / run_seconds)))
    return min(largest, max(1, int(MIN_FAST_BATCH_SECONDS / run_seconds))), largest


def run_in_process(plan: RunPlan, samples: list, batch_size: int | None = None, progress=None,
                   sink=None) -> list[Rows]:
    """Batches (of `batch_size`, or of the default sizes for one worker) one after the other,
    without Dask; `sink` receives each batch's rows as it finishes."""
    results = []
    for batch in batches(samples, batch_size, 1, plan):
        rows = run_any_batch(plan, batch)
        results.append(rows)
        if sink:
            sink(rows)
        if progress:
            progress(len(batch))
    return results


def _import_batch_code(plots: bool) -> None:
    import fmpy.fmi2  # noqa: F401
    from . import batch  # noqa: F401
    if plots:
        from ..pages import load_pyplot
        load_pyplot()


def run_samples(plan, samples: list, key_values, scheduler=None, workers=None, batch_size=None,
                in_process: bool = False, progress=None, out=None, resume: bool = False, cluster=None):
    """Every sample's rows: with `out`, each finished batch streamed to out/samples.parts/
    (flexlink.sweep.stream, keyed by the plan and `key_values`, the sample table), and with
    `resume` the rows a stopped run of the same sweep left there kept and not run again.
    On `cluster` (a StartingCluster, left open) if given, else on a Cluster of `scheduler`
    and `workers` started and stopped here. Returns (the Rows parts, the wall time of the
    runs, the Dask workers used; 0 in process)."""
    import time
    from . import stream
    previous, sink = [], None
    if out is not None:
        key = stream.sweep_key(plan, key_values)
        previous = stream.read_parts(out, plan, key) if resume else []
        if not resume:
            stream.remove_parts(out)  # the rows of an earlier sweep
        sink = stream.PartsWriter(out, plan, key)
        samples = stream.without_done(samples, previous)
        if progress and previous:
            progress(sum(len(p) for p in previous))
    started = time.perf_counter()
    parts, used = [], 0
    if samples and in_process:
        parts = run_in_process(plan, samples, batch_size, progress, sink)
    elif samples:
        with nullcontext(cluster.get()) if cluster else Cluster(scheduler, workers) as running:
            used = running.workers
            parts = run_on_dask(running.client, plan, samples, batch_size, progress, sink, used)
    return previous + parts, time.perf_counter() - started, used


def _identity(value):
    return value


def _check_reachable(address: str) -> None:
    """A refused tcp:// address fails at once instead of after Dask's connect timeout."""
    import socket
    from urllib.parse import urlsplit
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme != "tcp" or not parts.hostname:
        return
    try:
        socket.create_connection((parts.hostname, parts.port or 8786), timeout=5).close()
    except (OSError, ValueError) as error:
        from ..inputs.errors import InputError
        raise InputError("--scheduler", f"cannot reach a Dask scheduler at {address!r}: {error}") from None


def check_options(scheduler: str | None, workers: int | None) -> None:
    """Before anything is built or run: the pair of options makes sense, and a scheduler
    given by address answers."""
    if workers is not None and scheduler:
        from ..inputs.errors import InputError
        raise InputError("--workers", "sizes the local cluster only; the workers of a --scheduler "
                         "are those started there (dask worker ADDRESS --nworkers N)")
    if scheduler:
        _check_reachable(scheduler)


# where a shutdown race is logged: the workers' and nannies' own loggers, and tornado's and
# asyncio's for a periodic callback (a heartbeat) that raised
SHUTDOWN_LOGGERS = ("distributed", "tornado", "asyncio")


def _silence_shutdown_logs() -> None:
    for name in SHUTDOWN_LOGGERS:
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


@contextmanager
def _silenced_shutdown_logs():
    """The nannies of a LocalCluster live in this process: their logs, for the close only."""
    loggers = [logging.getLogger(name) for name in SHUTDOWN_LOGGERS]
    levels = [logger.level for logger in loggers]
    _silence_shutdown_logs()
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels):
            logger.setLevel(level)


# a local cluster's housekeeping (Dask's defaults: 20 ms, 500 ms, 100 ms)
LOOP_INTERVALS = {"distributed.admin.tick.interval": "500ms", "distributed.admin.system-monitor.interval": "2s",
                  "distributed.worker.memory.monitor-interval": "500ms"}


def worker_start_method(plots: bool) -> str:
    """How a local cluster starts its workers: forked from flexlink.sweep_server's forkserver
    where the platform has one (with `plots`, one that imported pyplot), else spawned."""
    from .. import sweep_server
    if not sweep_server.available():
        return "spawn"
    import dask
    from distributed.utils import get_mp_context
    with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}):
        get_mp_context()  # Dask sets its own preload once per process: ours replaces it
    sweep_server.prepare(plots)
    return "forkserver"


class Cluster:
    """A Dask client on an existing scheduler, or on a LocalCluster started (and stopped) here."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None, plots: bool = False):
        from distributed import Client, LocalCluster
        check_options(scheduler, workers)
        self.cluster = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError, ValueError) as error:
                from ..inputs.errors import InputError
                raise InputError("--scheduler", f"cannot reach a Dask scheduler at {scheduler!r}: "
                                 f"{type(error).__name__}: {error}") from None
        else:
            import dask
            # Dask sets MALLOC_TRIM_THRESHOLD_ in its workers, which turns off glibc's dynamic
            # mmap threshold: every array over 128 kB (a batch's outputs, the metrics'
            # temporaries) would then be mapped and faulted in afresh, not reused; its workers
            # sample their own stacks every 10 ms for the dashboard's profile, which takes the
            # GIL from the batch; they start by spawn, each a fresh interpreter, where a fork
            # of one server that imported everything once starts and exits at once
            # (flexlink.sweep_server); and every server's loop wakes every 20 ms to time
            # itself, reads the system's counters every 0.5 s and a nanny its worker's memory
            # every 0.1 s: 4.5 % of a core in this process and 2 % in each worker while idle,
            # about 1.3 % and 0.5 % at LOOP_INTERVALS
            with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                                  "distributed.worker.profile.enabled": False, **LOOP_INTERVALS,
                                  "distributed.worker.multiprocessing-method": worker_start_method(plots)}):
                self.cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                            processes=True, dashboard_address=":0", silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
        # every worker imports fmpy, numpy and the batch code (and with `plots` matplotlib,
        # for the report's figures) now, not in its first batch
        self.client.run(_import_batch_code, plots)

    @property
    def workers(self) -> int:
        return max(1, len(self.client.scheduler_info(n_workers=-1)["workers"]))

    def close(self) -> None:
        if self.cluster is None:
            self.client.close()  # a scheduler given by address: its workers are not ours to quiet
            return
        # Every result is in: what a worker's heartbeat or a nanny logs while the scheduler
        # shuts down under load (a traceback, "Nanny failed ...") is noise to the user
        with suppress(Exception):
            self.client.run(_silence_shutdown_logs, on_error="ignore")
        with _silenced_shutdown_logs():
            self.client.close()
            self.cluster.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class StartingCluster:
    """A Cluster started in a thread of its own, so that the FMU is built and the runner
    compiled meanwhile; `get` waits for it (and raises what its start raised)."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None, plots: bool = False):
        pool = ThreadPoolExecutor(1)
        self._started = pool.submit(Cluster, scheduler, workers, plots)
        pool.shutdown(wait=False)  # its one thread ends when the start has

    def get(self) -> Cluster:
        return self._started.result()

    def close(self) -> None:
        if self._started.exception() is None:
            self._started.result().close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Packed:
    """A batch's samples as one object: Dask walks every list and tuple among a task's
    arguments (two calls per number, 1.5 s of the client's time for 20 000 samples), not
    the inside of an object."""
    __slots__ = ("samples",)

    def __init__(self, samples: list):
        self.samples = samples


def _run_packed(plan, packed: Packed) -> Rows:
    return run_any_batch(plan, packed.samples)


ISOLATED_CRASHES = 2  # a run alone on its worker that kills it this often is a crash


def run_on_dask(client, plan: RunPlan, samples: list, batch_size: int | None = None, progress=None, sink=None,
                workers: int = 1) -> list[Rows]:
    """Every sample's row once, a Rows per finished batch (of `batch_size`, or of the default
    sizes for `workers`; in the order they finished; `sink` receives each as it comes). A batch that Dask gives up on (KilledWorker: its worker
    died too often while it was running or queued there) is split into single runs, which go
    one at a time, so a crash can be blamed only on the run that caused it."""
    from distributed import KilledWorker, as_completed
    token = uuid.uuid4().hex[:12]
    # one copy of the plan (with the FMU's bytes) in the graph; workers fetch it once, and
    # Dask can recompute it if the worker holding it dies
    shared = client.submit(_identity, plan, key=f"flexlink-plan-{token}", pure=False)
    pending = {client.submit(_run_packed, shared, Packed(batch), key=f"flexlink-batch-{token}-{i}", pure=False): batch
               for i, batch in enumerate(batches(samples, batch_size, workers, plan))}
    suspects: list = []                 # single samples of split batches, waiting their turn
    crashes: dict[int, int] = {}        # run -> KilledWorker count while isolated
    isolated = None                     # the one suspect in flight
    finished: list[Rows] = []
    queue = as_completed(list(pending))

    def isolate_next():
        nonlocal isolated
        if isolated is None and suspects:
            sample = suspects.pop(0)
            isolated = client.submit(run_any_batch, shared, [sample], pure=False,
                                     key=f"flexlink-single-{token}-{sample[0]}-{crashes.get(sample[0], 0)}")
            pending[isolated] = [sample]
            queue.add(isolated)

    for future in queue:
        batch = pending.pop(future)
        was_isolated = future is isolated
        isolated = None if was_isolated else isolated
        try:
            rows = future.result()
        except KilledWorker:
            rows = None
            run = batch[0][0]
            if was_isolated:
                crashes[run] = crashes.get(run, 0) + 1
            if was_isolated and crashes[run] >= ISOLATED_CRASHES:
                rows = failed_rows(plan, run, "the worker process died running this sample "
                                   f"({crashes[run]} times, alone on its worker)", plan.start)
            else:
                suspects.extend(batch)  # an isolated batch is its one sample
        if rows is not None:
            finished.append(rows)
            if sink:
                sink(rows)
            if progress:
                progress(len(rows))
        isolate_next()
    shared.release()
    return finished


class Progress:
    """Runs done and an ETA on one terminal line; a line every 10 % when not a terminal."""

    def __init__(self, total: int, stream=None):
        self.total, self.done = total, 0
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.started = time.monotonic()
        self._next_line = 0.1

    def __call__(self, count: int) -> None:
        self.done += count
        elapsed = time.monotonic() - self.started
        eta = elapsed / self.done * (self.total - self.done) if self.done else math.nan
        text = f"runs {self.done}/{self.total}  {elapsed:.0f} s elapsed, ETA {eta:.0f} s"
        if self.tty:
            self.stream.write(f"\r{text:<60}" + ("\n" if self.done >= self.total else ""))
        elif self.done / self.total >= self._next_line or self.done >= self.total:
            self.stream.write(text + "\n")
            self._next_line = math.floor(self.done / self.total * 10 + 1) / 10
        self.stream.flush()
