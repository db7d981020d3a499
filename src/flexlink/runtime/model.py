"""What every model offers the FMU layers, and the shared linear-model implementation."""
from __future__ import annotations

import math

import numpy as np

from .errors import NOT_FINITE, SINGULAR_INERTIA, ParameterError, StepError, non_finite_initial, number_text
from .interface import ModelInterface
from .linear import LinearStepper


MEMORY_FIELD = "next_internal_step (the integrator's memory)"


class Model:
    """A model built from a full set of parameter values (SI, by interface name).

    The constructor validates the parameters and raises ParameterError. `step` is pure: it
    returns the new state and leaves its argument alone, so a failed step loses nothing.
    `observed(state)` gives the values of the interface's outputs and locals, in
    interface order (`observed_names`).
    """

    interface: ModelInterface

    def __init__(self, parameters: dict[str, float], tolerance: float | None = None):
        reason = self._set_up(parameters, tolerance)
        if reason is not None:
            name = self._culprit()
            raise ParameterError(name, self.parameters[name], reason)

    def _set_up(self, parameters, tolerance) -> str | None:
        """Checks the parameters' rules and the model's own checks (ParameterError), then
        prepares the numerics; returns why the model is unusable, or None."""
        self.parameters = dict(parameters)
        self.tolerance = tolerance
        self.interface.check(self.parameters)
        self.validate()
        try:
            with np.errstate(all="ignore"):
                reason = self.prepare()
                if reason is None:
                    observed = self.observed(self.initial_state())
        except np.linalg.LinAlgError:
            return SINGULAR_INERTIA
        except ArithmeticError:  # Python floats raise on overflow and division by zero
            return NOT_FINITE
        if reason is not None:
            return reason
        for name, value in zip(self.observed_names(), observed):
            if not math.isfinite(value):
                return non_finite_initial(name)
        return None

    def _culprit(self) -> str:
        """The parameter to name for an unusable model: the first (by value reference) whose
        default alone makes it usable, else the first that differs from its default (the
        native framework's choice too)."""
        defaults = {v.name: v.start for v in sorted(self.interface.parameters, key=lambda v: v.value_reference)}
        changed = [name for name, start in defaults.items() if self.parameters[name] != start]
        for name in changed:
            trial = object.__new__(type(self))
            try:
                if trial._set_up(self.parameters | {name: defaults[name]}, self.tolerance) is None:
                    return name
            except ParameterError:
                pass
        return changed[0] if changed else next(iter(defaults))

    def validate(self) -> None:
        """Checks beyond each parameter's own rule; raises ParameterError."""

    def prepare(self) -> str | None:
        """Builds the numerics from the parameters; returns why they are unusable, or None."""
        raise NotImplementedError

    @classmethod
    def observed_names(cls) -> list[str]:
        return [v.name for v in cls.interface.variables if v.causality in ("output", "local")]

    def initial_state(self) -> np.ndarray:
        """Each state's start parameter (`<state>_start`), in the order of state_names()."""
        return np.array([self.parameters[f"{name}_start"] for name in self.state_names()], dtype=float)

    def step(self, state: np.ndarray, inputs: np.ndarray, h: float) -> np.ndarray:
        raise NotImplementedError

    def observed(self, state: np.ndarray) -> list[float]:
        raise NotImplementedError

    # Integrator memory that a rollback must restore (the AMM's last accepted substep).
    def get_memory(self) -> list[float]:
        return []

    def set_memory(self, memory: list[float]) -> None:
        pass

    # --- a saved state from outside: every field checked, in the native FMUs' words -----

    def state_names(self) -> list[str]:
        """The interface names of the entries of `initial_state()`."""
        return list(self.interface.states)

    def memory_problem(self, memory: list[float]) -> str | None:
        return None if not memory else "must be empty: this model keeps no integrator memory"

    def saved_state_problem(self, state, memory) -> str | None:
        """Why a saved (state, memory) cannot be taken over by this model, or None; the
        words of the native FMUs' state check (state.c)."""
        names = self.state_names()
        if len(state) != len(names):
            return f"field model state count = {len(state)} is invalid: does not fit the saved parameters"
        for name, value in zip(names, state):
            if not math.isfinite(value):
                return f"field {name} = {number_text(value)} is invalid: must be a finite number"
        problem = self.memory_problem(memory)
        if problem is not None:
            return f"field {MEMORY_FIELD} = {number_text(memory[0])} is invalid: {problem}"
        with np.errstate(all="ignore"):
            observed = self.observed(np.asarray(state, dtype=float))
        for name, value in zip(self.observed_names(), observed):
            if not math.isfinite(value):
                return (f"field {name} = {number_text(value)} is invalid: the saved model state "
                        "gives a non-finite value")
        return None


class LinearModel(Model):
    """x' = A x + B u with the states as outputs; subclasses supply `state_space()`."""

    def prepare(self):
        self.a, self.b = self.state_space()
        if not (np.isfinite(self.a).all() and np.isfinite(self.b).all()):
            return NOT_FINITE
        self.stepper = LinearStepper(self.a, self.b)
        try:  # the default step: a model whose every step would fail is refused now
            self.stepper.transition(self.interface.default_step_size)
        except StepError:
            return NOT_FINITE
        return None

    def state_space(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def step(self, state, inputs, h):
        return self.stepper.step(state, inputs, h)

    def observed(self, state):
        return state.tolist()
