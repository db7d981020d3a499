"""The flexlink_tlfm_amm pythonfmu FMU through raw FMI calls (fmpy), against scipy's DOP853
integrating the model's equations between the input discontinuities."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from fmi_session import FmuSession
from flexlink.harness.reference import integrate_held
from flexlink.runtime.amm import INTERFACE, TLFMAmm
from flexlink.runtime.slave import CRC_SIZE, seal

MODEL = "flexlink_tlfm_amm"
# The first 2 s of the harness's 5 s cases: the whole pulse with the motion after it, and the
# square's first three reversals. The harness holds this FMU over the whole 5 s to its
# committed references (test_harness_run.py's full run).
STOP = 2.0
ANGLES = ["theta1", "theta2", "alpha1", "alpha2", "tip_angle1", "tip_angle2"]
OUTPUTS = ANGLES + ["theta1_dot", "theta2_dot"]


def square(t: float) -> float:
    """The thesis's square wave: +-0.2 N.m at 1 Hz, high first."""
    return 0.2 if math.floor(2.0 * t + 1e-9) % 2 == 0 else -0.2


def pulse(t: float) -> float:
    return 0.42 if t < 0.5 - 1e-9 else (-0.42 if t < 1.0 - 1e-9 else 0.0)


SCENARIOS = {"square": square, "pulse": pulse}
EDGES = {"square": np.arange(0.5, STOP, 0.5), "pulse": np.array([0.5, 1.0])}


def reference_angles(times: np.ndarray, torque) -> np.ndarray:
    """DOP853 at rtol 1e-11, atol 1e-13, restarted at every input edge; angles as OUTPUTS."""
    model = TLFMAmm(INTERFACE.defaults())
    n = model.dynamics.n

    def rhs(t, y, u):
        force = np.zeros(n)
        force[:2] = u
        return model.dynamics.rhs(y, force)

    inputs = np.array([[torque(t)] * 2 for t in times[:-1]])
    states = integrate_held(rhs, model.initial_state(), times, inputs, rtol=1e-11, atol=1e-13)
    alpha1 = states[:, 2:4] @ model.link1.tip_value / model.link1.length
    alpha2 = states[:, 4:6] @ model.link2.tip_value / model.link2.length
    th1, th2 = states[:, 0], states[:, 1]
    return np.column_stack([th1, th2, alpha1, alpha2, th1 + alpha1, th1 + alpha1 + th2 + alpha2,
                            states[:, n], states[:, n + 1]])


@pytest.fixture(scope="module")
def references():
    grid = np.round(np.arange(0, STOP + 1e-12, 1e-3), 12)
    return grid, {name: reference_angles(grid, torque) for name, torque in SCENARIOS.items()}


@pytest.fixture
def session(open_fmu):
    return lambda name="amm": open_fmu(MODEL, name)


def initialize_with_integers(fmu: FmuSession, integers: dict[str, int]) -> None:
    """Initialisation with Integer parameters (FmuSession.set writes Reals only)."""
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    fmu.slave.setInteger([fmu.refs[name] for name in integers], list(integers.values()))
    fmu.slave.exitInitializationMode()


def run(fmu: FmuSession, times: np.ndarray, torque) -> np.ndarray:
    rows = [fmu.get(*OUTPUTS)]
    for t, t_next in zip(times[:-1], times[1:]):
        u = torque(t)
        fmu.step(t_next - t, {"tau1": u, "tau2": u})
        rows.append(fmu.get(*OUTPUTS))
    return np.array(rows)


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.slow  # AMM runs at tight tolerances
def test_fmu_matches_tight_reference_and_tolerance_tightens(session, references, scenario):
    grid, reference = references
    errors = {}
    for tolerance in (1e-8, 1e-6):  # the default, then a looser one
        fmu = session()
        fmu.initialize({"relative_tolerance": tolerance})
        result = run(fmu, grid, SCENARIOS[scenario])
        errors[tolerance] = np.abs(result - reference[scenario])[:, :len(ANGLES)].max()
    assert errors[1e-8] < 1e-6, errors
    assert errors[1e-8] < errors[1e-6] / 10, errors


