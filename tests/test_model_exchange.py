"""FMI 2.0 Model Exchange of the native FMUs: the importer's solver integrates the models'
right-hand sides.

fmpy integrates each FMU with CVode and with explicit Euler; the C host (dev/host/host.c)
with classic RK4 under valgrind. Each result is held against a solution that shares no code
with the C model files: the harness reference data (scipy at tight tolerance) or, for Euler,
the same Euler recursion computed here from the Python models.
"""
from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu
from host_support import FMI_ERROR, FMI_OK, run_host
from host_support import table as host_table
from pulse_cases import pulse_scenario
from shared_cases import CASES, case, cvode_errors, input_table

from flexlink.catalog import CATALOG, MODELS

@pytest.mark.parametrize("model", sorted(MODELS))
def test_validate_fmu_reports_nothing(model, native_fmus):
    assert validate_fmu(str(native_fmus[model])) == []


@pytest.mark.parametrize("model, name", CASES)
def test_cvode_matches_the_reference(model, name, native_fmus):
    errors, bounds = cvode_errors(native_fmus[model], model, name)
    assert all(errors[n] <= bounds[n] for n in errors), {n: (errors[n], bounds[n]) for n in errors}


@pytest.mark.parametrize("model, name, parameter, factor", [
    ("flexlink_slfm", "slfm_square", "viscous_damping", 1.01),  # the weakest parameter there
    ("flexlink_tlfm_decoupled", "tlfm_decoupled_square", "elbow_deflection_acc_per_volt", 1.01),
    ("flexlink_tlfm_amm", "tlfm_amm_pulse", "payload_inertia", 1.01),  # the weakest AMM one
])
def test_a_one_percent_change_fails_the_bound(model, name, parameter, factor, native_fmus):
    changed = {parameter: MODELS[model].interface[parameter].start * factor}
    errors, bounds = cvode_errors(native_fmus[model], model, name, changed)
    assert max(errors[n] / bounds[n] for n in errors) > 3.0


# --- explicit Euler: the same recursion computed from the Python models -------------------

EULER_STEP = 1e-4  # s; fmpy's Euler takes one step per output interval
# Both sides evaluate the same recursion (x + h f(x, u) for Euler); they differ only in
# rounding (the summation order of f), which the damped recursion does not amplify beyond
# steps * eps * |x|, about 1e-11 |x|.
RECURSION_BOUND = 1e-9
# The recursion is checked step by step, so a run needs every kind of step, not the whole
# scenario: the first 1.6 s hold each input edge of both shapes (the doublet's rise, reversal
# and fall, the square's first three reversals) and the free motion after them. The same
# holds for the C host's RK4 (below), stepped under valgrind at 2-3 ms a step.
RECURSION_STOP = 1.6  # s


def held_inputs(scenario, model, times) -> np.ndarray:
    """Each input at each time, as fmpy applies it: after an event at that very time."""
    table = input_table(scenario, model)
    names = [v.name for v in MODELS[model].interface.inputs]
    rows = np.searchsorted(table["time"], times + 1e-9, side="right") - 1
    return np.column_stack([table[n][rows] for n in names])


def euler(f, x, u, h):
    return x + h * f(x, u)


def rk4(f, x, u, h):
    k1 = f(x, u)
    k2 = f(x + 0.5 * h * k1, u)
    k3 = f(x + 0.5 * h * k2, u)
    k4 = f(x + h * k3, u)
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def python_solution(model, scenario, times, method) -> dict[str, np.ndarray]:
    """One step of `method` per interval with the Python model's right-hand side and the
    inputs held over it; the model's outputs at every time."""
    python = MODELS[model](MODELS[model].interface.defaults())
    inputs = held_inputs(scenario, model, times)
    if hasattr(python, "a"):  # x' = A x + B u, the outputs are the state
        f = lambda x, u: python.a @ x + python.b @ u  # noqa: E731
    else:
        n = python.dynamics.n
        f = lambda x, u: python.dynamics.rhs(x, np.concatenate([u, np.zeros(n - 2)]))  # noqa: E731
    x = python.initial_state()
    observed = [python.observed(x)]
    for k in range(len(times) - 1):
        x = method(f, x, inputs[k], times[k + 1] - times[k])
        observed.append(python.observed(x))
    return dict(zip(python.observed_names(), np.array(observed).T))


