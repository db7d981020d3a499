"""The native AMM FMU's own behaviour: every parameter has the Python model's effect, the
master's tolerance is used, and integration faults are refused without losing the state."""
from __future__ import annotations

import numpy as np
import pytest
from fmi_session import FmuSession
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2LastSuccessfulTime

from flexlink.inputs.signals import input_table
from flexlink.runtime.amm import INTERFACE, TLFMAmm
from pulse_cases import pulse_case

MODEL = "flexlink_tlfm_amm"
ANGLES = ("theta1", "theta2", "alpha1", "alpha2", "tip_angle1", "tip_angle2")
FREQUENCIES = ("natural_frequency11", "natural_frequency12", "natural_frequency13", "natural_frequency21",
               "natural_frequency22")
# away from every default, modes included: 3 modes on link 1, 1 on link 2
CHANGED = {"link1_length": 0.55, "link2_length": 0.45, "link1_density": 0.22, "link2_flexural_rigidity": 1.3,
           "hub1_inertia": 0.12, "hub2_inertia": 0.09, "hub2_mass": 0.9, "payload_mass": 0.2,
           "payload_inertia": 0.001, "modal_damping_ratio": 0.05, "modes_link1": 3, "modes_link2": 1,
           "theta2_start": 0.3, "delta11_start": 0.002, "delta13_dot_start": 0.01}


def pulse(fmu, stop=None, **options):
    scenario, reference = pulse_case(MODEL)
    grid = scenario.grid
    result = simulate_fmu(str(fmu), stop_time=stop or grid.stop, output_interval=grid.step,
                          input=input_table(scenario.inputs_of(MODEL), grid), **options)
    return result, reference[:len(result)]


@pytest.mark.slow  # AMM runs
def test_every_parameter_has_the_python_models_effect(native_fmus, python_fmus):
    """Held torques small enough for the first-order B(q) with these softer links."""
    recorded = list(ANGLES) + ["tip_x", "tip_y", "delta13", "delta21", *FREQUENCIES]
    held = {"tau1": 0.05, "tau2": -0.03}

    def run(fmu, parameters):
        return simulate_fmu(str(fmu), stop_time=1.0, output_interval=1e-3, output=recorded,
                            start_values=parameters | held)

    native, python = run(native_fmus[MODEL], CHANGED), run(python_fmus[MODEL], CHANGED)
    default = run(native_fmus[MODEL], {})
    for name in recorded:
        assert np.max(np.abs(native[name] - python[name])) < 1e-8, name
    # the changed parameters did change the motion, and link 1 has a third mode
    assert np.max(np.abs(native["theta1"] - default["theta1"])) > 1e-3
    assert np.max(np.abs(native["delta13"])) > 0 and native["natural_frequency13"][-1] > 0
    assert np.all(native["natural_frequency22"] == 0)


@pytest.mark.slow  # AMM runs
def test_master_tolerance_takes_precedence_and_tightening_it_helps(native_fmus):
    errors = []
    for tolerance in (1e-4, 1e-6, 1e-9):
        result, reference = pulse(native_fmus[MODEL], relative_tolerance=tolerance)
        errors.append(max(np.max(np.abs(result[n] - reference[n])) for n in ANGLES))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-7


@pytest.fixture
def session(native_fmus):
    fmu = FmuSession(native_fmus[MODEL])
    yield fmu
    fmu.close()


def status_of(call) -> int:
    try:
        call()
    except FMICallException as error:
        return error.status
    return 0


def test_integer_parameters_are_checked(session):
    slave, refs = session.slave, session.refs
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    assert status_of(lambda: slave.setReal([refs["modes_link1"]], [2.0])) == 3
    for bad in (0, 4):
        slave.setInteger([refs["modes_link1"]], [bad])
        assert status_of(slave.exitInitializationMode) == 3
    slave.setInteger([refs["modes_link1"]], [3])
    slave.setInteger([refs["max_internal_steps"]], [0])
    assert status_of(slave.exitInitializationMode) == 3
    slave.setInteger([refs["max_internal_steps"]], [10])
    slave.exitInitializationMode()
    assert slave.getInteger([refs["modes_link1"]]) == [3]
    messages = " ".join(session.errors())
    assert "modes_link1" in messages and "max_internal_steps" in messages


def test_too_many_substeps_is_an_error_that_keeps_the_state(session):
    session.initialize({"relative_tolerance": 1e-12}, start_time=0.0)
    session.step(1e-3, {"tau1": 0.42, "tau2": 0.42})
    before = session.get("theta1", "theta2", "delta11")
    state = session.slave.getFMUstate()
    # a 1 s communication step cannot be done in max_internal_steps (10000) at 1e-12
    assert session.step_status(1.0) == "error"
    assert np.array_equal(session.get("theta1", "theta2", "delta11"), before)
    assert session.slave.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(1e-3)
    assert any("internal steps" in message for message in session.errors())
    session.slave.setFMUstate(state)
    assert session.step_status(1e-3) == "ok"
    session.slave.freeFMUstate(state)


def test_indefinite_inertia_matrix_is_an_error(session):
    # a modal deflection of 1 m at theta2 = 90 deg is far outside the first-order B(q),
    # whose smallest eigenvalue is then negative (checked on the Python model)
    start = {"theta2_start": np.pi / 2, "delta11_start": 1.0, "delta21_start": 1.0}
    python = TLFMAmm(INTERFACE.defaults() | start)
    assert np.linalg.eigvalsh(python.dynamics.inertia(python.initial_state()[:6])).min() < 0
    session.initialize(start)
    assert session.step_status(1e-3, current_time=0.0) == "error"
    assert any("positive definite" in message for message in session.errors())
