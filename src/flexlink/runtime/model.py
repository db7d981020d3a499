"""What every model offers the FMU layers, and the shared linear-model implementation."""
from __future__ import annotations

import numpy as np

from .interface import ModelInterface
from .linear import LinearStepper


class Model:
    """A model built from a full set of parameter values (SI, by interface name).

    The constructor validates the parameters and raises ParameterError. `step` is pure: it
    returns the new state and leaves its argument alone, so a failed step loses nothing.
    `observed(state)` gives the values of the interface's outputs and locals, in
    interface order (`observed_names`).
    """

    interface: ModelInterface

    def __init__(self, parameters: dict[str, float], tolerance: float | None = None):
        self.parameters = dict(parameters)
        self.tolerance = tolerance

    @classmethod
    def observed_names(cls) -> list[str]:
        return [v.name for v in cls.interface.variables if v.causality in ("output", "local")]

    def initial_state(self) -> np.ndarray:
        raise NotImplementedError

    def step(self, state: np.ndarray, inputs: np.ndarray, h: float) -> np.ndarray:
        raise NotImplementedError

    def observed(self, state: np.ndarray) -> list[float]:
        raise NotImplementedError

    # Integrator memory that a rollback must restore (the AMM's last accepted substep).
    def get_memory(self) -> list[float]:
        return []

    def set_memory(self, memory: list[float]) -> None:
        pass


class LinearModel(Model):
    """x' = A x + B u with the states as outputs; subclasses supply `state_space()`."""

    def __init__(self, parameters, tolerance=None):
        super().__init__(parameters, tolerance)
        self.interface.check(self.parameters)
        self.a, self.b = self.state_space()
        self.stepper = LinearStepper(self.a, self.b)

    def state_space(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def initial_state(self):
        return np.array([self.parameters[name] for name in self.interface.state_starts], dtype=float)

    def step(self, state, inputs, h):
        return self.stepper.step(state, inputs, h)

    def observed(self, state):
        return state.tolist()