def assert_same_recursion(outputs: dict[str, np.ndarray], expected: dict[str, np.ndarray]):
    for name, values in outputs.items():
        scale = np.max(np.abs(expected[name])) + 1.0
        assert np.max(np.abs(values - expected[name])) <= RECURSION_BOUND * scale, name


@pytest.mark.parametrize("model, name", CASES)
@pytest.mark.slow  # full-length runs of every case
def test_euler_is_the_euler_recursion_of_the_python_model(model, name, native_fmus):
    scenario, _ = case(name, model)
    outputs = [v.name for v in MODELS[model].interface.outputs]
    result = simulate_fmu(str(native_fmus[model]), fmi_type="ModelExchange", solver="Euler",
                          step_size=EULER_STEP, output_interval=EULER_STEP, record_events=False,
                          input=input_table(scenario, model), output=outputs, stop_time=RECURSION_STOP)
    assert_same_recursion({n: result[n] for n in outputs}, python_solution(model, scenario, result["time"], euler))


# --- the C host: RK4 at a fixed step, no Python in the process, valgrind ------------------

# RK4 at 1 ms is unstable for the AMM (its fastest coupled mode; the Python RK4 diverges
# there too): the host steps it at half the communication step.
RK4_DIVISION = {"flexlink_tlfm_amm": 2}


def me_scenario(model, unpacked):
    scenario = pulse_scenario(model, *unpacked[model])
    division = RK4_DIVISION.get(model, 1)
    scenario.step /= division
    scenario.steps *= division
    scenario.events = [(k * division, vr, value) for k, vr, value in scenario.events]
    scenario.states = len(MODELS[model].interface.continuous_states)
    return scenario


@pytest.mark.slow
@pytest.mark.parametrize("model", sorted(MODELS))
def test_host_rk4_is_the_rk4_recursion_of_the_python_model(model, host, unpacked, tmp_path):
    """RK4 at a fixed step is not exact (the decoupled elbow has a 521 1/s eigenvalue), so
    the host's result is held against the same RK4 recursion in Python."""
    scenario = me_scenario(model, unpacked)
    scenario.steps = round(RECURSION_STOP / scenario.step)  # the pulse's edges and free motion after them
    scenario.events = [event for event in scenario.events if event[0] < scenario.steps]
    times, outputs = host_table(run_host(host, scenario, "me", tmp_path), model)
    assert times[-1] == pytest.approx(RECURSION_STOP, abs=1e-12)
    pulse, _ = case(f"{CATALOG[model].case_prefix}_pulse", model)
    assert_same_recursion(outputs, python_solution(model, pulse, times, rk4))


ME_MISUSE = {"me_set_states_before_initialisation", "me_set_time_before_initialisation", "me_set_nan_state",
             "me_set_states_wrong_nx", "me_get_derivatives_wrong_nx", "me_get_derivatives_null",
             "me_set_nan_time", "me_event_indicators", "me_do_step", "me_new_discrete_states_in_continuous_time",
             "me_set_states_in_event_mode", "me_completed_step_in_event_mode", "me_get_states_of_cosimulation"}


@pytest.mark.slow
@pytest.mark.parametrize("model", sorted(MODELS))
def test_host_model_exchange_misuse_is_refused_with_a_message(model, host, unpacked, tmp_path):
    output = run_host(host, me_scenario(model, unpacked), "me_misuse", tmp_path)
    results = {name: [int(n) for n in numbers] for name, *numbers in map(str.split, output.splitlines())}
    assert set(results) == ME_MISUSE | {"me_states_kept", "me_get_derivatives"}
    for name in ME_MISUSE:
        status, logs = results[name]
        assert status == FMI_ERROR and logs >= 1, name
    assert results["me_states_kept"] == [1]  # after the NaN and the wrong nx
    assert results["me_get_derivatives"][0] == FMI_OK  # the instance still works
