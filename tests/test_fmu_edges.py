"""The FMI edge cases at the limits of double precision, the calling sequence and the AMM's
parameter space: each answered with an error naming the cause while the state is kept, or
run, never OK with a non-finite value or time.

The native FMUs are driven as an FMI 2.0 and an FMI 3.0 instance side by side
(fuzz_phases.Pair), which also checks that both standards answer alike.
"""
from __future__ import annotations

import math
import re
import sys
from ctypes import c_double

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from flexlink.catalog import MODELS
from flexlink.runtime.amm import INTERFACE as AMM, TLFMAmm, constant_inertia, modal_stiffness_damping, modes
from flexlink.runtime.errors import ParameterError
from flexlink.runtime.slave import CRC_SIZE, SlaveCore, state_from_bytes, state_to_bytes
from fuzz_phases import ERROR, OK, TIME, Pair, status
from slave_support import RecordingSlave

DBL_MAX = sys.float_info.max
AMM_MODEL = "flexlink_tlfm_amm"
DEFAULTS = {v.name: v.start for v in AMM.parameters}


@pytest.fixture
def pairs(native_fmus, fmi3_fmus):
    made = []

    def make(model, interface="CS"):
        made.append(Pair(native_fmus[model], fmi3_fmus[model], interface))
        return made[-1]
    yield make
    for pair in made:
        pair.free()


def both(pair, fmi2_call, fmi3_call):
    """The common status of a call on both instances, and their messages."""
    pair.messages.clear()
    s2, s3 = fmi2_call()[0], fmi3_call()[0]
    assert s2 == s3, (s2, s3, pair.messages)
    return s2, [m for _, m in pair.messages]


def initialised(pair, start=0.0, tolerance=None, **parameters):
    refs = {v.name: v.valueReference for v in pair.d2.modelVariables}
    pair.fmu2.setupExperiment(tolerance, start)
    pair.fmu2.enterInitializationMode()
    pair.fmu3.enterInitializationMode(tolerance, start)
    for name, value in parameters.items():
        setter = (pair.fmu2.setInteger, pair.fmu3.setInt32) if isinstance(value, int) else (
            pair.fmu2.setReal, pair.fmu3.setFloat64)
        setter[0]([refs[name]], [value])
        setter[1]([refs[name]], [value])
    return both(pair, lambda: status(pair.fmu2.exitInitializationMode),
                lambda: status(pair.fmu3.exitInitializationMode))


def reals(pair):
    return pair.fmu2.getReal(pair.reals), pair.fmu3.getFloat64([TIME] + pair.reals)


def step(pair, t, h):
    return both(pair, lambda: status(pair.fmu2.doStep, t, h), lambda: status(pair.fmu3.doStep, t, h))


# --- a step whose end t + h overflows ---------------------------------------------------

@pytest.mark.parametrize("model", sorted(MODELS))
def test_a_step_whose_end_overflows_is_refused_with_its_cause_and_the_state_kept(model, pairs):
    pair = pairs(model)
    assert initialised(pair, start=1e308)[0] == OK
    assert step(pair, 1e308, 1e-3)[0] == OK  # ends at 1e308 + 1e-3 = 1e308: finite
    before = reals(pair)
    code, messages = step(pair, 1e308, 1e308)
    assert code == ERROR
    assert any("t + h = 1e+308 + 1e+308, which overflows to infinity" in m for m in messages), messages
    assert reals(pair) == before and before[1][0] == 1e308
    state2, state3 = pair.fmu2.getFMUstate(), pair.fmu3.getFMUState()
    pair.fmu2.setFMUstate(state2)  # its own state is still readable
    pair.fmu3.setFMUState(state3)
    pair.fmu2.freeFMUstate(state2)
    pair.fmu3.freeFMUState(state3)


@pytest.mark.parametrize("model", sorted(MODELS))
def test_the_pythonfmu_slave_refuses_a_step_whose_end_overflows(model):
    core = SlaveCore(RecordingSlave(), MODELS[model])
    core.setup_experiment(1e308)
    core.enter_initialization_mode()
    core.exit_initialization_mode()
    assert core.do_step(1e308, 1e-3)
    before = core.get_fmu_state()
    assert not core.do_step(1e308, 1e308)
    assert "which overflows to infinity; the state is kept" in core.slave.texts()[-1]
    assert core.get_fmu_state() == before and core._time == 1e308
    core.set_fmu_state(state_from_bytes(state_to_bytes(before)))
    assert core.slave.texts()[-1].endswith("the state is kept"), "the own state was refused"


# --- the AMM: a step of DBL_MAX from rest ------------------------------------------------

