"""Exact stepping of linear time-invariant models under a held input.

Within a co-simulation step the input is constant, so the step is exact:
x(t+h) = Phi(h) x(t) + Gamma(h) u, with [[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] h).
"""
from __future__ import annotations

import math

import numpy as np

from .errors import StepError, number_text

# Pade(6,6) with scaling so that ||M||_1 <= 0.5: truncation error below 1e-16.
_PADE6 = (1.0, 1 / 2, 5 / 44, 1 / 66, 1 / 792, 1 / 15840, 1 / 665280)
_SCALED_NORM = 0.5


def expm(matrix: np.ndarray) -> np.ndarray:
    """Matrix exponential by Pade(6,6) approximation with scaling and squaring."""
    norm = float(np.linalg.norm(matrix, 1))
    if not math.isfinite(norm):  # the caller finds the result not finite and refuses
        return np.full(matrix.shape, math.nan)
    # log2(norm) - log2(0.5), not log2(norm / 0.5): the quotient overflows for norms past
    # 2^1023, and ldexp scales without forming 2^squarings, which overflows past 2^1023
    squarings = max(0, math.ceil(math.log2(norm) - math.log2(_SCALED_NORM))) if norm > 0 else 0
    scaled = np.ldexp(matrix, -squarings)
    identity = np.eye(matrix.shape[0])
    power = identity
    numerator = _PADE6[0] * identity
    denominator = _PADE6[0] * identity
    for k, coefficient in enumerate(_PADE6[1:], start=1):
        power = power @ scaled
        numerator = numerator + coefficient * power
        denominator = denominator + (-1) ** k * coefficient * power
    result = np.linalg.solve(denominator, numerator)
    for _ in range(squarings):
        result = result @ result
    return result


def zero_order_hold(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Phi(h) and Gamma(h) of x' = A x + B u with u held over [t, t+h]."""
    n, m = b.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n] = a
    augmented[:n, n:] = b
    with np.errstate(over="ignore"):  # a product past the double range: expm gives NaN
        exp_augmented = expm(augmented * h)
    return exp_augmented[:n, :n], exp_augmented[:n, n:]


class LinearStepper:
    """Steps x' = A x + B u exactly, caching [Phi Gamma] per step size.

    The cache is small and bounded: a master with variable steps recomputes, one with a fixed
    step pays for the exponential once. The last step size is checked first because doStep
    is the hot path and a fixed step is the common case.
    """

    CACHE_SIZE = 32

    def __init__(self, a: np.ndarray, b: np.ndarray):
        self.a = np.asarray(a, dtype=float)
        self.b = np.asarray(b, dtype=float)
        self._cache: dict[float, np.ndarray] = {}
        self._last_h = None
        self._last_transition = None

    def transition(self, h: float) -> np.ndarray:
        """[Phi(h) Gamma(h)], the map from (x, u) to x(t+h)."""
        transition = self._cache.get(h)
        if transition is None:
            if len(self._cache) >= self.CACHE_SIZE:
                self._cache.pop(next(iter(self._cache)))
            phi, gamma = zero_order_hold(self.a, self.b, h)
            if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(gamma))):
                raise StepError(f"the transition matrix for step size {number_text(h)} is not finite")
            transition = self._cache[h] = np.hstack((phi, gamma))
        self._last_h, self._last_transition = h, transition
        return transition

    def step(self, state: np.ndarray, inputs: np.ndarray, h: float) -> np.ndarray:
        transition = self._last_transition if h == self._last_h else self.transition(h)
        return transition.dot(np.concatenate((state, inputs)))