@pytest.mark.slow  # long AMM runs against a tight reference
def test_variable_communication_steps(session, references):
    grid, reference = references
    rng = np.random.default_rng(7)
    # random points on the 1 ms grid (steps from 1 ms to 40 ms), every input edge included
    picks = set(np.cumsum(rng.integers(1, 40, 400)).tolist())
    picks |= {int(round(e * 1000)) for e in EDGES["square"]}
    last = int(round(STOP * 1000))
    index = np.array(sorted({0, last} | {k for k in picks if k < last}))
    fmu = session()
    fmu.initialize()
    result = run(fmu, grid[index], square)
    assert np.abs(result - reference["square"][index])[:, :len(ANGLES)].max() < 1e-6


def test_model_description_is_valid(python_fmus):
    assert validate_fmu(str(python_fmus[MODEL])) == []


def test_rollback_and_serialised_state_replay_bit_identically(session):
    fmu = session()
    fmu.initialize({"theta2_start": 0.3, "delta11_start": 0.01})
    times = np.round(np.arange(0, 0.6001, 1e-3), 12)
    run(fmu, times[:301], square)
    state = fmu.slave.getFMUstate()
    blob = fmu.slave.serializeFMUstate(state)
    assert json.loads(bytes(blob)[:-CRC_SIZE].decode())["memory"], "the integrator memory is saved"
    first = run(fmu, times[300:], square)
    fmu.slave.setFMUstate(state)
    fmu.time = times[300]
    second = run(fmu, times[300:], square)
    fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(blob))
    fmu.time = times[300]
    third = run(fmu, times[300:], square)
    fmu.slave.freeFMUstate(state)
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(first, third)


def test_reset_returns_to_the_initial_state(session):
    fmu = session()
    times = np.round(np.arange(0, 0.2001, 1e-3), 12)
    fmu.initialize({"delta21_start": 0.005})
    first = run(fmu, times, pulse)
    fmu.slave.reset()
    fmu.time = 0.0
    assert np.all(fmu.get(*OUTPUTS) == 0.0)
    fmu.initialize({"delta21_start": 0.005})
    np.testing.assert_array_equal(first, run(fmu, times, pulse))


def test_modes_per_link_is_an_integer_parameter(session):
    fmu = session()
    initialize_with_integers(fmu, {"modes_link1": 3, "modes_link2": 1})
    assert fmu.get("natural_frequency13")[0] > 30.0 and fmu.get("natural_frequency22")[0] == 0.0
    fmu.step(1e-3, {"tau1": 0.2, "tau2": 0.2})
    assert fmu.get("theta1")[0] > 0.0 and not fmu.errors()


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_torque_is_rejected_and_the_state_kept(session, bad):
    fmu = session()
    fmu.initialize()
    fmu.step(1e-3, {"tau1": 0.2, "tau2": 0.2})
    before = fmu.get(*OUTPUTS)
    fmu.set("tau2", bad)
    assert fmu.step_status(1e-3) == "discard"
    assert any("tau2" in m and repr(bad) in m for m in fmu.errors()), fmu.errors()
    np.testing.assert_array_equal(fmu.get(*OUTPUTS), before)
    assert fmu.step_status(1e-3) == "ok"


def test_too_many_substeps_is_a_discard_with_the_state_kept(session):
    fmu = session()
    initialize_with_integers(fmu, {"max_internal_steps": 20})
    fmu.step(1e-3, {"tau1": 0.2, "tau2": 0.2})
    before = fmu.get(*OUTPUTS)
    assert fmu.step_status(0.5) == "discard"
    assert any("more than 20 internal steps" in m for m in fmu.errors()), fmu.errors()
    np.testing.assert_array_equal(fmu.get(*OUTPUTS), before)
    assert fmu.step_status(1e-3) == "ok"


def test_start_whose_energy_overflows_is_refused_at_initialisation(session):
    fmu = session()
    fmu.initialize({"theta1_dot_start": 1e160})  # (1e160)**2 J overflows
    assert any("ExitInitializationMode" in m and "non-finite" in m and "energy" in m
               for m in fmu.errors()), fmu.errors()
    assert fmu.step_status(1e-3) == "discard"


