"""Embedded Dormand-Prince 5(4) integration with error control (pure numpy, reusable).

`integrate` advances y' = f(y) (autonomous: inputs are held over a co-simulation step) from
0 to `span`, taking as many internal steps as the tolerance needs and landing exactly on
`span`. Local extrapolation: the 5th-order solution is propagated, the 4th-order one only
estimates the error (Hairer, Norsett and Wanner, Solving ODEs I, section II.4 and II.5).

Error norm: the root mean square of e_i / (atol_i + rtol max(|y_i|, |y_new_i|)); a step is
accepted when it is at most 1. Step-size controller: h_new = h min(5, max(0.2,
0.9 err^(-1/5))), no growth right after a rejection. The span left is cut into equal steps
no longer than the wanted one (ceil(left / h_new) of them), not into wanted steps and a
short remainder: a co-simulation step of 1 ms that needs steps of 0.4 ms takes three of
0.33 ms, where wanted steps land on the end with a short one, whose optimistic estimate
then makes the first trial of the next span fail (a quarter of all trials were rejected
so in a closed loop whose torque changes at every communication point). A failed trial counts as a rejection
with a step ten times smaller: one that gives a non-finite value, or one where f raises
StageFailure (the model cannot be evaluated at a stage, e.g. its inertia matrix is not
positive definite there). A trial that leaves the valid region is thus retried closer to
the last accepted state, as a standard integrator with step rejection does.

Failures raise IntegrationError with the cause (step size below `h_min`, or more than
`max_steps` attempted steps, accepted plus rejected), the last accepted state and the reason
the last failed trial gave. Neither the step size passed in as memory nor the first guess is
used below `h_min`.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

# Butcher tableau of DOPRI5 (Dormand and Prince 1980).
A = np.array([
    [0, 0, 0, 0, 0, 0],
    [1 / 5, 0, 0, 0, 0, 0],
    [3 / 40, 9 / 40, 0, 0, 0, 0],
    [44 / 45, -56 / 15, 32 / 9, 0, 0, 0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0],
])
B5 = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
# error weights b5 - b4, including the FSAL stage k7 = f(y_new)
E = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])

# One matrix of every combination a step forms from the state and its seven stages, stacked
# as the rows (y, k1, ..., k7) of an 8 x n array: row s (1-5) gives the argument of stage
# s + 1, row 6 the 5th-order solution, row 7 the error estimate. `combination(h)` is
# h * STAGES + CARRY: the state enters rows 1-6 with weight 1 and the stages with h times
# the tableau. Rows are zero beyond the stages they use, so they may be applied while the
# later rows of the array are still zero.
STAGES = np.zeros((8, 8))
STAGES[1:6, 1:7] = A[1:6]
STAGES[6, 1:7] = B5
STAGES[7, 1:] = E
CARRY = np.zeros((8, 8))
CARRY[1:7, 0] = 1.0

SAFETY = 0.9
FACTOR_MIN = 0.2
FACTOR_MAX = 5.0
ORDER_EXPONENT = -1.0 / 5.0
FAILED_TRIAL_FACTOR = 0.1


class StageFailure(ArithmeticError):
    """Raised by f: it cannot be evaluated at this (trial) state; the message says why."""


class IntegrationError(RuntimeError):
    """The integrator could not reach the end of the span; the message says why.

    `y` is the last accepted state, and `last_failure` the reason of the last trial rejected
    because f failed or gave non-finite values (None if there was none)."""

    def __init__(self, message: str, *, y: np.ndarray, last_failure: str | None = None):
        super().__init__(message)
        self.y, self.last_failure = y, last_failure


class Result(NamedTuple):
    y: np.ndarray          # solution at the end of the span
    f_end: np.ndarray      # f(y) at the end (first stage of a following step)
    next_step: float       # step size to try next: the integrator's memory
    accepted: int
    rejected: int


def error_norm(error: np.ndarray, y: np.ndarray, y_new: np.ndarray, rtol: float,
               atol: np.ndarray) -> float:
    scaled = error / (atol + rtol * np.maximum(np.abs(y), np.abs(y_new)))
    return math.sqrt(float(scaled.dot(scaled)) / scaled.size)


_combinations: dict[float, list[np.ndarray]] = {}


def combinations(h: float) -> list[np.ndarray]:
    """The rows of h * STAGES + CARRY, kept for the last few step sizes (a co-simulation
    step of a fixed size mostly takes one internal step of that same size)."""
    rows = _combinations.get(h)
    if rows is None:
        if len(_combinations) >= 8:
            _combinations.clear()
        rows = _combinations[h] = list(h * STAGES + CARRY)
    return rows


def dopri_step(f, y: np.ndarray, k1: np.ndarray, h: float):
    """One DOPRI5 step of size h: (y_new, f(y_new), error estimate)."""
    k = np.zeros((8, y.size))  # (y, k1, ..., k7)
    k[0] = y
    k[1] = k1
    _, c1, c2, c3, c4, c5, c_new, c_error = combinations(h)
    # ndarray.dot, not @: at these sizes the matmul ufunc's dispatch costs more than the
    # product (about 40 % of a step's time outside f)
    k[2] = f(c1.dot(k))
    k[3] = f(c2.dot(k))
    k[4] = f(c3.dot(k))
    k[5] = f(c4.dot(k))
    k[6] = f(c5.dot(k))
    y_new = c_new.dot(k)
    k[7] = f(y_new)
    return y_new, k[7], c_error.dot(k)


def initial_step(f0: np.ndarray, y: np.ndarray, rtol: float, atol: np.ndarray,
                 span: float) -> float:
    """A first guess when no memory exists (Hairer's h0 = 0.01 ||y|| / ||f||, capped)."""
    scale = atol + rtol * np.abs(y)
    with np.errstate(all="ignore"):
        d0 = math.sqrt(float(np.mean((y / scale) ** 2)))
        d1 = math.sqrt(float(np.mean((f0 / scale) ** 2)))
    h = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    return min(h, span) if math.isfinite(h) else span


def integrate(f, y0: np.ndarray, span: float, *, rtol: float, atol: np.ndarray,
              h_start: float | None, h_min: float, max_steps: int,
              f0: np.ndarray | None = None) -> Result:
    """Integrate y' = f(y) from 0 to span. `h_start` is the memory of the previous call
    (None for the first); `f0` may pass f(y0) if the caller knows it (FSAL). f takes an
    array and may return an array or a sequence of floats (stored into an array at once)."""
    y = y0
    if f0 is None:
        try:
            f0 = np.asarray(f(y), dtype=float)
        except StageFailure as error:
            raise IntegrationError(f"the right-hand side cannot be evaluated at the start of "
                                   f"the step: {error}", y=y, last_failure=str(error)) from None
    k1 = f0
    h_wanted = max(h_start if h_start else initial_step(k1, y, rtol, atol, span), h_min)
    with np.errstate(all="ignore"):  # a diverging trial is rejected below, not warned about
        return _integrate(f, y, k1, h_wanted, span, rtol, atol, h_min, max_steps)


def _integrate(f, y, k1, h_wanted, span, rtol, atol, h_min, max_steps) -> Result:
    t = 0.0
    accepted = rejected = failed = 0
    just_rejected = False
    last_failure = None
    while True:
        remaining = span - t
        last = h_wanted >= remaining * (1.0 - 1e-12)
        if last:
            h = remaining
        else:  # equal steps; a count beyond the float range (1e308 s at 1e-6) keeps the wanted one
            steps_left = remaining / h_wanted * (1.0 - 1e-12)
            h = remaining / math.ceil(steps_left) if math.isfinite(steps_left) else h_wanted
        if h < h_min or accepted + rejected >= max_steps:
            cause = (f"step size {h:.3g} s fell below the minimum {h_min:.3g} s" if h < h_min
                     else f"more than {max_steps} internal steps were needed")
            if failed:
                cause += f" ({failed} trials failed, the last because {last_failure})"
            raise IntegrationError(f"{cause} at {t:.6g} s into the step", y=y, last_failure=last_failure)
        try:
            y_new, k_new, error = dopri_step(f, y, k1, h)
            err = error_norm(error, y, y_new, rtol, atol)
            # NaN and inf propagate into the sum (only a sum beyond 1e308 is a false alarm)
            failure = (None if math.isfinite(err) and math.isfinite(float(y_new.sum()))
                       else "a trial stage was not finite")
        except StageFailure as stage_error:
            failure = str(stage_error)
        if failure is not None:
            rejected += 1
            failed += 1
            last_failure = failure
            just_rejected = True
            h_wanted = FAILED_TRIAL_FACTOR * h
            continue
        factor = SAFETY * err ** ORDER_EXPONENT if err > 0.0 else FACTOR_MAX
        if err <= 1.0:
            accepted += 1
            factor = min(FACTOR_MAX, max(FACTOR_MIN, factor))
            if just_rejected:
                factor = min(1.0, factor)
            just_rejected = False
            y, k1, t = y_new, k_new, t + h
            # a step shortened to land on the span end says little about the next one
            h_next = max(h * factor, h_wanted) if last else h * factor
            if last:
                return Result(y, k1, h_next, accepted, rejected)
            h_wanted = h_next
        else:
            rejected += 1
            just_rejected = True
            h_wanted = h * max(FACTOR_MIN, factor)
