"""The rows of a sweep, a batch at a time: what a worker sends back, in columns.

A batch's outputs (runs x outputs x communication points) become one row per run: status,
error, the time reached and every metric, computed for the whole batch at once
(flexlink.sweep.metrics). Only the decimated trajectories of the runs kept for the envelopes
leave the worker: `kept_runs` picks them evenly over the run numbers, a fixed number whatever
the size of the sweep, so memory does not grow with the runs beyond the table itself.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .metrics import CHUNK_ROWS, L1, NAMES, trajectory_metrics

ENVELOPE_RUNS = 2000  # trajectories kept for the envelopes (every run of a smaller sweep)


def kept_runs(runs: int, count: int | None = None) -> frozenset[int]:
    """`count` (default ENVELOPE_RUNS) run numbers spread evenly over 0..runs-1 (all of them
    when runs <= count): the same set whatever the batches, workers or path."""
    count = count or ENVELOPE_RUNS
    if runs <= count:
        return frozenset(range(runs))
    return frozenset(int(i) for i in np.linspace(0, runs - 1, count).round())


def metric_columns(plan) -> list[str]:
    if hasattr(plan, "metric_names"):  # a closed-loop sweep's (flexlink.sweep.loop_batch)
        return list(plan.metric_names)
    columns = []
    for name in plan.output_names:
        has_reference = plan.reference is not None and name in plan.reference
        columns += [f"{name}.{m}" for m in NAMES + ((L1,) if has_reference else ())]
    return columns


@dataclass
class Rows:
    run: np.ndarray                  # run numbers (int64)
    status: list[str]                # "ok" or "failed"
    error: list[str]
    stopped_at: np.ndarray           # time reached (s): the stop time when the run completed
    metrics: np.ndarray              # runs x metric_columns(plan); NaN in a failed run
    trajectories: dict[int, np.ndarray] = field(default_factory=dict)  # kept run -> points x outputs

    def __len__(self) -> int:
        return len(self.run)

    # A batch's rows travel from a worker as one pickle: its kept trajectories stacked in one
    # array (one buffer to copy and send) instead of a dict of small arrays (one pickled
    # object and one frame of Dask's message each, about 200 in an SLFM batch). The values,
    # their run numbers and their order are the same on arrival.
    def __getstate__(self):
        state = dict(self.__dict__)
        runs = list(self.trajectories)
        state["trajectories"] = (np.array(runs, dtype=np.int64),
                                 np.stack([self.trajectories[r] for r in runs]) if runs else None)
        return state

    def __setstate__(self, state):
        runs, stacked = state.pop("trajectories")
        self.__dict__.update(state)
        self.trajectories = dict(zip(runs.tolist(), stacked)) if len(runs) else {}


def batch_rows(plan, runs: list[int], y: np.ndarray, failures: dict[int, tuple[str, float]]) -> Rows:
    """Rows of a batch from its outputs y (runs x outputs x points) and the runs that failed
    (index in the batch -> error text, time reached). A run with a non-finite output fails
    at its first such sample."""
    times = plan.times()
    failures = dict(failures)
    finite = np.isfinite(y).all(axis=(1, 2))
    for i in np.flatnonzero(~finite):
        if i not in failures:
            k, j = np.argwhere(~np.isfinite(y[i].T))[0]
            failures[int(i)] = (f"non-finite {plan.output_names[j]} = {y[i, j, k]} at t = {times[k]:.6g} s",
                                float(times[k]))
    ok = np.array([i not in failures for i in range(len(runs))], dtype=bool)
    metrics = np.full((len(runs), len(metric_columns(plan))), math.nan)
    for first in range(0, len(runs), CHUNK_ROWS):
        chunk = np.flatnonzero(ok[first:first + CHUNK_ROWS]) + first
        if len(chunk):
            metrics[chunk] = _metrics(plan, times, y[chunk])
    points = len(range(0, plan.steps + 1, plan.trajectory_every))
    trajectories = {run: (y[i, :, ::plan.trajectory_every].T.copy() if ok[i]
                          else np.full((points, len(plan.output_names)), math.nan))
                    for i, run in enumerate(runs) if run in plan.kept_runs}
    stop = float(times[-1])
    return Rows(np.asarray(runs, dtype=np.int64), ["ok" if o else "failed" for o in ok],
                [failures[i][0] if i in failures else "" for i in range(len(runs))],
                np.array([failures[i][1] if i in failures else stop for i in range(len(runs))]),
                metrics, trajectories)


def _metrics(plan, times: np.ndarray, y: np.ndarray) -> np.ndarray:
    """runs x metric_columns(plan) of finished runs' outputs y (runs x outputs x points)."""
    columns = []
    for j, name in enumerate(plan.output_names):
        reference = plan.reference.get(name) if plan.reference else None
        columns += trajectory_metrics(times, y[:, j, :], plan.settling_bands[j], reference).values()
    return np.column_stack(columns)


def failed_rows(plan, run: int, message: str, time: float) -> Rows:
    points = len(range(0, plan.steps + 1, plan.trajectory_every))
    shape = (points, len(plan.output_names))
    return Rows(np.array([run], dtype=np.int64), ["failed"], [message], np.array([float(time)]),
                np.full((1, len(metric_columns(plan))), math.nan),
                {run: np.full(shape, math.nan)} if run in plan.kept_runs else {})


def concatenated(parts: list[Rows]) -> Rows:
    """One Rows of many, in their order."""
    trajectories = {}
    for part in parts:
        trajectories.update(part.trajectories)
    return Rows(np.concatenate([p.run for p in parts]), [s for p in parts for s in p.status],
                [e for p in parts for e in p.error], np.concatenate([p.stopped_at for p in parts]),
                np.concatenate([p.metrics for p in parts]), trajectories)


def joined(parts: list[Rows]) -> Rows:
    """One Rows of many, ordered by run number."""
    if not parts:
        raise ValueError("no rows")
    rows = concatenated(parts)
    order = np.argsort(rows.run, kind="stable")
    return Rows(rows.run[order], [rows.status[i] for i in order], [rows.error[i] for i in order],
                rows.stopped_at[order], rows.metrics[order], rows.trajectories)
