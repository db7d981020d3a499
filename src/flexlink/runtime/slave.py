"""The behaviour behind every flexlink pythonfmu FMU.

Three pythonfmu 0.7.0 facts shape this module:
- Any Python exception becomes fmi2Fatal, after which the host crashes (at the next
  fmi2Instantiate when two instances existed). So every entry point is an `entry_point`:
  it catches everything, logs the cause, keeps the state and returns a safe value. The
  only error status a slave can return is doStep's fmi2Discard, so a refused call is
  logged at once and the next doStep returns fmi2Discard (and does nothing).
  exitInitializationMode cannot return an error at all (the wrapper ignores the result):
  rejected parameters keep the FMU in initialization mode, and every doStep is refused
  with the reason until the parameters are corrected or the FMU is reset.
- The log text is handed to the FMI logger as its printf format. Every message leaves
  through `SlaveCore._log`, which escapes `%`, whatever the message holds.
- pythonfmu filters messages by category name: a message reaches the master only if its
  category is in the master's fmi2SetDebugLogging list (or the list is empty). So every
  message carries the one category this variant declares, `logAll`.

A slave class that inherits from, or borrows methods of, another module crashes the host
on a second fmi2Instantiate. So each FMU's script (generated from flexlink/build/slave.py.in)
defines its own Fmi2Slave subclass that only delegates to a SlaveCore.
"""
from __future__ import annotations

import functools
import json
import math
import struct
import zlib
from typing import NamedTuple

import numpy as np
from pythonfmu.enums import Fmi2Status

from .errors import ParameterError, StepError, number_text
from .interface import INT_MAX, INT_MIN
from .model import MEMORY_FIELD, Model

# A master's time may differ from ours by accumulated rounding; more than this is a mismatch.
TIME_TOLERANCE = 1e-9
SAVED_KEYS = ("model", "values", "state", "time", "phase", "memory")
CRC_SIZE = 4  # the CRC-32 after a serialized state's JSON
LOG_CATEGORY = "logAll"
LOG_CATEGORIES = {LOG_CATEGORY: "All messages (pythonfmu delivers a message only under a "
                                "category the master enabled, so every message has this one)."}
INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED = (
    "instantiated", "initialization mode", "stepping", "terminated")
PHASES = (INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED)
SETTABLE_PHASES = (INSTANTIATED, INITIALIZATION, STEPPING)
# Untrusted text (a name from a state file, an exception's text) is shown clipped.
SHOWN_LENGTH = 80
MESSAGE_LENGTH = 1000


def printf_safe(message: str) -> str:
    """`message` as a printf format that prints it literally, clipped, and valid UTF-8."""
    if len(message) > MESSAGE_LENGTH:
        message = message[:MESSAGE_LENGTH] + "..."
    return message.encode("utf-8", "backslashreplace").decode("utf-8").replace("%", "%%")


def shown(value) -> str:
    """An untrusted value for a message, short: a number as the native FMUs print it, anything
    else by repr; never raises."""
    try:
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        text = number_text(value) if number else repr(value)
    except Exception:  # an int past Python's digit limit has no text
        text = f"<a {type(value).__name__}>"
    return text if len(text) <= SHOWN_LENGTH else text[:SHOWN_LENGTH] + "..."


def described(error: BaseException) -> str:
    try:
        text = str(error)
    except Exception:
        text = ""
    text = text if len(text) <= 4 * SHOWN_LENGTH else text[:4 * SHOWN_LENGTH] + "..."
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def entry_point(function, fallback=lambda *args: None, report_at_next_step=True):
    """Wraps a SlaveCore method that pythonfmu calls: an exception it raises is logged as an
    internal error, the method returns `fallback(*args)`, and (unless this is doStep itself)
    the next doStep returns fmi2Discard. `function` is the FMI name, or a callable giving it
    from the arguments. Every method commits its changes last, so nothing is half done."""
    def decorate(method):
        @functools.wraps(method)
        def guarded(self, *args):
            try:
                return method(self, *args)
            except Exception as error:  # anything else would be fmi2Fatal
                name = function(*args) if callable(function) else function
                message = (f"{name}: internal error, nothing was changed: {described(error)}")
                if report_at_next_step:
                    self._fail(message)
                else:
                    self._log(message)
                return fallback(*args)
        return guarded
    return decorate


