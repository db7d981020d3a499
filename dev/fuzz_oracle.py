"""The oracle: which statuses each FMI call may return, from the FMI 2.0 calling sequence
(co-simulation state machine, section 4.2.4 of the standard) and the Errors table of
docs/errors.md. Each method returns the set of allowed statuses; the machine
(fuzz_machine.py) checks the rest (twin, finiteness, restored values, physics).
"""
from __future__ import annotations

import enum
import math

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
NAMES = {OK: "ok", WARNING: "warning", DISCARD: "discard", ERROR: "error", FATAL: "fatal"}
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED = 0, 1, 2, 3
KNOWN_CATEGORIES = ("logAll", "logStatusError")
TIME_TOLERANCE = 1e-9  # docs/errors.md: a currentCommunicationPoint within this (relative) is the FMU time


class Phase(enum.Enum):
    INSTANTIATED = "instantiated"
    INITIALIZATION = "initialization mode"
    STEPPING = "stepping"
    TERMINATED = "terminated"


SETTABLE = (Phase.INSTANTIATED, Phase.INITIALIZATION, Phase.STEPPING)


class Rules:
    """The native FMUs: every refusal is fmi2Error at the call itself, with a message."""

    refusal = ERROR
    deferred_refusals = False    # True: a refused call may answer fmi2OK and the next doStep discards
    null_states = True           # a NULL FMU state is refused with fmi2Error
    strict_getters = True        # fmi2Get* of a variable works in every phase
    has_time_status = True       # fmi2GetRealStatus(fmi2LastSuccessfulTime) is provided
    benign_duration = 2.0        # seconds of simulated time a benign run is vouched for

    def refused(self) -> set[int]:
        """What a call that must be refused may return."""
        return {self.refusal}

    def names(self, statuses):
        return [NAMES.get(s, str(s)) for s in statuses]

    def logs_refusals(self, logging_on: bool) -> bool:
        return True  # error messages are logged whatever the debug-logging setting

    def logging_after(self, on: bool, categories) -> bool:
        return True

    def setup(self, phase, tolerance, start, stop) -> set[int]:
        if phase != Phase.INSTANTIATED or not math.isfinite(start):
            return {self.refusal}
        if tolerance is not None and not (math.isfinite(tolerance) and tolerance > 0):
            return {self.refusal}
        if stop is not None and not (math.isfinite(stop) and stop >= start):
            return {OK, self.refusal}  # the standard does not say; refusing is fine
        return {OK}

    def enter(self, phase) -> set[int]:
        return {OK} if phase == Phase.INSTANTIATED else {self.refusal}

    def exit(self, phase, interface, parameters: dict, classes: dict) -> set[int]:
        if phase != Phase.INITIALIZATION:
            return {self.refusal}
        if any(c == "invalid" for c in classes.values()) or self.unused_mode_started(interface, parameters):
            return {self.refusal}
        if all(c in ("default", "plausible") for c in classes.values()):
            return {OK}
        return {OK, self.refusal}

    @staticmethod
    def unused_mode_started(interface, parameters) -> bool:
        """The AMM refuses a non-zero start value for a mode it does not use."""
        if "modes_link1" not in interface:
            return False
        for link in (1, 2):
            modes = parameters[f"modes_link{link}"]
            for mode in range(int(modes) + 1 if 1 <= modes <= 3 else 1, 4):
                if parameters[f"delta{link}{mode}_start"] or parameters[f"delta{link}{mode}_dot_start"]:
                    return True
        return False

    def benign_parameters(self, classes: dict) -> bool:
        return all(c in ("default", "plausible") for c in classes.values())

    def terminate(self, phase) -> set[int]:
        return {OK} if phase == Phase.STEPPING else {self.refusal}

    def debug_logging(self, categories) -> set[int]:
        return {OK} if all(c in KNOWN_CATEGORIES for c in categories) else {self.refusal}

    def set_parameter(self, phase, kind: str) -> set[int]:
        if phase not in (Phase.INSTANTIATED, Phase.INITIALIZATION) or kind == "non-finite":
            return {self.refusal}
        if kind == "invalid":
            return {OK, self.refusal}  # refused here or at exitInitializationMode
        return {OK}

    def set_inputs(self, phase, classes) -> set[int]:
        if phase not in SETTABLE or "non-finite" in classes:
            return {self.refusal}
        return {OK}

    def boolean_or_string(self, phase, which: str, count: int) -> set[int]:
        if which.startswith("set") and phase not in SETTABLE:
            return {self.refusal}
        return {OK} if count == 0 else {self.refusal}

    def do_step(self, phase, step_class: str, offset_class: str, benign: bool) -> set[int]:
        if phase != Phase.STEPPING or step_class == "refused" or offset_class == "mismatch":
            return {self.refusal}
        return {OK} if benign else {OK, self.refusal}

    def status(self, which: str, kind: int) -> set[int]:
        if (which, kind) in (("real", LAST_SUCCESSFUL_TIME), ("boolean", TERMINATED)):
            return {OK}
        return {DISCARD}  # FMI 2.0: a status the FMU does not provide is fmi2Discard

    def check_status_value(self, machine, which: str, kind: int, value: str):
        if which == "real" and float.fromhex(value) != machine.time:
            machine.fail(f"fmi2GetRealStatus(fmi2LastSuccessfulTime) = {value}, the time is {machine.time!r}")
        if which == "boolean" and value != "0":
            machine.fail(f"fmi2GetBooleanStatus(fmi2Terminated) = {value}: the FMU never asks to stop")

    def cancel(self) -> set[int]:
        return {self.refusal}

    def derivatives(self) -> list[int]:
        return [self.refusal] * 3


class PythonRules(Rules):
    """The pythonfmu FMUs, as far as pythonfmu 0.7.0 lets a slave answer: a refusal may come
    as fmi2Discard or fmi2Error at the call, or as fmi2OK with a logged error that the next
    fmi2DoStep reports as fmi2Discard (docs/errors.md). Never fmi2Fatal, and nothing that
    the native rules allow is refused."""

    refusal = ERROR
    refusals = {OK, DISCARD, ERROR}
    deferred_refusals = True
    # pythonfmu 0.7.0's wrapper passes a NULL FMU state to Python itself (Py_BuildValue) and
    # answers fmi2Set/SerializedFMUstateSize with fmi2Fatal before the slave sees the call;
    # after fmi2FreeFMUstate(NULL) an instance was seen to read all zeros later in the same
    # process. Out of the slave's reach, so a master must not do it (docs/errors.md), and
    # the fuzzer does not.
    null_states = False
    has_time_status = False
    strict_getters = False

    def refused(self) -> set[int]:
        return set(self.refusals)

    def logs_refusals(self, logging_on: bool) -> bool:
        return False  # pythonfmu drops messages without debug logging; the machine checks with it on

    def logging_after(self, on: bool, categories) -> bool:
        return on

    def _widen(self, allowed: set[int]) -> set[int]:
        return allowed | self.refusals if self.refusal in allowed else allowed

    def __getattribute__(self, name):
        attribute = object.__getattribute__(self, name)
        if name in ("setup", "enter", "exit", "terminate", "debug_logging", "set_parameter", "set_inputs",
                    "boolean_or_string", "do_step", "cancel"):
            return lambda *args: object.__getattribute__(self, "_widen")(attribute(*args))
        return attribute

    def status(self, which: str, kind: int) -> set[int]:
        return {OK, DISCARD, ERROR}

    def check_status_value(self, machine, which: str, kind: int, value: str):
        pass

    def derivatives(self) -> list[int] | None:
        return None  # any refusal status
