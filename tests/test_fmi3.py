"""FMI 3.0 variants of the native FMUs (dist/fmi3): the same models, names and value
references as FMI 2.0, as co-simulation and as Model Exchange."""
from __future__ import annotations

import numpy as np
import pytest
from ctypes import POINTER, c_double

from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu
from test_model_exchange import CASES, case, cvode_errors, input_table

from flexlink.catalog import MODELS
from flexlink.harness.cases import dist_fmus


@pytest.mark.parametrize("model", sorted(MODELS))
def test_validate_fmu_reports_nothing(model, fmi3_fmus):
    assert validate_fmu(str(fmi3_fmus[model])) == []


@pytest.mark.parametrize("model", sorted(MODELS))
def test_same_variables_as_fmi2_and_the_declared_capabilities(model, fmi3_fmus, native_fmus):
    fmi3 = read_model_description(str(fmi3_fmus[model]))
    fmi2 = read_model_description(str(native_fmus[model]))
    names = lambda d: {v.name: (v.valueReference, v.causality, v.variability, v.unit, v.start)  # noqa: E731
                       for v in d.modelVariables}
    assert names(fmi3) == names(fmi2) | {"time": (0, "independent", "continuous", "s", None)}
    assert fmi3.instantiationToken == fmi2.guid
    assert fmi3.coSimulation.canHandleVariableCommunicationStepSize and not fmi3.coSimulation.hasEventMode
    for interface in (fmi3.coSimulation, fmi3.modelExchange):
        assert interface.canGetAndSetFMUstate and interface.canSerializeFMUstate  # fmpy keeps the FMI 2.0 names
    types = {v.name: v.type for v in fmi3.modelVariables}
    interface = MODELS[model].interface
    assert {types[v.name] for v in interface.variables if v.type == "Real"} == {"Float64"}
    assert [d.variable.name for d in fmi3.derivatives] == [s.derivative for s in interface.continuous_states]
    assert [d.variable.derivative.name for d in fmi3.derivatives] == [s.name for s in interface.continuous_states]
    assert {u.variable.name for u in fmi3.outputs} == {v.name for v in interface.outputs}
    assert float(fmi3.defaultExperiment.stepSize) == interface.default_step_size
    angles = [v for v in fmi3.modelVariables if v.unit == "rad" and v.displayUnit == "deg"]
    assert angles and all(v.declaredType is None for v in angles)


@pytest.mark.parametrize("model, name", CASES)
def test_cosimulation_meets_the_harness_bounds(model, name, fmi3_fmus):
    """The bounds of the scenario, which the FMI 2.0 co-simulation FMUs meet and which a 1 %
    parameter change fails (tests/test_harness_defects.py)."""
    scenario, reference = case(name, model)
    outputs = list(scenario.tolerances)
    result = simulate_fmu(str(fmi3_fmus[model]), fmi_type="CoSimulation", input=input_table(scenario, model),
                          output=outputs, output_interval=scenario.grid.step, stop_time=scenario.grid.stop)
    assert np.allclose(result["time"], reference["time"], rtol=0, atol=1e-9)
    for n in outputs:
        assert np.max(np.abs(result[n] - reference[n])) <= scenario.tolerances[n].max_abs, n


@pytest.mark.parametrize("model, name", CASES)
def test_model_exchange_cvode_matches_the_reference(model, name, fmi3_fmus):
    errors, bounds = cvode_errors(fmi3_fmus[model], model, name)
    assert all(errors[n] <= bounds[n] for n in errors), {n: (errors[n], bounds[n]) for n in errors}


def test_a_one_percent_change_fails_the_model_exchange_bound(fmi3_fmus):
    model = "flexlink_tlfm_amm"
    errors, bounds = cvode_errors(fmi3_fmus[model], model, "tlfm_amm_pulse", {"payload_inertia": 0.000505})
    assert max(errors[n] / bounds[n] for n in errors) > 3.0


def opened(kind, fmu, messages):
    description = read_model_description(str(fmu))
    instance = kind(guid=description.instantiationToken, unzipDirectory=extract(str(fmu)),
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName="instance")
    instance.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    return instance, {v.name: v.valueReference for v in description.modelVariables}


def pointer(array: np.ndarray):
    return array.ctypes.data_as(POINTER(c_double))


def refused(call, messages) -> str:
    before = len(messages)
    with pytest.raises(FMICallException):
        call()
    assert len(messages) > before
    return messages[-1]


def test_cosimulation_bad_input_is_an_error_and_keeps_the_state(fmi3_fmus):
    messages = []
    slave, vr = opened(FMU3Slave, fmi3_fmus["flexlink_slfm"], messages)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.setFloat64([vr["V_m"]], [1.0])
    slave.doStep(0.0, 0.01)
    before = slave.getFloat64([vr["theta"], vr["V_m"], vr["time"]])
    assert "not finite" in refused(lambda: slave.setFloat64([vr["V_m"]], [float("nan")]), messages)
    assert "step size" in refused(lambda: slave.doStep(0.01, -1e-3), messages)
    assert "does not match" in refused(lambda: slave.doStep(0.5, 1e-3), messages)
    assert "independent variable" in refused(lambda: slave.setFloat64([vr["time"]], [1.0]), messages)
    assert slave.getFloat64([vr["theta"], vr["V_m"], vr["time"]]) == before == [before[0], 1.0, 0.01]
    slave.terminate()
    slave.freeInstance()


def test_model_exchange_bad_input_is_an_error_and_keeps_the_state(fmi3_fmus):
    messages = []
    model, vr = opened(FMU3Model, fmi3_fmus["flexlink_tlfm_amm"], messages)
    n = model.getNumberOfContinuousStates()
    assert n == 16 and model.getNumberOfEventIndicators() == 0
    model.enterInitializationMode()
    model.exitInitializationMode()
    model.updateDiscreteStates()
    model.enterContinuousTimeMode()
    x = (np.arange(n) + 1.0) * 1e-3
    model.setContinuousStates(pointer(x), n)
    kept = np.zeros(n)
    model.getContinuousStates(pointer(kept), n)
    # theta1, theta2 and the two used modes of each link are taken; delta13, delta23 stay 0
    assert np.array_equal(kept != 0, [True] * 4 + [False] + [True] * 2 + [False] + [True] * 4 + [False]
                          + [True] * 2 + [False])
    bad = kept.copy()
    bad[3] = np.nan
    assert "not finite" in refused(lambda: model.setContinuousStates(pointer(bad), n), messages)
    assert "nx = 15" in refused(lambda: model.setContinuousStates(pointer(kept), n - 1), messages)
    model.enterEventMode()
    assert "event mode" in refused(lambda: model.setContinuousStates(pointer(kept), n), messages)
    now = np.zeros(n)
    model.getContinuousStates(pointer(now), n)
    assert np.array_equal(now, kept)
    model.terminate()
    model.freeInstance()


def test_the_harness_runs_fmi3_in_both_interfaces(fmi3_fmus, tmp_path):
    (tmp_path / "fmi3").mkdir()
    (tmp_path / "fmi3" / fmi3_fmus["flexlink_slfm"].name).symlink_to(fmi3_fmus["flexlink_slfm"])
    fmus = dist_fmus(tmp_path)
    assert [(f.label, f.interface) for f in fmus] == [
        ("fmi3/flexlink_slfm_native FMI 3.0 CS", "CoSimulation"),
        ("fmi3/flexlink_slfm_native FMI 3.0 ME", "ModelExchange")]
