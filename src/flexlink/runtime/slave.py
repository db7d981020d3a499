"""The one pythonfmu slave behind every flexlink FMU; each FMU script only names its model.

It keeps the FMI contract that pythonfmu leaves to us: the calling sequence, checks on
inputs, time and step size, a full and exact FMU state, and errors that are reported with
a log message instead of exceptions (pythonfmu turns a Python exception into fmi2Fatal,
which would end the host's use of the instance).
"""
from __future__ import annotations

import math

import numpy as np
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability
from pythonfmu.fmi2slave import Fmi2Slave
from pythonfmu.variables import Integer, Real

from .errors import StepError
from .model import Model

# A master's time may differ from ours by accumulated rounding; more than this is a mismatch.
TIME_TOLERANCE = 1e-9


class FlexlinkSlave(Fmi2Slave):
    model_class: type[Model]

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        interface = self.model_class.interface
        self.modelName = interface.model_identifier
        self.description = interface.description
        self._values = {v.name: float(v.start) for v in interface.variables if v.start is not None}
        self._observed = self.model_class.observed_names()
        self._input_names = [v.name for v in interface.inputs]
        self._model: Model | None = None
        self._time = 0.0
        self._tolerance = None
        self._failed_setting = None
        default_model = self._build_model()
        self._state = default_model.initial_state()
        self._publish(default_model)
        for variable in interface.variables:
            self._register(variable)

    # --- variables -------------------------------------------------------------------

    def _register(self, variable):
        name = variable.name
        kind = Integer if variable.type == "Integer" else Real
        scalar = kind(name, causality=getattr(Fmi2Causality, variable.causality),
                      variability=getattr(Fmi2Variability, variable.variability),
                      description=variable.description,
                      getter=lambda: self._values[name],
                      setter=lambda value: self._set(variable, value))
        scalar.value_reference = variable.value_reference
        self.vars[variable.value_reference] = scalar

    def _set(self, variable, value):
        # Errors are reported at the next doStep/exitInitializationMode: a raise here would
        # be fatal in pythonfmu. The bad value is never stored.
        value = float(value)
        if variable.causality in ("output", "local"):
            self._reject(f"{variable.name} is an {variable.causality} and cannot be set")
        elif variable.causality == "parameter" and self._model is not None:
            self._reject(f"parameter {variable.name} is fixed after initialisation; "
                         f"the value {value!r} was ignored")
        elif not math.isfinite(value):
            self._reject(f"{variable.causality} {variable.name} = {value!r} is not finite; "
                         f"it keeps its last good value {self._values[variable.name]!r}")
        elif variable.type == "Integer" and value != int(value):
            self._reject(f"{variable.name} = {value!r} must be a whole number")
        else:
            self._values[variable.name] = value

    def _reject(self, message):
        self._failed_setting = message
        self.log(message, Fmi2Status.error)

    def _pending_error(self) -> bool:
        message, self._failed_setting = self._failed_setting, None
        return message is not None

    # --- model lifecycle -------------------------------------------------------------

    def _build_model(self) -> Model:
        parameters = {v.name: self._values[v.name] for v in self.model_class.interface.parameters}
        return self.model_class(parameters, tolerance=self._tolerance)

    def _publish(self, model: Model):
        for name, value in zip(self._observed, model.observed(self._state)):
            self._values[name] = value

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._time = float(start_time)
        self._tolerance = tolerance if tolerance and tolerance > 0 else None

    def exit_initialization_mode(self):
        # pythonfmu ignores this method's return value; raising is the only way to reject
        # the parameters here, and pythonfmu reports it as fmi2Fatal with our message.
        if self._failed_setting:
            raise ValueError(self._failed_setting)
        model = self._build_model()
        self._model = model
        self._state = model.initial_state()
        self._publish(model)
        return True

    def do_step(self, current_time, step_size):
        if self._model is None:
            self.log("doStep called before a successful exitInitializationMode", Fmi2Status.error)
            return False
        if self._pending_error():
            return False
        problem = self._check_step(current_time, step_size)
        if problem:
            self.log(problem, Fmi2Status.error)
            return False
        inputs = np.array([self._values[name] for name in self._input_names])
        try:
            state = self._model.step(self._state, inputs, step_size)
        except StepError as error:
            self.log(f"step at t = {current_time!r} with h = {step_size!r} failed: {error}",
                     Fmi2Status.error)
            return False
        if not np.all(np.isfinite(state)):
            self.log(f"step at t = {current_time!r} gave a non-finite state; kept the last good one",
                     Fmi2Status.error)
            return False
        self._state = state
        self._time = current_time + step_size
        self._publish(self._model)
        return True

    def _check_step(self, current_time, step_size) -> str | None:
        if not (math.isfinite(step_size) and step_size > 0):
            return f"communication step size {step_size!r} must be positive and finite"
        if not math.isfinite(current_time) or abs(current_time - self._time) > TIME_TOLERANCE * max(
                1.0, abs(self._time)):
            return f"currentCommunicationPoint {current_time!r} does not match the FMU time {self._time!r}"
        return None

    # --- FMU state: everything, so a rollback replays bit-identically ------------------

    def _get_fmu_state(self):
        return {
            "values": dict(self._values),
            "state": self._state.tolist(),
            "time": self._time,
            "initialized": self._model is not None,
            "memory": self._model.get_memory() if self._model is not None else [],
            "model": self.model_class.interface.model_identifier,
        }

    def _set_fmu_state(self, saved):
        if saved.get("model") != self.model_class.interface.model_identifier:
            self.log(f"FMU state of {saved.get('model')!r} cannot be restored into "
                     f"{self.model_class.interface.model_identifier}", Fmi2Status.error)
            return
        self._values = dict(saved["values"])
        self._time = saved["time"]
        self._state = np.array(saved["state"], dtype=float)
        self._model = self._build_model() if saved["initialized"] else None
        if self._model is not None:
            self._model.set_memory(list(saved["memory"]))
