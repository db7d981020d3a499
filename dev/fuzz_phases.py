"""Fuzzing the calling sequence across the two standards: one native model as an FMI 2.0
and as an FMI 3.0 instance of the same interface (co-simulation or Model Exchange) receive
the same random calls, in and out of order, with good and bad arguments.

The oracle, after every call:
- both standards answer with the same status (OK or Error: the FMUs refuse with Error only),
  so their phase rules agree; a call that only one standard has is mapped onto the other's
  (fmi2SetupExperiment + fmi2EnterInitializationMode is fmi3EnterInitializationMode,
  fmi2NewDiscreteStates is fmi3UpdateDiscreteStates);
- both hold the same values, bit for bit, and the same time;
- no call answers OK while a variable or the time is not finite.

fmpy calls the binaries in this process (the sanitized C driver of fuzz_machine.py covers
memory safety); `run` drives it with hypothesis (the CI test and `make fuzz` both).
"""
from __future__ import annotations

import math
from ctypes import c_double
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3LogMessageCallback
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule, run_state_machine_as_test

from flexlink.fmilog import callbacks_for, point_proxy_at

OK, ERROR = 0, 3
TIME = 0  # FMI 3.0's value reference of the independent variable
VALUES = st.sampled_from((0.0, 0.1, -2.0, 1e6, 1e200, -1e300, 5e-324, math.nan, math.inf, -math.inf))
STEPS = st.sampled_from((1e-3, 1e-2, 0.5, 1e6, 1e308, 1.7976931348623157e308, 0.0, -1e-3, math.nan, math.inf))
TIMES = st.sampled_from((0.0, 1.5, -2.0, 1e308, 1.7976931348623157e308, math.nan, math.inf))


def vector(call, n):
    """(status, list) of an fmpy call that fills a vector of n doubles."""
    x = (c_double * n)()
    code, _ = status(call, x, n)
    return code, list(x) if code == OK else None


def status(call, *args):
    """(status, result) of an fmpy call: fmpy raises on Error and Fatal."""
    try:
        return OK, call(*args)
    except FMICallException as error:
        return error.status, None


@lru_cache(maxsize=None)
def unpacked(fmu: Path):
    """(model description, folder) of an FMU, read and extracted once a process: every
    sequence loads the binary from there anew, so each still starts from a fresh library."""
    return read_model_description(str(fmu)), extract(str(fmu))


class Pair:
    """An FMI 2.0 and an FMI 3.0 instance of one model and interface."""

    def __init__(self, fmu2: Path, fmu3: Path, interface: str):
        self.interface = interface
        (self.d2, unzipped2), (self.d3, unzipped3) = unpacked(fmu2), unpacked(fmu3)
        kind2 = self.d2.modelExchange if interface == "ME" else self.d2.coSimulation
        kind3 = self.d3.modelExchange if interface == "ME" else self.d3.coSimulation
        classes = (FMU2Model, FMU3Model) if interface == "ME" else (FMU2Slave, FMU3Slave)
        self.fmu2 = classes[0](guid=self.d2.guid, unzipDirectory=unzipped2,
                               modelIdentifier=kind2.modelIdentifier, instanceName="fmi2")
        self.fmu3 = classes[1](guid=self.d3.instantiationToken, unzipDirectory=unzipped3,
                               modelIdentifier=kind3.modelIdentifier, instanceName="fmi3")
        self.messages: list[tuple[str, str]] = []  # (standard, message)
        self.callbacks, self.logger = callbacks_for(
            lambda env, name, code, category, message: self.messages.append(("fmi2", message.decode())))
        # kept referenced: the FMU calls it as long as the instance lives
        self.log3 = fmi3LogMessageCallback(
            lambda env, code, category, message: self.messages.append(("fmi3", message.decode())))
        point_proxy_at(self.logger)
        self.fmu2.instantiate(callbacks=self.callbacks)
        self.fmu3.instantiate(logMessage=self.log3)
        variables = [v for v in self.d2.modelVariables]
        self.reals = [v.valueReference for v in variables if v.type == "Real"]
        self.integers = [v.valueReference for v in variables if v.type == "Integer"]
        self.by_causality = {c: [v.valueReference for v in variables if v.causality == c and v.type == "Real"]
                             for c in ("parameter", "input", "output", "local")}
        self.states = len(self.d2.derivatives)

    def free(self):
        for fmu in (self.fmu2, self.fmu3):
            fmu.freeInstance()  # fmpy unloads the library with it: a second unload would be one too many


@dataclass
class PhaseTarget:
    """One model's FMI 2.0 and FMI 3.0 FMU in one interface, and what was run on them."""
    name: str
    fmu2: Path
    fmu3: Path
    interface: str  # "CS" or "ME"
    sequences: int = 0
    calls: int = 0

    def machine(self):
        return type(f"Phases_{self.interface}", (Phases,), {"target": self})


