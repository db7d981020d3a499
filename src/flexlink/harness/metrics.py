"""Error metrics of one output against its reference, and the pass decision."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..inputs.signals import reference_at
from .scenario import Tolerance


@dataclass(frozen=True)
class OutputMetrics:
    name: str
    max_abs: float          # max |y - y_ref| (SI)
    time_of_max: float      # where it occurs (s)
    max_rel_range: float    # max_abs / (max y_ref - min y_ref)
    rms: float              # sqrt(mean(e^2))
    l1: float               # sum |e_k| over the samples: ||e||_1 of the thesis's Table 2.3
    tube_fraction: float    # fraction of samples outside fmpy's validate_signal tube
    passed: bool
    reasons: tuple[str, ...]


def tube_fraction(t, y, t_ref, y_ref) -> float:
    from fmpy.util import validate_signal
    # validate_signal nudges repeated reference times in place: give it a copy
    *_, outside = validate_signal(t=t, y=y, t_ref=np.array(t_ref, dtype=float), y_ref=y_ref)
    return float(np.count_nonzero(outside)) / len(t)


def compare(name: str, t, y, t_ref, y_ref, tolerance: Tolerance) -> OutputMetrics:
    inside = (t >= t_ref[0]) & (t <= t_ref[-1])
    t, y = t[inside], y[inside]
    error = y - reference_at(t, t_ref, y_ref)
    if not np.all(np.isfinite(error)):
        return _non_finite(name, t, error)
    k = int(np.argmax(np.abs(error)))
    max_abs = float(abs(error[k]))
    span = float(np.max(y_ref) - np.min(y_ref))
    rel = max_abs / span if span > 0 else (0.0 if max_abs == 0 else float("inf"))
    tube = tube_fraction(t, y, t_ref, y_ref)
    reasons = _violations(max_abs, rel, tube, tolerance)
    return OutputMetrics(name, max_abs, float(t[k]), rel, float(np.sqrt(np.mean(error**2))),
                         float(np.sum(np.abs(error))), tube, not reasons, tuple(reasons))


def margin(metrics: OutputMetrics, tolerance: Tolerance) -> float:
    """How close an output came to its bounds: the largest error / bound over the criteria
    checked (below 1 passes)."""
    ratios = [metrics.max_abs / tolerance.max_abs if tolerance.max_abs is not None else 0.0,
              metrics.max_rel_range / tolerance.max_rel_range if tolerance.max_rel_range is not None else 0.0]
    if tolerance.max_tube_fraction > 0:
        ratios.append(metrics.tube_fraction / tolerance.max_tube_fraction)
    elif metrics.tube_fraction > 0:
        ratios.append(float("inf"))
    return max(ratios)


def _violations(max_abs, rel, tube, tolerance: Tolerance) -> list[str]:
    reasons = []
    if tolerance.max_abs is not None and max_abs > tolerance.max_abs:
        reasons.append(f"max |error| {max_abs:.3g} > {tolerance.max_abs:g}")
    if tolerance.max_rel_range is not None and rel > tolerance.max_rel_range:
        reasons.append(f"max |error| / range {rel:.3g} > {tolerance.max_rel_range:g}")
    if tube > tolerance.max_tube_fraction:
        reasons.append(f"{tube:.1%} of samples outside the tube > {tolerance.max_tube_fraction:.1%}")
    return reasons


def _non_finite(name, t, error) -> OutputMetrics:
    k = int(np.flatnonzero(~np.isfinite(error))[0])
    nan = float("nan")
    return OutputMetrics(name, float("inf"), float(t[k]), float("inf"), nan, nan, 1.0, False,
                         (f"non-finite value at t = {t[k]:g} s",))
