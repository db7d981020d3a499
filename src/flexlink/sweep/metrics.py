"""The built-in metrics of one output's trajectory y(t) on the communication grid."""
from __future__ import annotations

import numpy as np

from ..inputs.signals import reference_at

NAMES = ("max", "min", "final", "rms", "peak_time", "settling_time")
L1 = "l1_error"


SETTLED_FRACTION = 0.1  # a run has settled when y stays in the band over at least its last 10 %


def settling_time(t: np.ndarray, y: np.ndarray, band_fraction: float) -> float:
    """The first time from which y stays within band_fraction * (max y - min y) of its final
    value until the end; NaN (not settled) when that leaves less than the last 10 % of the run
    (a square wave that never settles would otherwise "settle" just before its end)."""
    band = band_fraction * (np.max(y) - np.min(y))
    outside = np.flatnonzero(np.abs(y - y[-1]) > band)
    settled = float(t[0]) if len(outside) == 0 else float(t[outside[-1] + 1])
    return settled if t[-1] - settled >= SETTLED_FRACTION * (t[-1] - t[0]) else float("nan")


def output_metrics(t: np.ndarray, y: np.ndarray, band_fraction: float,
                   reference: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, float]:
    """max, min, final value, RMS (sqrt of the mean of y^2 over the samples), peak time (where
    |y| is largest, the first such sample), settling time, and with a reference the L1 norm of
    the error, sum_k |y_k - y_ref(t_k)| (the thesis's Table 2.3 norm)."""
    values = {"max": float(np.max(y)), "min": float(np.min(y)), "final": float(y[-1]),
              "rms": float(np.sqrt(np.mean(y * y))), "peak_time": float(t[int(np.argmax(np.abs(y)))]),
              "settling_time": settling_time(t, y, band_fraction)}
    if reference is not None:
        values[L1] = float(np.sum(np.abs(y - reference_at(t, *reference))))
    return values
