"""The native FMUs in a C host with no Python in the process, under valgrind memcheck.

The host (dev/host/host.c) dlopens each binary, initialises, steps the pulse scenario,
rolls back, restores a serialised state, resets and frees. Its outputs are compared with the
harness reference data (harness/<model>_pulse). In a second mode it calls the FMU wrongly in
every way the issue lists.
"""
from __future__ import annotations

import pytest
from host_support import FMI_ERROR, FMI_OK, run_host, table
from pulse_cases import assert_matches_reference, pulse_scenario

from flexlink.catalog import MODELS
from c_host import HostScenario
from flexlink.runtime.errors import ParameterError


# Non-physical parameter values; each is checked to be refused by the Python model too.
INVALID = {
    "flexlink_tlfm_amm": {"link1_length": 0.0, "link2_flexural_rigidity": -1.0, "hub2_mass": -0.5,
                          "relative_tolerance": 0.0, "delta13_start": 0.01},
    "flexlink_slfm": {"gear_efficiency": 1.5, "link_inertia": 0.0, "armature_resistance": -1.0,
                      "viscous_damping": -0.1},
    "flexlink_tlfm_decoupled": {"shoulder_hub_acc_per_deflection": -1.0,
                                "elbow_deflection_acc_per_deflection": 1.0,
                                "shoulder_hub_acc_per_hub_rate": 1.0},
}


@pytest.mark.slow
@pytest.mark.parametrize("model", sorted(MODELS))
def test_host_run_matches_reference_and_replays(model, host, unpacked, tmp_path):
    scenario = pulse_scenario(model, *unpacked[model])
    times, outputs = table(run_host(host, scenario, "run", tmp_path), model)  # with the three replays
    assert len(times) == scenario.steps + 1 and len(outputs) == len(scenario.outputs)
    assert_matches_reference(model, times, outputs)


def misuse_scenario(model: str, unpacked) -> HostScenario:
    interface = MODELS[model].interface
    scenario = pulse_scenario(model, *unpacked[model])
    scenario.invalid = [(interface[name].value_reference, value) for name, value in INVALID[model].items()]
    scenario.fixed = [interface.parameters[0].value_reference]
    other = next(m for m in sorted(unpacked) if m != model)
    scenario.foreign = unpacked[other]
    return scenario


@pytest.mark.parametrize("model", sorted(MODELS))
def test_invalid_parameters_are_invalid_for_the_python_model_too(model):
    for name, value in INVALID[model].items():
        parameters = MODELS[model].interface.defaults() | {name: value}
        with pytest.raises(ParameterError):
            MODELS[model](parameters)


# cases that must succeed, and refusals that cannot be logged (no instance or no logger to log through)
SUCCEEDS = {"exit_initialisation_after_correction", "deserialize_own", "set_own_state", "step_after_misuse"}
SILENT = {"instantiate_null_callbacks", "null_instance", "do_step_without_logger"}


@pytest.mark.slow
@pytest.mark.parametrize("model", sorted(MODELS))
def test_host_misuse_is_refused_with_a_message(model, host, unpacked, tmp_path):
    scenario = misuse_scenario(model, unpacked)
    output = run_host(host, scenario, "misuse", tmp_path)
    results = {}
    for line in output.splitlines():
        name, *numbers = line.split()
        results[name] = [float(n) for n in numbers]
    invalid_cases = {f"invalid_parameter_{vr}" for vr, _ in scenario.invalid}
    expected_cases = {
        "instantiate_null_callbacks", "instantiate_wrong_guid", "instantiate_unknown_type",
        "do_step_without_logger",
        "do_step_before_initialisation", "exit_initialisation_before_enter",
        "setup_experiment_in_initialisation", "get_unknown_vr", "set_unknown_vr",
        "exit_initialisation_after_correction", "set_nan_input", "set_inf_input",
        "set_fixed_parameter_after_initialisation", "set_output", "get_integer_of_real", "set_boolean",
        "zero_step", "negative_step", "nan_step", "time_mismatch", "null_instance", "null_vr",
        "null_value", "null_state_pointer", "set_null_state", "serialize_into_null",
        "serialize_into_short_buffer", "deserialize_truncated", "deserialize_header_only",
        "deserialize_foreign", "set_foreign_state", "deserialize_own", "set_own_state",
        "step_after_misuse"} | invalid_cases
    statuses = {name: values for name, values in results.items() if len(values) == 2}
    assert set(statuses) == expected_cases
    for name, (status, logs) in statuses.items():
        if name in SUCCEEDS:
            assert status == FMI_OK, name
        else:
            assert status == FMI_ERROR, name
            assert logs >= (0 if name in SILENT else 1), name
    # the rejected NaN and inf never reached the input, which keeps its start value
    assert results["input_after_rejections"] == [0.0]
    assert results["restored_is_null"] == [1.0]