def phase_targets(fmus2: dict[str, Path], fmus3: dict[str, Path]) -> dict[str, PhaseTarget]:
    return {f"{model} {interface}": PhaseTarget(f"{model} FMI 2.0 / 3.0 {interface}", fmus2[model], fmus3[model],
                                                interface)
            for model in sorted(fmus2) for interface in ("CS", "ME")}


class Phases(RuleBasedStateMachine):
    """Subclassed per target by PhaseTarget.machine, which sets `target`."""

    target: PhaseTarget

    def __init__(self):
        super().__init__()
        self.interface = self.target.interface
        self.target.sequences += 1
        self.pair = Pair(self.target.fmu2, self.target.fmu3, self.interface)
        self.time = 0.0
        self.saved: tuple | None = None

    def teardown(self):
        if self.saved:
            self.pair.fmu2.freeFMUstate(self.saved[0])
            self.pair.fmu3.freeFMUState(self.saved[1])
        self.pair.free()

    def both(self, what: str, fmi2_call, fmi3_call):
        """Makes a call on both instances; they must agree on the status."""
        self.target.calls += 1
        self.pair.messages.clear()
        s2, r2 = fmi2_call()
        s3, r3 = fmi3_call()
        assert s2 == s3, f"{what}: FMI 2.0 answered {s2}, FMI 3.0 {s3}; log {self.pair.messages[-4:]}"
        assert s2 in (OK, ERROR), f"{what}: status {s2}"
        if s2 == ERROR:
            logged = {standard for standard, _ in self.pair.messages}
            assert logged == {"fmi2", "fmi3"}, f"{what}: a refusal without a message ({logged})"
        wrong = [m for standard, m in self.pair.messages if ("fmi2" if standard == "fmi3" else "fmi3") in m]
        assert not wrong, f"{what}: a message names the other standard's function: {wrong}"
        self.pair.messages.clear()
        return s2, r2, r3

    # --- the oracle -------------------------------------------------------------------

    @invariant()
    def same_values_all_finite(self):
        p = self.pair
        s2, reals2 = status(p.fmu2.getReal, p.reals)
        s3, reals3 = status(p.fmu3.getFloat64, [TIME] + p.reals)
        # reading a Model Exchange acceleration may be refused (with its cause), alike in both
        assert s2 == s3, f"reading every variable: FMI 2.0 {s2}, FMI 3.0 {s3}"
        if s2 != OK:
            return
        time3, reals3 = reals3[0], reals3[1:]
        assert np.array_equal(np.array(reals2), np.array(reals3), equal_nan=True), \
            f"values differ: {[(r, a, b) for r, a, b in zip(p.reals, reals2, reals3) if a != b][:5]}"
        bad = [(r, x) for r, x in zip(p.reals, reals2) if not math.isfinite(x)]
        assert not bad, f"non-finite values after accepted calls: {bad[:5]}"
        assert math.isfinite(time3), f"the time is {time3}"
        if p.integers:
            assert status(p.fmu2.getInteger, p.integers) == status(p.fmu3.getInt32, p.integers)

    # --- lifecycle --------------------------------------------------------------------

    @rule(tolerance=st.one_of(st.none(), st.sampled_from((1e-6, 0.5, 0.0, -1.0, math.nan))), start=TIMES)
    def enter_initialization(self, tolerance, start):
        p = self.pair

        def fmi2():
            s, _ = status(p.fmu2.setupExperiment, tolerance, start)
            return status(p.fmu2.enterInitializationMode) if s == OK else (s, None)

        s, _, _ = self.both("enterInitializationMode", fmi2,
                            lambda: status(p.fmu3.enterInitializationMode, tolerance, start))
        if s == OK:
            self.time = start

    @rule()
    def exit_initialization(self):
        p = self.pair
        self.both("exitInitializationMode", lambda: status(p.fmu2.exitInitializationMode),
                  lambda: status(p.fmu3.exitInitializationMode))

    @rule()
    def terminate(self):
        p = self.pair
        self.both("terminate", lambda: status(p.fmu2.terminate), lambda: status(p.fmu3.terminate))

    @rule()
    def reset(self):
        p = self.pair
        s, _, _ = self.both("reset", lambda: status(p.fmu2.reset), lambda: status(p.fmu3.reset))
        if s == OK:
            self.time = 0.0

    # --- variables --------------------------------------------------------------------

    @rule(causality=st.sampled_from(("parameter", "input", "output", "local")), index=st.integers(0, 50),
          value=VALUES)
    def set_real(self, causality, index, value):
        p = self.pair
        refs = p.by_causality[causality]
        if not refs:
            return
        vr = refs[index % len(refs)]
        self.both(f"set {causality} {vr} = {value}", lambda: status(p.fmu2.setReal, [vr], [value]),
                  lambda: status(p.fmu3.setFloat64, [vr], [value]))

    @rule(value=st.sampled_from((1, 2, 3, 0, 7, -1)))
    def set_integer(self, value):
        p = self.pair
        if p.integers:
            self.both(f"set integer = {value}", lambda: status(p.fmu2.setInteger, p.integers[:1], [value]),
                      lambda: status(p.fmu3.setInt32, p.integers[:1], [value]))

    @rule(kind=st.sampled_from(("Boolean", "String")), count=st.integers(0, 1), setter=st.booleans())
    def wrong_type(self, kind, count, setter):
        p = self.pair
        refs = [1][:count]
        value = {"Boolean": [True], "String": ["x"]}[kind][:count]
        name = ("set" if setter else "get") + kind
        if setter:
            calls = (lambda: status(getattr(p.fmu2, name), refs, value),
                     lambda: status(getattr(p.fmu3, name), refs, value))
        else:
            calls = (lambda: status(getattr(p.fmu2, name), refs), lambda: status(getattr(p.fmu3, name), refs))
        self.both(f"{name} of {count}", *calls)

    # --- co-simulation ----------------------------------------------------------------

    @precondition(lambda self: self.interface == "CS")
    @rule(h=STEPS, exact=st.booleans())
    def do_step(self, h, exact):
        p = self.pair
        t = self.time if exact else self.time + 1.0
        s, _, _ = self.both(f"doStep({t!r}, {h!r})", lambda: status(p.fmu2.doStep, t, h),
                            lambda: status(p.fmu3.doStep, t, h))
        if s == OK:
            self.time = t + h
            assert math.isfinite(self.time)

    # --- Model Exchange ---------------------------------------------------------------

    @precondition(lambda self: self.interface == "ME")
    @rule(which=st.sampled_from(("event", "continuous", "discrete", "completed", "nominals", "derivatives",
                                 "states")))
    def me_call(self, which):
        p = self.pair
        n = p.states
        calls = {
            "event": (lambda: status(p.fmu2.enterEventMode), lambda: status(p.fmu3.enterEventMode)),
            "continuous": (lambda: status(p.fmu2.enterContinuousTimeMode),
                           lambda: status(p.fmu3.enterContinuousTimeMode)),
            "discrete": (lambda: status(p.fmu2.newDiscreteStates), lambda: status(p.fmu3.updateDiscreteStates)),
            "completed": (lambda: status(p.fmu2.completedIntegratorStep),
                          lambda: status(p.fmu3.completedIntegratorStep)),
            "nominals": (lambda: vector(p.fmu2.getNominalsOfContinuousStates, n),
                         lambda: vector(p.fmu3.getNominalsOfContinuousStates, n)),
            "derivatives": (lambda: vector(p.fmu2.getDerivatives, n),
                            lambda: vector(p.fmu3.getContinuousStateDerivatives, n)),
            "states": (lambda: vector(p.fmu2.getContinuousStates, n), lambda: vector(p.fmu3.getContinuousStates, n)),
        }
        s, r2, r3 = self.both(which, *calls[which])
        if s == OK and which in ("nominals", "derivatives", "states"):
            assert r2 == r3, f"{which}: {r2} != {r3}"
            assert all(math.isfinite(x) for x in r2), f"{which} answered OK with {r2}"

    @precondition(lambda self: self.interface == "ME")
    @rule(time=TIMES)
    def set_time(self, time):
        p = self.pair
        s, _, _ = self.both(f"setTime({time})", lambda: status(p.fmu2.setTime, time),
                            lambda: status(p.fmu3.setTime, time))
        if s == OK:
            self.time = time

    @precondition(lambda self: self.interface == "ME")
    @rule(index=st.integers(0, 15), value=VALUES)
    def set_states(self, index, value):
        p = self.pair
        x = (c_double * p.states)()
        x[index % p.states] = value
        self.both(f"setContinuousStates(x[{index % p.states}] = {value})",
                  lambda: status(p.fmu2.setContinuousStates, x, p.states),
                  lambda: status(p.fmu3.setContinuousStates, x, p.states))

    # --- FMU states ------------------------------------------------------------------

    @rule()
    def save(self):
        p = self.pair
        s, s2, s3 = self.both("getFMUState", lambda: status(p.fmu2.getFMUstate),
                              lambda: status(p.fmu3.getFMUState))
        if s == OK:
            if self.saved:
                p.fmu2.freeFMUstate(self.saved[0])
                p.fmu3.freeFMUState(self.saved[1])
            self.saved = (s2, s3)

    @precondition(lambda self: self.saved is not None)
    @rule()
    def restore(self):
        p = self.pair
        self.both("setFMUState", lambda: status(p.fmu2.setFMUstate, self.saved[0]),
                  lambda: status(p.fmu3.setFMUState, self.saved[1]))
        self.time = status(p.fmu3.getFloat64, [TIME])[1][0]


def run(target: PhaseTarget, max_examples: int, steps: int, derandomize: bool):
    """Fuzzes one target; raises the first finding."""
    config = settings(max_examples=max_examples, stateful_step_count=steps, deadline=None, database=None,
                      derandomize=derandomize, print_blob=False, report_multiple_bugs=False,
                      suppress_health_check=list(HealthCheck))
    run_state_machine_as_test(target.machine(), settings=config)