def test_step_size_underflow_is_a_discard_with_the_state_kept(session):
    fmu = session()
    # bent at the elbow, no internal step resolves this rate (finite energy, 1e200 J)
    fmu.initialize({"theta1_dot_start": 1e100, "theta2_start": 0.5})
    before = fmu.get(*OUTPUTS)
    assert fmu.step_status(1e-3) == "discard"
    assert any("fell below the minimum" in m for m in fmu.errors()), fmu.errors()
    np.testing.assert_array_equal(fmu.get(*OUTPUTS), before)


def test_non_finite_state_is_refused_and_the_state_kept(session):
    fmu = session()
    fmu.initialize()
    fmu.step(1e-3, {"tau1": 0.2, "tau2": 0.2})
    before = fmu.get(*OUTPUTS)
    saved = json.loads(bytes(fmu.slave.serializeFMUstate(fmu.slave.getFMUstate()))[:-CRC_SIZE].decode())
    saved["state"][3] = float("nan")  # a corrupt state from a file
    fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(seal(json.dumps(saved).encode())))
    np.testing.assert_array_equal(fmu.get(*OUTPUTS), before)
    assert fmu.step_status(1e-3) == "discard"  # reports the refused restore
    assert any("field delta12 = nan is invalid: must be a finite number" in m for m in fmu.errors()), fmu.errors()
    np.testing.assert_array_equal(fmu.get(*OUTPUTS), before)
    assert fmu.step_status(1e-3) == "ok"  # from the kept state


@pytest.mark.parametrize("name, value, cause", [
    ("link1_length", 0.0, "must be positive"), ("link2_density", -0.2, "must be positive"),
    ("link1_flexural_rigidity", 0.0, "must be positive"), ("payload_mass", -0.1, "negative"),
    ("hub2_inertia", -1.0, "negative"), ("link1_density", 1e-310, "frequency equation"),
])
def test_invalid_parameter_or_root_failure_is_rejected(session, name, value, cause):
    fmu = session()
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    fmu.set(name, value)
    fmu.slave.exitInitializationMode()
    assert any(name in m and cause in m for m in fmu.errors()), fmu.errors()
    assert fmu.step_status(1e-3) == "discard"


def test_mode_count_out_of_range_is_rejected(session):
    fmu = session()
    initialize_with_integers(fmu, {"modes_link2": 4})
    assert any("modes_link2" in m and "at most 3" in m for m in fmu.errors()), fmu.errors()
    assert fmu.step_status(1e-3) == "discard"


def test_instances_of_every_model_run_together_independently(open_fmu):
    """Two AMM instances with different start states, interleaved with the linear FMUs in one
    process, each reproduce their run alone."""
    times = np.round(np.arange(0, 0.3001, 1e-3), 12)
    alone = open_fmu(MODEL, "alone")
    alone.initialize({"theta2_start": 0.3})
    expected = run(alone, times, square)
    amm = {start: open_fmu(MODEL, f"amm-{start}") for start in (0.3, 0.0)}
    linear = [open_fmu("flexlink_slfm", "slfm"), open_fmu("flexlink_tlfm_decoupled", "tlfm")]
    for start, fmu in amm.items():
        fmu.initialize({"theta2_start": start})
    for fmu in linear:
        fmu.initialize()
    rows = {start: [fmu.get(*OUTPUTS)] for start, fmu in amm.items()}
    for t, t_next in zip(times[:-1], times[1:]):
        linear[0].step(t_next - t, {"V_m": 1.0})
        linear[1].step(t_next - t, {"V_m1": 1.0, "V_m2": -1.0})
        for start, fmu in amm.items():
            fmu.step(t_next - t, {"tau1": square(t), "tau2": square(t)})
            rows[start].append(fmu.get(*OUTPUTS))
    np.testing.assert_array_equal(np.array(rows[0.3]), expected)
    assert np.abs(np.array(rows[0.0]) - expected).max() > 0.1  # the other start differs
    assert linear[0].get("theta")[0] > 0.0 and linear[1].get("theta2")[0] < 0.0
