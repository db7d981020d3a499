"""Exact stepping of linear time-invariant models under a held input.

Within a co-simulation step the input is constant, so the step is exact:
x(t+h) = Phi(h) x(t) + Gamma(h) u, with [[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] h).
"""
from __future__ import annotations

import numpy as np

from .errors import StepError

# Pade(6,6) with scaling so that ||M||_1 <= 0.5: truncation error below 1e-16.
_PADE6 = (1.0, 1 / 2, 5 / 44, 1 / 66, 1 / 792, 1 / 15840, 1 / 665280)
_SCALED_NORM = 0.5


def expm(matrix: np.ndarray) -> np.ndarray:
    """Matrix exponential by Pade(6,6) approximation with scaling and squaring."""
    norm = np.linalg.norm(matrix, 1)
    squarings = max(0, int(np.ceil(np.log2(norm / _SCALED_NORM)))) if norm > 0 else 0
    scaled = matrix / 2.0**squarings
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
    exp_augmented = expm(augmented * h)
    return exp_augmented[:n, :n], exp_augmented[:n, n:]


class LinearStepper:
    """Steps x' = A x + B u exactly, caching Phi and Gamma per step size.

    The cache is small and bounded: a master with variable steps recomputes, one with a fixed
    step pays for the exponential once.
    """

    CACHE_SIZE = 32

    def __init__(self, a: np.ndarray, b: np.ndarray):
        self.a = np.asarray(a, dtype=float)
        self.b = np.asarray(b, dtype=float)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def discretise(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        cached = self._cache.get(h)
        if cached is None:
            if len(self._cache) >= self.CACHE_SIZE:
                self._cache.pop(next(iter(self._cache)))
            cached = zero_order_hold(self.a, self.b, h)
            if not (np.all(np.isfinite(cached[0])) and np.all(np.isfinite(cached[1]))):
                raise StepError(f"the transition matrix for step size {h!r} is not finite")
            self._cache[h] = cached
        return cached

    def step(self, state: np.ndarray, inputs: np.ndarray, h: float) -> np.ndarray:
        phi, gamma = self.discretise(h)
        return phi @ state + gamma @ inputs