def test_an_amm_step_of_the_largest_double_from_rest_keeps_a_state_that_restores(pairs):
    pair = pairs(AMM_MODEL)
    assert initialised(pair)[0] == OK
    assert step(pair, 0.0, DBL_MAX)[0] == OK
    values = reals(pair)
    assert all(math.isfinite(x) for x in values[0]) and values[1][0] == DBL_MAX
    for fmu, get, setter, serialise, size, deserialise, free in (
            (pair.fmu2, "getFMUstate", "setFMUstate", "serializeFMUstate", None, "deSerializeFMUstate",
             "freeFMUstate"),
            (pair.fmu3, "getFMUState", "setFMUState", "serializeFMUState", None, "deserializeFMUState",
             "freeFMUState")):
        state = getattr(fmu, get)()
        restored = getattr(fmu, deserialise)(getattr(fmu, serialise)(state))
        getattr(fmu, setter)(restored)  # raises if refused
        getattr(fmu, free)(state)
        getattr(fmu, free)(restored)
    assert reals(pair) == values


def test_the_python_amm_keeps_a_finite_integrator_memory_after_a_step_of_the_largest_double():
    model = TLFMAmm(DEFAULTS)
    state = model.step(model.initial_state(), np.zeros(2), DBL_MAX)
    assert np.isfinite(state).all()
    assert all(math.isfinite(m) for m in model.get_memory())


# --- the AMM in Model Exchange: huge finite states ---------------------------------------

@pytest.mark.parametrize("value", [1e200, -1e155])
def test_an_amm_state_that_makes_an_output_non_finite_is_refused(value, pairs):
    pair = pairs(AMM_MODEL, "ME")
    assert initialised(pair)[0] == OK
    pair.fmu2.enterContinuousTimeMode()
    pair.fmu3.enterContinuousTimeMode()
    names = [unknown.variable.derivative.name for unknown in pair.d2.derivatives]
    x = (c_double * pair.states)()
    before = reals(pair)
    x[names.index("theta1_dot")] = value
    code, messages = both(pair, lambda: status(pair.fmu2.setContinuousStates, x, pair.states),
                          lambda: status(pair.fmu3.setContinuousStates, x, pair.states))
    assert code == ERROR
    assert any("the state x gives a non-finite energy" in m and "the state is kept" in m for m in messages)
    assert reals(pair) == before


# --- FMI 3.0: the setters of types no model has, in every phase --------------------------

FMI3_TYPES = ("Float32", "Int8", "UInt8", "Int16", "UInt16", "UInt32", "Int64", "UInt64", "Boolean", "String",
              "Binary", "Clock")


def test_setters_of_absent_types_with_no_value_reference_are_refused_when_terminated_in_both_standards(pairs):
    pair = pairs("flexlink_slfm")
    assert initialised(pair)[0] == OK
    pair.fmu2.terminate()
    pair.fmu3.terminate()
    for name in ("Boolean", "String"):
        code, messages = both(pair, lambda: status(getattr(pair.fmu2, f"set{name}"), [], []),
                              lambda: status(getattr(pair.fmu3, f"set{name}"), [], []))
        assert code == ERROR and messages == [f"fmi2Set{name} is not allowed in terminated",
                                              f"fmi3Set{name} is not allowed in terminated"]
    for name in FMI3_TYPES:
        pair.messages.clear()
        call = getattr(pair.fmu3, f"fmi3Set{name}")
        args = (pair.fmu3.component, None, 0, None) + ((None, 0) if name == "Binary" else () if name == "Clock"
                                                       else (0,))
        with pytest.raises(FMICallException):
            call(*args)
        assert [m for _, m in pair.messages] == [f"fmi3Set{name} is not allowed in terminated"]
        getter = getattr(pair.fmu3, f"fmi3Get{name}")
        getter(*((pair.fmu3.component, None, 0, None) + ((None, 0) if name == "Binary" else ()
                                                          if name == "Clock" else (0,))))  # OK: reading is


# --- pythonfmu FMU states carry the native layout's CRC-32 -------------------------------

def test_a_pythonfmu_state_with_two_flipped_bits_is_refused_by_its_crc():
    core = SlaveCore(RecordingSlave(), MODELS["flexlink_slfm"])
    core.setup_experiment(0.0)
    core.enter_initialization_mode()
    core.exit_initialization_mode()
    assert core.do_step(0.0, 1e-3)
    blob = bytearray(state_to_bytes(core.get_fmu_state()))
    text = bytes(blob[:-CRC_SIZE])
    assert blob[-CRC_SIZE:] == __import__("zlib").crc32(text).to_bytes(4, "little")
    digit = text.index(b'"time": ') + len(b'"time": ')
    blob[digit] ^= 0x01  # "0" <-> "1": still valid JSON, a different time
    blob[digit + 3] ^= 0x02
    before = core.get_fmu_state()
    core.set_fmu_state(state_from_bytes(bytes(blob)))
    assert "the FMU state is damaged: its CRC-32 is" in core.slave.texts()[-1]
    assert core.get_fmu_state() == before


