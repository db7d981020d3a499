"""The behaviour behind every flexlink pythonfmu FMU.

Two pythonfmu 0.7.0 facts shape this module:
- Any Python exception becomes fmi2Fatal, and the instance's later fmi2FreeInstance then
  crashes the host (the wrapper releases its Python objects twice). So nothing here
  raises: every error is logged and reported by the next fmi2DoStep as fmi2Discard, with
  the state kept at its last good value. exitInitializationMode cannot return an error at
  all (the wrapper ignores the result), so rejected parameters surface at the first doStep.
- A slave class that inherits from, or borrows methods of, another module crashes the host
  on a second fmi2Instantiate. So each FMU's script (generated from fmus/slave.py.in)
  defines its own Fmi2Slave subclass that only delegates to a SlaveCore.
"""
from __future__ import annotations

import json
import math

import numpy as np
from pythonfmu.enums import Fmi2Status

from .errors import ParameterError, StepError
from .model import Model

# A master's time may differ from ours by accumulated rounding; more than this is a mismatch.
TIME_TOLERANCE = 1e-9
SAVED_KEYS = ("model", "values", "state", "time", "initialized", "memory")


class SlaveCore:
    def __init__(self, slave, model_class: type[Model]):
        self.slave = slave
        self.model_class = model_class
        self.interface = model_class.interface
        self._by_reference = {v.value_reference: v for v in self.interface.variables}
        self._values = {v.name: float(v.start) for v in self.interface.variables
                        if v.start is not None}
        self._observed = model_class.observed_names()
        self._input_names = [v.name for v in self.interface.inputs]
        self._model: Model | None = None
        self._time = 0.0
        self._tolerance = None
        self._error: str | None = None  # reported by the next doStep
        default_model = self._build_model()
        self._state = default_model.initial_state()
        self._publish(default_model)

    # --- errors ----------------------------------------------------------------------

    def _fail(self, message: str) -> None:
        self._error = message
        self.slave.log(message, Fmi2Status.error)

    def _take_error(self) -> str | None:
        message, self._error = self._error, None
        return message

    # --- get and set -----------------------------------------------------------------

    def _variable(self, reference, type_name):
        variable = self._by_reference.get(reference)
        if variable is None:
            self._fail(f"unknown value reference {reference}")
        elif variable.type != type_name:
            self._fail(f"{variable.name} (value reference {reference}) is a {variable.type}, "
                       f"not a {type_name}")
            variable = None
        return variable

    def get(self, references, type_name):
        values = []
        for reference in references:
            variable = self._variable(reference, type_name)
            value = self._values[variable.name] if variable else 0.0
            values.append(int(value) if type_name == "Integer" else float(value))
        return values

    def set(self, references, values, type_name):
        for reference, value in zip(references, values):
            variable = self._variable(reference, type_name)
            if variable is not None:
                self._set(variable, float(value))

    def _set(self, variable, value: float):
        current = self._values.get(variable.name)
        if variable.causality in ("output", "local"):
            self._fail(f"{variable.name} is an {variable.causality} and cannot be set")
        elif variable.causality == "parameter" and self._model is not None:
            self._fail(f"parameter {variable.name} is fixed after initialisation; the value "
                       f"{value!r} was ignored")
        elif not math.isfinite(value):
            self._fail(f"{variable.causality} {variable.name} = {value!r} is not finite; it "
                       f"keeps its last good value {current!r}")
        else:
            self._values[variable.name] = value

    # --- model lifecycle -------------------------------------------------------------

    def _build_model(self) -> Model:
        parameters = {v.name: self._values[v.name] for v in self.interface.parameters}
        return self.model_class(parameters, tolerance=self._tolerance)

    def _publish(self, model: Model):
        for name, value in zip(self._observed, model.observed(self._state)):
            self._values[name] = value

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._time = float(start_time)
        self._tolerance = tolerance if tolerance and tolerance > 0 else None

    def exit_initialization_mode(self):
        try:
            model = self._build_model()
        except ParameterError as error:
            self._fail(f"exitInitializationMode rejected the parameters: {error}")
            return
        self._model = model
        self._state = model.initial_state()
        self._publish(model)

    def do_step(self, current_time, step_size) -> bool:
        problem = self._take_error() or self._check_step(current_time, step_size)
        if problem:
            self.slave.log(f"doStep at t = {current_time!r} refused: {problem}", Fmi2Status.error)
            return False
        inputs = np.array([self._values[name] for name in self._input_names])
        try:
            state = self._model.step(self._state, inputs, step_size)
        except StepError as error:
            self.slave.log(f"step at t = {current_time!r} with h = {step_size!r} failed: "
                           f"{error}", Fmi2Status.error)
            return False
        if not math.isfinite(state.sum()):  # NaN and inf propagate into the sum
            self.slave.log(f"step at t = {current_time!r} gave a non-finite state; kept the "
                           "last good one", Fmi2Status.error)
            return False
        self._state = state
        self._time = current_time + step_size
        self._publish(self._model)
        return True

    def _check_step(self, current_time, step_size) -> str | None:
        if self._model is None:
            return "the FMU has not been initialised (no successful exitInitializationMode)"
        if not (math.isfinite(step_size) and step_size > 0):
            return f"communication step size {step_size!r} must be positive and finite"
        if not math.isfinite(current_time) or abs(current_time - self._time) > TIME_TOLERANCE * max(
                1.0, abs(self._time)):
            return (f"currentCommunicationPoint {current_time!r} does not match the FMU time "
                    f"{self._time!r}")
        return None

    # --- FMU state: everything, so a rollback replays bit-identically ------------------

    def get_fmu_state(self) -> dict:
        return {
            "model": self.interface.model_identifier,
            "values": dict(self._values),
            "state": self._state.tolist(),
            "time": self._time,
            "initialized": self._model is not None,
            "memory": self._model.get_memory() if self._model is not None else [],
        }

    def set_fmu_state(self, saved) -> None:
        problem = self._saved_state_problem(saved)
        model = None
        if problem is None and saved["initialized"]:
            try:
                model = self._model_for(saved["values"])
            except ParameterError as error:
                problem = f"its parameters are invalid: {error}"
        if model is not None and len(saved["state"]) != len(model.initial_state()):
            problem = f"its state does not have the model's {len(model.initial_state())} entries"
        if problem is not None:
            self._fail(f"cannot restore the FMU state into {self.interface.model_identifier}: "
                       f"{problem}; the state is unchanged")
            return
        self._values = dict(saved["values"])
        self._time = float(saved["time"])
        self._state = np.array(saved["state"], dtype=float)
        self._model = model
        if model is not None:
            model.set_memory(list(saved["memory"]))

    def _model_for(self, values: dict) -> Model:
        """The running model if it has these parameters, else one built from them (a state
        serialised by another instance may carry other parameter values)."""
        parameters = {v.name: values[v.name] for v in self.interface.parameters}
        if self._model is not None and self._model.parameters == parameters:
            return self._model
        return self.model_class(parameters, self._tolerance)

    def _saved_state_problem(self, saved) -> str | None:
        """Why `saved` is not a state of this model, or None. A blob from a file may hold
        anything, and an exception here would be fmi2Fatal."""
        if not isinstance(saved, dict):
            return f"it is a {type(saved).__name__}, not a saved state"
        if saved.get("model") != self.interface.model_identifier:
            return f"it is a state of {saved.get('model')!r}"
        missing = [key for key in SAVED_KEYS if key not in saved]
        if missing:
            return f"it lacks {', '.join(missing)}"
        values = saved["values"]
        if not (isinstance(values, dict) and all(_is_number(values.get(name))
                                                 for name in self._values)):
            return "its variable values are incomplete or not numbers"
        if not (isinstance(saved["state"], list) and all(map(_is_number, saved["state"]))
                and isinstance(saved["memory"], list) and all(map(_is_number, saved["memory"]))
                and _is_number(saved["time"])):
            return "its state, integrator memory or time is not made of numbers"
        return None


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def state_to_bytes(state: dict) -> bytes:
    # repr-exact floats: JSON round-trips doubles bit for bit
    return json.dumps(state).encode("utf-8")


def state_from_bytes(blob: bytes):
    """The saved state, or a marker that set_fmu_state rejects with a message."""
    try:
        return json.loads(bytes(blob).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        return {"model": f"<unreadable serialized state: {error}>"}
