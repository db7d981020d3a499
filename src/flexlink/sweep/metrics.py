"""The built-in metrics of one output's trajectory y(t) on the communication grid.

`trajectory_metrics` is their one definition, over many runs at once (one row of y per run);
`output_metrics` is the same for one run. A row's metrics do not depend on the other rows of
its batch: every reduction runs along a row of a C-contiguous array, which numpy sums
pairwise row by row, so the fast and the general path and every batch size give the same
bits.
"""
from __future__ import annotations

import numpy as np

from ..inputs.signals import reference_at

NAMES = ("max", "min", "final", "rms", "peak_time", "settling_time")
L1 = "l1_error"


SETTLED_FRACTION = 0.1  # a run has settled when y stays in the band over at least its last 10 %


def settling_times(t: np.ndarray, y: np.ndarray, band_fraction: float) -> np.ndarray:
    """Per row: the first time from which y stays within band_fraction * (max y - min y) of
    its final value until the end; NaN (not settled) when that leaves less than the last 10 %
    of the run (a square wave that never settles would otherwise "settle" just before its end)."""
    band = band_fraction * (np.max(y, axis=1) - np.min(y, axis=1))
    outside = np.abs(y - y[:, -1:]) > band[:, None]
    last = y.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1)  # the last sample outside
    settled = np.where(outside.any(axis=1), t[np.minimum(last + 1, len(t) - 1)], t[0])
    return np.where(t[-1] - settled >= SETTLED_FRACTION * (t[-1] - t[0]), settled, np.nan)


def trajectory_metrics(t: np.ndarray, y: np.ndarray, band_fraction: float,
                       reference: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """Per row of y (runs x len(t)): max, min, final value, RMS (sqrt of the mean of y^2 over
    the samples), peak time (where |y| is largest, the first such sample), settling time, and
    with a reference the L1 norm of the error, sum_k |y_k - y_ref(t_k)| (the thesis's Table
    2.3 norm)."""
    y = np.ascontiguousarray(y, dtype=float)
    values = {"max": np.max(y, axis=1), "min": np.min(y, axis=1), "final": y[:, -1].copy(),
              "rms": np.sqrt(np.mean(y * y, axis=1)), "peak_time": t[np.argmax(np.abs(y), axis=1)],
              "settling_time": settling_times(t, y, band_fraction)}
    if reference is not None:
        values[L1] = np.sum(np.abs(y - reference_at(t, *reference)), axis=1)
    return values


def output_metrics(t: np.ndarray, y: np.ndarray, band_fraction: float,
                   reference: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, float]:
    """trajectory_metrics of one run's y."""
    return {name: float(v[0]) for name, v in trajectory_metrics(t, y[None, :], band_fraction, reference).items()}