def _set_name(references, values, type_name):
    return f"fmi2Set{type_name}"


def _get_name(references, type_name):
    return f"fmi2Get{type_name}"


def _zeros(references, type_name):
    # pythonfmu reads exactly one value per reference; an Integer must be a Python int
    return [0 if type_name == "Integer" else 0.0 for _ in references]


class Refused(Exception):
    """A call refused for the reason given (a SlaveCore-internal signal, always caught)."""


class Unreadable(NamedTuple):
    """What fmi2DeSerializeFMUstate gives for bytes that are no saved state at all."""
    reason: str


class Restored(NamedTuple):
    """The checked contents of a saved FMU state."""
    values: dict
    state: np.ndarray
    time: float
    phase: str
    memory: list
    model: Model | None
    observed: dict


def finite_number(value) -> float | None:
    """float(value) if it is a finite JSON number (not a bool), else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        number = float(value)
    except OverflowError:  # an int beyond the float range
        return None
    return number if math.isfinite(number) else None


class SlaveCore:
    def __init__(self, slave, model_class: type[Model]):
        self.slave = slave
        self.model_class = model_class
        self.interface = model_class.interface
        self._by_reference = {v.value_reference: v for v in self.interface.variables}
        self._values = {v.name: float(v.start) for v in self.interface.variables
                        if v.start is not None}
        self._set_by_master = [v for v in self.interface.variables
                               if v.causality in ("parameter", "input")]
        self._observed = model_class.observed_names()
        self._input_names = [v.name for v in self.interface.inputs]
        self._phase = INSTANTIATED
        self._model: Model | None = None  # built by a successful exitInitializationMode
        self._time = 0.0
        self._tolerance = None
        self._error: str | None = None  # a refused call, reported by the next doStep
        self._init_failure: str | None = None  # why exitInitializationMode failed
        # the start values are always valid; before initialisation its outputs are shown
        self._default_model = self._build_model()
        self._state = self._default_model.initial_state()
        self._values.update(zip(self._observed, self._default_model.observed(self._state)))

    # --- messages --------------------------------------------------------------------

    def _log(self, message: str, status: Fmi2Status = Fmi2Status.error) -> None:
        """The one way out for a message (pythonfmu uses it as a printf format)."""
        self.slave.log(printf_safe(message), status, category=LOG_CATEGORY)

    def _fail(self, message: str) -> None:
        self._error = message
        self._log(message)

    def _take_error(self) -> str | None:
        message, self._error = self._error, None
        return message

    def _allowed(self, function: str, phases) -> bool:
        if self._phase in phases:
            return True
        self._fail(f"{function} is not allowed in {self._phase}")
        return False

    # --- get and set -----------------------------------------------------------------

    def _variable(self, function, reference, type_name):
        variable = self._by_reference.get(reference)
        if variable is None:
            self._fail(f"{function}: unknown value reference {shown(reference)}")
        elif variable.type != type_name:
            self._fail(f"{function}: {variable.name} (value reference {reference}) is a "
                       f"{variable.type}, not a {type_name}")
            variable = None
        return variable

    @entry_point(_get_name, fallback=_zeros)
    def get(self, references, type_name):
        function = _get_name(references, type_name)
        self._allowed(function, PHASES)
        values = _zeros(references, type_name)
        for k, reference in enumerate(references):
            variable = self._variable(function, reference, type_name)
            if variable is not None:
                value = self._values[variable.name]
                values[k] = int(value) if type_name == "Integer" else float(value)
        return values

    @entry_point(_set_name)
    def set(self, references, values, type_name):
        """All values are checked before any is stored: a refused call changes nothing."""
        function = _set_name(references, values, type_name)
        if not self._allowed(function, SETTABLE_PHASES):
            return
        accepted = {}
        for reference, value in zip(references, values):
            variable = self._variable(function, reference, type_name)
            if variable is None or not self._settable(function, variable, value):
                return
            accepted[variable.name] = float(value)
        self._values.update(accepted)

    def _settable(self, function, variable, value) -> bool:
        if variable.causality in ("output", "local"):
            self._fail(f"{function}: {variable.name} is an {variable.causality} and cannot be set")
        elif variable.causality == "parameter" and self._phase == STEPPING:
            self._fail(f"{function}: parameter {variable.name} is fixed after initialisation; "
                       f"the value {shown(value)} was ignored")
        elif finite_number(value) is None:
            self._fail(f"{function}: {variable.causality} {variable.name} = {shown(value)} is "
                       f"not finite; it keeps its last good value {self._values[variable.name]!r}")
        else:
            return True
        return False

    # --- model lifecycle -------------------------------------------------------------

    def _build_model(self, values: dict | None = None) -> Model:
        values = self._values if values is None else values
        parameters = {v.name: values[v.name] for v in self.interface.parameters}
        return self.model_class(parameters, tolerance=self._tolerance)

    def _outputs(self, model: Model, state: np.ndarray, what: str) -> dict[str, float]:
        """The outputs of `state`, or Refused: a state with huge but finite values can give
        an overflowing energy or an OverflowError. On the hot path: a NaN or inf makes a
        sum non-finite, and only then is each value looked at (a sum can also overflow)."""
        numbers = state.tolist()
        if not math.isfinite(sum(numbers)) and not all(map(math.isfinite, numbers)):
            raise Refused(f"{what} non-finite state")
        try:
            values = model.observed(state)
        except ArithmeticError as error:
            raise Refused(f"{what} outputs that cannot be computed ({described(error)})") from None
        if not math.isfinite(sum(values)):
            bad = [name for name, value in zip(self._observed, values) if not math.isfinite(value)]
            if bad:
                raise Refused(f"{what} non-finite {', '.join(bad)}")
        return dict(zip(self._observed, values))

    @entry_point("fmi2SetupExperiment")
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        if not self._allowed("fmi2SetupExperiment", (INSTANTIATED,)):
            return
        start = finite_number(start_time)
        tolerance_defined = tolerance is not None and tolerance != 0  # 0: not defined
        if start is None:
            self._fail(f"fmi2SetupExperiment: start time {shown(start_time)} is not finite; the "
                       f"start time stays {shown(self._time)}")
        elif tolerance_defined and not (finite_number(tolerance) or 0.0) > 0.0:
            self._fail(f"fmi2SetupExperiment: tolerance {shown(tolerance)} must be finite and "
                       "positive; the experiment was not set up")
        else:
            self._time = start
            self._tolerance = float(tolerance) if tolerance_defined else None

    @entry_point("fmi2EnterInitializationMode")
    def enter_initialization_mode(self):
        if self._allowed("fmi2EnterInitializationMode", (INSTANTIATED,)):
            self._phase = INITIALIZATION

    @entry_point("fmi2ExitInitializationMode")
    def exit_initialization_mode(self):
        if not self._allowed("fmi2ExitInitializationMode", (INITIALIZATION,)):
            return
        try:
            model, state, observed = self._initialized()
        except Refused as refusal:
            # the wrapper drops our result: doStep repeats the reason until this is fixed
            self._init_failure = f"fmi2ExitInitializationMode: {refusal}"
            self._log(self._init_failure)
            return
        self._model, self._state, self._init_failure = model, state, None
        self._values.update(observed)
        self._phase = STEPPING

    def _initialized(self):
        """The model of the current parameters, its initial state and outputs, or Refused."""
        try:
            model = self._build_model()
            state = model.initial_state()
        except ParameterError as error:
            raise Refused(f"the parameters were rejected: {error}") from None
        except Exception as error:  # e.g. OverflowError from a finite but absurd parameter
            raise Refused(f"the model cannot be computed from these parameters "
                          f"({described(error)}); they are outside the range the model is "
                          "made for") from None
        return model, state, self._outputs(model, state, "the initial state gives")

    @entry_point("fmi2Terminate")
    def terminate(self):
        if self._allowed("fmi2Terminate", (STEPPING,)):
            self._phase = TERMINATED

    @entry_point("fmi2DoStep", fallback=lambda *args: False, report_at_next_step=False)
    def do_step(self, current_time, step_size) -> bool:
        problem = self._take_error() or self._step_problem(current_time, step_size)
        if problem:
            self._log(f"fmi2DoStep at t = {current_time!r} refused: {problem}")
            return False
        inputs = np.array([self._values[name] for name in self._input_names])
        try:
            state = self._model.step(self._state, inputs, step_size)
        except StepError as error:
            self._log(f"fmi2DoStep at t = {current_time!r} with h = {step_size!r} failed: {error}")
            return False
        try:
            observed = self._outputs(self._model, state, "gave")
        except Refused as refusal:
            self._log(f"fmi2DoStep at t = {current_time!r} with h = {step_size!r} {refusal}; "
                      "the state is kept at its last good value")
            return False
        self._state, self._time = state, current_time + step_size
        self._values.update(observed)
        return True

    def _step_problem(self, current_time, step_size) -> str | None:
        if self._phase != STEPPING:
            reason = f" ({self._init_failure})" if self._init_failure else ""
            return f"fmi2DoStep is not allowed in {self._phase}{reason}"
        if not (math.isfinite(step_size) and step_size > 0):
            return f"communication step size {step_size!r} must be positive and finite"
        if not math.isfinite(current_time) or abs(current_time - self._time) > TIME_TOLERANCE * max(
                1.0, abs(self._time)):
            return (f"currentCommunicationPoint {current_time!r} does not match the FMU time "
                    f"{self._time!r}")
        if not math.isfinite(current_time + step_size):
            return (f"the step would end at t + h = {number_text(current_time)} + {number_text(step_size)}, "
                    "which overflows to infinity; the state is kept")
        return None

    # --- FMU state: the independent state only, every field checked on the way in ------

    @entry_point("fmi2GetFMUstate", fallback=lambda *args: {"model": "<no state was taken>"})
    def get_fmu_state(self) -> dict:
        return {
            "model": self.interface.model_identifier,
            "values": {v.name: self._values[v.name] for v in self._set_by_master},
            "state": self._state.tolist(),
            "time": self._time,
            "phase": self._phase,
            "memory": self._model.get_memory() if self._model is not None else [],
        }

    @entry_point("fmi2SetFMUstate")
    def set_fmu_state(self, saved) -> None:
        try:
            restored = self._restored(saved)
        except Refused as refusal:
            self._fail(f"fmi2SetFMUstate: cannot restore the FMU state into "
                       f"{self.interface.model_identifier}: {refusal}; the state is unchanged")
            return
        if restored.model is not None:
            restored.model.set_memory(restored.memory)
        self._values.update(restored.values)
        self._values.update(restored.observed)
        self._state, self._time = restored.state, restored.time
        self._phase, self._model = restored.phase, restored.model
        self._init_failure = None

    def _restored(self, saved) -> Restored:
        """The checked fields of a saved state, or Refused naming the field (in the native
        FMUs' words where they check the same). A blob from a file may hold anything; the
        outputs are recomputed from the state, not read."""
        self._check_form(saved)
        values = self._saved_values(saved["values"])
        time = finite_number(saved["time"])
        if time is None:
            raise Refused(f"field time = {shown(saved['time'])} is invalid: must be a finite number")
        phase = saved["phase"]
        model = self._saved_model(values) if phase in (STEPPING, TERMINATED) else None
        state, memory = self._saved_numbers(saved, "state"), self._saved_numbers(saved, "memory")
        if model is None and memory:
            raise Refused(f"field {MEMORY_FIELD} = {shown(memory[0])} is invalid: must be empty "
                          "before initialisation")
        judge = model or self._default_model
        try:
            problem = judge.saved_state_problem(state, memory)
        except ArithmeticError as error:  # outputs that overflow a Python float
            problem = f"the saved model state gives outputs that cannot be computed ({described(error)})"
        if problem is not None:
            raise Refused(problem)
        state = np.array(state, dtype=float)
        # saved_state_problem found the state and its outputs finite
        observed = dict(zip(self._observed, judge.observed(state)))
        return Restored(values, state, time, phase, memory, model, observed)

    def _check_form(self, saved) -> None:
        if isinstance(saved, Unreadable):
            raise Refused(f"the serialized state is unreadable ({saved.reason})")
        if not isinstance(saved, dict):
            raise Refused(f"it is a {type(saved).__name__}, not a saved state")
        if saved.get("model") != self.interface.model_identifier:
            raise Refused(f"it is a state of {shown(saved.get('model'))}")
        missing = [key for key in SAVED_KEYS if key not in saved]
        if missing:
            raise Refused(f"it lacks {', '.join(missing)}")
        if not isinstance(saved["phase"], str) or saved["phase"] not in PHASES:
            raise Refused(f"field phase = {shown(saved['phase'])} is invalid: must be one of "
                          f"{', '.join(PHASES)}")
        if not isinstance(saved["values"], dict):
            raise Refused("field values is invalid: must be a table of names and numbers")

    def _saved_values(self, saved_values: dict) -> dict[str, float]:
        values = {}
        for variable in self._set_by_master:
            if variable.name not in saved_values:
                raise Refused(f"field {variable.name} is missing")
            raw = saved_values[variable.name]
            value = finite_number(raw)
            if value is None:
                raise Refused(f"field {variable.name} = {shown(raw)} is invalid: must be a finite number")
            if variable.type == "Integer" and not (
                    value == int(value) and INT_MIN <= value <= INT_MAX):
                raise Refused(f"field {variable.name} = {shown(raw)} is invalid: must be a 32-bit "
                              "whole number")
            values[variable.name] = value
        return values

    def _saved_model(self, values: dict) -> Model:
        """The running model if it has these parameters, else one built from them (a state
        serialised by another instance may carry other parameter values)."""
        parameters = {v.name: values[v.name] for v in self.interface.parameters}
        if self._model is not None and self._model.parameters == parameters:
            return self._model
        try:
            return self._build_model(values)
        except ParameterError as error:
            raise Refused(f"its parameters are invalid: {error}") from None
        except Exception as error:
            raise Refused(f"its parameters give a model that cannot be computed "
                          f"({described(error)})") from None

    @staticmethod
    def _saved_numbers(saved, key: str) -> list[float]:
        """The list `saved[key]` as floats (an int past the float range becomes inf, which
        the model's check names); Refused for anything that is not a list of numbers."""
        raw = saved[key]
        if not isinstance(raw, list):
            raise Refused(f"field {key} = {shown(raw)} is invalid: must be a list of numbers")
        numbers = []
        for k, x in enumerate(raw):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise Refused(f"field {key}[{k}] = {shown(x)} is invalid: must be a number")
            try:
                numbers.append(float(x))
            except OverflowError:
                numbers.append(math.copysign(math.inf, x))
        return numbers


def seal(text: bytes) -> bytes:
    """`text` and its CRC-32 (ISO-HDLC, as the native state layout: zlib.crc32, u32
    little-endian), which catches accidental damage before the fields are checked."""
    return text + struct.pack("<I", zlib.crc32(text))


def state_to_bytes(state: dict) -> bytes:
    """A serialized FMU state: the state as JSON (repr-exact floats round-trip doubles bit
    for bit), then its CRC-32."""
    try:
        return seal(json.dumps(state, allow_nan=False).encode("utf-8"))
    except Exception:  # never raise into pythonfmu; set_fmu_state refuses the marker
        return seal(b'{"model": "<unserialisable state>"}')


def state_from_bytes(blob: bytes):
    """The saved state, or a marker that set_fmu_state rejects with a message."""
    try:
        blob = bytes(blob)
        if len(blob) < CRC_SIZE:
            return Unreadable(f"{len(blob)} bytes are too few for an FMU state and its CRC-32")
        text, (stored,) = blob[:-CRC_SIZE], struct.unpack("<I", blob[-CRC_SIZE:])
        if zlib.crc32(text) != stored:
            return Unreadable(f"the FMU state is damaged: its CRC-32 is {stored:08x}, the bytes give "
                              f"{zlib.crc32(text):08x}")
        # integers are read as floats: a 400-digit integer becomes inf (refused as not
        # finite) instead of an int that no float conversion or repr can take
        return json.loads(text.decode("utf-8"), parse_int=float)
    except Exception as error:  # bad UTF-8 or JSON, nesting too deep, ...
        return Unreadable(described(error))