# --- AMM parameters inside their bounds that no step could follow ------------------------

STIFF = [("link1_length", 1e-6), ("modal_damping_ratio", 1e6), ("link1_flexural_rigidity", 1e300)]
RATE = r"fastest rate at rest is (\S+) 1/s"


def linearised_rate(parameters) -> float:
    """The largest |eigenvalue| of the AMM linearised at rest, from the full first-order
    state matrix [[0, I], [-B0^-1 K, -B0^-1 D]] (numpy's general eigenvalue solver, not the
    bound the model computes)."""
    p = DEFAULTS | parameters
    link1, link2 = modes(p)
    n = 2 + link1.count + link2.count
    b0 = constant_inertia(p, link1, link2, n)
    k, d = (np.diag(np.concatenate([[0.0, 0.0], a])) for a in modal_stiffness_damping(link1, link2,
                                                                                     p["modal_damping_ratio"]))
    with np.errstate(all="ignore"):
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(b0, k), -np.linalg.solve(b0, d)]])
        return float(np.abs(np.linalg.eigvals(a)).max()) if np.isfinite(a).all() else math.inf


def stiffness_limit(max_steps=10000):
    """What an explicit DOPRI5 can follow: internal steps of at most 3.3 / rate, at most
    max_internal_steps of them per default communication step."""
    return 3.3 * max_steps / AMM.default_step_size


@pytest.mark.parametrize("name, value", STIFF)
def test_an_amm_too_stiff_for_its_integrator_is_refused_at_initialisation_naming_the_parameter(name, value, pairs):
    assert linearised_rate({name: value}) > stiffness_limit()
    with pytest.raises(ParameterError) as refused:
        TLFMAmm(DEFAULTS | {name: value})
    python = str(refused.value)
    assert python.startswith(f"parameter {name} = ") and "makes the model too stiff" in python
    pair = pairs(AMM_MODEL)
    code, messages = initialised(pair, **{name: value})
    assert code == ERROR and len(messages) == 2
    for native in messages:  # the same words; the rate's third digit may differ at 1e153
        assert re.sub(RATE, "", native) == re.sub(RATE, "", python), (native, python)
        assert float(re.search(RATE, native)[1]) == pytest.approx(float(re.search(RATE, python)[1]), rel=0.02)


def test_a_stiff_amm_the_integrator_can_follow_runs(pairs):
    stiff = {"link1_flexural_rigidity": 1e6}  # modes up to about 1e5 rad/s
    assert 1e5 < linearised_rate(stiff) < stiffness_limit()
    pair = pairs(AMM_MODEL)
    assert initialised(pair, **stiff)[0] == OK
    refs = {v.name: v.valueReference for v in pair.d2.modelVariables}
    pair.fmu2.setReal([refs["tau1"]], [0.1])
    pair.fmu3.setFloat64([refs["tau1"]], [0.1])
    assert step(pair, 0.0, 1e-3)[0] == OK


def test_a_relative_tolerance_looser_than_the_bound_is_refused_naming_it(pairs):
    with pytest.raises(ParameterError) as refused:
        TLFMAmm(DEFAULTS | {"relative_tolerance": 0.5})
    assert str(refused.value).startswith("parameter relative_tolerance = 0.5 is invalid: must lie in (0, 0.1]")
    pair = pairs(AMM_MODEL)
    code, messages = initialised(pair, relative_tolerance=0.5)
    assert code == ERROR and messages == [str(refused.value)] * 2


def test_a_loose_master_tolerance_is_tightened_to_the_bound_and_a_1_s_step_succeeds(pairs):
    """A 1 s step with torques failed at 0.5 (the error control carried the state out of the
    range where B(q) is positive definite); tightened to 0.1 it runs and lands where a 1e-8
    run lands, within the tolerance's scale."""
    results = {}
    for tolerance in (0.5, 0.1, 1e-8):
        pair = pairs(AMM_MODEL)
        assert initialised(pair, tolerance=tolerance)[0] == OK
        refs = {v.name: v.valueReference for v in pair.d2.modelVariables}
        pair.fmu2.setReal([refs["tau1"], refs["tau2"]], [0.1, 0.1])
        pair.fmu3.setFloat64([refs["tau1"], refs["tau2"]], [0.1, 0.1])
        assert step(pair, 0.0, 1.0)[0] == OK
        results[tolerance] = np.array(pair.fmu2.getReal([refs["theta1"], refs["theta2"]]))
    np.testing.assert_array_equal(results[0.5], results[0.1])
    np.testing.assert_allclose(results[0.1], results[1e-8], atol=0.1 * np.abs(results[1e-8]).max())
