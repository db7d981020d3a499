"""Inputs that used to pass the checks and then break the model: huge steps of the linear
models, parameters that pass their rules but give no usable model, and integers stored out
of range. Both variants must agree: the Python model and the native FMU."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
from fmi_session import FmuSession
from fmpy.fmi1 import FMICallException
from shared_cases import AMM, DECOUPLED, SLFM, UNUSABLE
from state_blob import Blob

from flexlink.catalog import MODELS
from flexlink.runtime import slfm, tlfm_decoupled
from flexlink.runtime.errors import ParameterError, StepError, number_text



@pytest.fixture
def native(native_fmus):
    opened = []

    def open_(model: str) -> FmuSession:
        session = FmuSession(native_fmus[model], "hardening")
        opened.append(session)
        return session

    yield open_
    for session in opened:
        session.close()


# --- huge steps --------------------------------------------------------------------------

def slfm_steady_rate(voltage: float) -> float:
    """Equations 2.19-2.20 held at V: alpha_ddot = theta_ddot = 0 gives (p2 - p4) alpha = 0,
    so alpha = 0 (p4 > p2) and theta_dot = p3 V / p1."""
    p1, _, p3, _ = slfm.coefficients(slfm.INTERFACE.defaults())
    return p3 * voltage / p1


def decoupled_steady_state(stage: str, voltage: float) -> tuple[float, float]:
    """(alpha, theta_dot) where both accelerations of the stage vanish with alpha_dot = 0."""
    p = tlfm_decoupled.INTERFACE.defaults()
    c = {suffix: p[f"{stage}_{suffix}"] for suffix, *_ in tlfm_decoupled.COEFFICIENTS}
    matrix = [[c["hub_acc_per_deflection"], c["hub_acc_per_hub_rate"]],
              [c["deflection_acc_per_deflection"], c["deflection_acc_per_hub_rate"]]]
    alpha, rate = np.linalg.solve(matrix, [-c["hub_acc_per_volt"] * voltage, -c["deflection_acc_per_volt"] * voltage])
    return alpha, rate


@pytest.mark.parametrize("h", [1e3, 1e305])
def test_huge_slfm_step_reaches_the_steady_rate(native, h):
    """After 1e305 s the link turns at the steady rate: theta = rate h to rounding."""
    rate = slfm_steady_rate(1.0)
    fmu = native(SLFM)
    fmu.initialize()
    fmu.step(h, {"V_m": 1.0})
    theta, alpha, theta_dot, alpha_dot = fmu.get("theta", "alpha", "theta_dot", "alpha_dot")
    assert theta / h == pytest.approx(rate, rel=1e-3 if h < 1e4 else 1e-12)
    assert theta_dot == pytest.approx(rate, rel=1e-12)
    assert abs(alpha) < 1e-12 and abs(alpha_dot) < 1e-12
    model = slfm.SLFM(slfm.INTERFACE.defaults())
    np.testing.assert_allclose(model.step(model.initial_state(), np.array([1.0]), h),
                               [theta, alpha, theta_dot, alpha_dot], rtol=1e-12, atol=1e-12)


def test_huge_decoupled_step_reaches_the_steady_state(native):
    fmu = native(DECOUPLED)
    fmu.initialize()
    fmu.step(1e300, {"V_m1": 1.0, "V_m2": -0.5})
    for i, stage, voltage in ((1, "shoulder", 1.0), (2, "elbow", -0.5)):
        alpha, rate = decoupled_steady_state(stage, voltage)
        values = fmu.get(f"theta{i}", f"alpha{i}", f"theta{i}_dot", f"alpha{i}_dot")
        np.testing.assert_allclose(values, [rate * 1e300, alpha, rate, 0.0], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("h", [1e306, 1.7e308])
def test_step_past_the_double_range_is_an_error_that_keeps_the_state(native, h):
    """A h overflows: both variants refuse the step with the same words, the state stays."""
    fmu = native(SLFM)
    fmu.initialize()
    fmu.step(1e-3, {"V_m": 1.0})
    before = fmu.get("theta", "alpha", "theta_dot", "alpha_dot")
    assert fmu.step_status(h) == "error"
    words = f"the transition matrix for step size {number_text(h)} is not finite"
    assert words in fmu.errors()[-1]
    np.testing.assert_array_equal(fmu.get("theta", "alpha", "theta_dot", "alpha_dot"), before)
    assert fmu.step_status(1e-3) == "ok"
    model = slfm.SLFM(slfm.INTERFACE.defaults())
    with pytest.raises(StepError, match=re.escape(words)):
        model.step(model.initial_state(), np.array([1.0]), h)


# --- parameters that pass their rules but give no usable model ---------------------------

@pytest.mark.parametrize("model, parameters, culprit, reason", UNUSABLE)
def test_unusable_parameters_are_refused_alike_naming_one(native, model, parameters, culprit, reason):
    expected = f"parameter {culprit} = {number_text(parameters[culprit])} is invalid: {reason}"
    with pytest.raises(ParameterError) as refused:
        MODELS[model](MODELS[model].interface.defaults() | parameters)
    assert str(refused.value) == expected
    fmu = native(model)
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    for name, value in parameters.items():
        fmu.set(name, value)
    with pytest.raises(FMICallException):
        fmu.slave.exitInitializationMode()
    assert fmu.errors()[-1] == expected
    # corrected, the same instance initialises and steps
    for name in parameters:
        fmu.set(name, MODELS[model].interface[name].start)
    fmu.slave.exitInitializationMode()
    assert fmu.step_status(1e-3) == "ok"


def test_large_but_usable_start_is_accepted_with_finite_energy():
    """1e150 rad/s: T ~ 1e299 J is still a double; the model is built (a step then fails)."""
    model = MODELS[AMM](MODELS[AMM].interface.defaults() | {"theta1_dot_start": 1e150})
    energy = model.observed(model.initial_state())[model.observed_names().index("energy")]
    assert math.isfinite(energy) and energy > 1e298


# --- integers ----------------------------------------------------------------------------

@pytest.mark.parametrize("value, words", [(1e10, "must be a whole 32-bit number"), (2.5, "must be a whole 32-bit number"),
                                          (math.inf, "must be a finite number")])
def test_integer_stored_out_of_range_never_gets_in(native, value, words):
    """Before initialisation a state may hold parameters that break their rules, but an
    Integer must still be a 32-bit whole number: fmi2GetInteger could not return it."""
    fmu = native(AMM)
    blob = Blob.parse(bytes(fmu.slave.serializeFMUstate(fmu.slave.getFMUstate())))
    assert blob.phase == 1
    blob.set_value(MODELS[AMM].interface["max_internal_steps"].value_reference, value)
    with pytest.raises(FMICallException):
        fmu.slave.deSerializeFMUstate(blob.bytes())
    assert f"field max_internal_steps = {number_text(value)} is invalid: {words}" in fmu.errors()[-1]
    assert fmu.slave.getInteger([MODELS[AMM].interface["max_internal_steps"].value_reference]) == [10000]


# --- the Python models check a saved state in the native FMUs' words --------------------

@pytest.mark.parametrize("model, damage, words", [
    (SLFM, lambda state, memory: state.__setitem__(2, math.nan), "field theta_dot = nan is invalid: must be a finite number"),
    (AMM, lambda state, memory: state.__setitem__(3, math.inf), "field delta12 = inf is invalid: must be a finite number"),
    (AMM, lambda state, memory: memory.__setitem__(0, 1e-300),
     "field next_internal_step (the integrator's memory) = 1e-300 is invalid: must be 0 (no step taken yet) or a "
     "finite step of at least 1e-12 s"),
    (AMM, lambda state, memory: memory.__setitem__(0, -1.0), "next_internal_step (the integrator's memory) = -1 is invalid"),
    (AMM, lambda state, memory: state.__setitem__(6, 1e200), "field energy = inf is invalid"),
])
def test_python_model_checks_a_saved_state_like_the_native_fmu(native, model, damage, words):
    python = MODELS[model](MODELS[model].interface.defaults())
    state, memory = list(python.initial_state()), [1e-3] if model == AMM else []
    assert python.saved_state_problem(state, memory) is None
    damage(state, memory)
    assert words in python.saved_state_problem(state, memory)
    fmu = native(model)
    fmu.initialize()
    fmu.step(1e-3, {})
    blob = Blob.parse(bytes(fmu.slave.serializeFMUstate(fmu.slave.getFMUstate())))
    blob.model = state + memory
    with pytest.raises(FMICallException):
        fmu.slave.deSerializeFMUstate(blob.bytes())
    assert words in fmu.errors()[-1]
