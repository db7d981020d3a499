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

from .batch import RunPlan, RunResult, failed_result, run_batch

MAX_BATCH = 20  # a 5 s AMM run takes about 40 ms: 20 runs per task keep the tail short
BATCHES_PER_WORKER = 4   # enough tasks for an even spread, few enough to keep overhead low


def batches(samples: list, size: int) -> list[list]:
    return [samples[i:i + size] for i in range(0, len(samples), size)]


def default_batch_size(runs: int, workers: int) -> int:
    return max(1, min(MAX_BATCH, math.ceil(runs / (BATCHES_PER_WORKER * max(1, workers)))))


def run_in_process(plan: RunPlan, samples: list, batch_size: int, progress=None) -> list[RunResult]:
    """The same batches as on Dask, one after the other, without Dask."""
    results = []
    for batch in batches(samples, batch_size):
        results += run_batch(plan, batch)
        if progress:
            progress(len(batch))
    return results


def _import_batch_code() -> None:
    import fmpy.fmi2  # noqa: F401
    from . import batch  # noqa: F401


def _identity(value):
    return value


class Cluster:
    """A Dask client on an existing scheduler, or on a LocalCluster started (and stopped) here."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None):
        from distributed import Client, LocalCluster
        self.cluster = None
        if scheduler:
            self.client = Client(scheduler, timeout="20s")
        else:
            self.cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                        processes=True, dashboard_address=":0", silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
        # every worker imports fmpy, numpy and the batch code now, not in its first batch
        self.client.run(_import_batch_code)

    @property
    def workers(self) -> int:
        return max(1, len(self.client.scheduler_info(n_workers=-1)["workers"]))

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def run_on_dask(client, plan: RunPlan, samples: list, batch_size: int, progress=None) -> list[RunResult]:
    from distributed import KilledWorker, as_completed
    token = uuid.uuid4().hex[:12]
    # one copy of the plan (with the FMU's bytes) in the graph; workers fetch it once, and
    # Dask can recompute it if the worker holding it dies
    shared = client.submit(_identity, plan, key=f"flexlink-plan-{token}", pure=False)
    pending = {client.submit(run_batch, shared, batch, key=f"flexlink-batch-{token}-{i}", pure=False): batch
               for i, batch in enumerate(batches(samples, batch_size))}
    rows: dict[int, RunResult] = {}
    queue = as_completed(list(pending))
    for future in queue:
        batch = pending.pop(future)
        try:
            results = future.result()
        except KilledWorker:
            if len(batch) > 1:
                for j, single in enumerate(batches(batch, 1)):
                    retry = client.submit(run_batch, shared, single, pure=False,
                                          key=f"flexlink-single-{token}-{single[0][0]}-{j}")
                    pending[retry] = single
                    queue.add(retry)
                continue
            results = [failed_result(plan, batch[0][0], "the worker process died running this sample "
                               "(Dask gave up after repeated crashes)", plan.start)]
        for result in results:
            rows[result.run] = result
        if progress:
            progress(len(results))
    shared.release()
    return [rows[run] for run, _ in samples]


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
