"""The harness's open-loop co-simulation master (harness/cs_master.py) against fmpy's
simulate_fmu, which it stands in for: the same samples bit for bit, the same columns, the
same failure."""
from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from flexlink.harness import runner
from flexlink.harness.cs_master import applies
from flexlink.harness.validate import load_scenarios, plan
from flexlink.inputs.fmu_archive import extract_fmu
from flexlink.inputs.signals import input_table
from harness_support import HARNESS, misbehaving_fmu


def case_of(fmu, scenario, tmp_path):
    (case,) = plan(load_scenarios([str(HARNESS / scenario)]), [fmu], tmp_path / "no-dist", None,
                   named_scenarios=True)
    return case, extract_fmu(case.fmu.path, tmp_path / "unpacked")


def by_fmpy(case, unzipped, log):
    """What the runner ran before: fmpy's own master."""
    grid = case.scenario.grid
    return simulate_fmu(str(unzipped), fmi_type="CoSimulation", start_time=grid.start, stop_time=grid.stop,
                        output_interval=grid.step, input=input_table(case.scenario.inputs_of(case.model), grid),
                        start_values=dict(case.scenario.start_values), output=list(case.scenario.tolerances),
                        debug_logging=True, logger=runner._fmu_logger(log))


@pytest.mark.parametrize("kind, model, scenario", [
    ("native", "flexlink_slfm", "slfm_square"),
    ("native", "flexlink_tlfm_decoupled", "tlfm_decoupled_pulse"),
    ("native", "flexlink_tlfm_amm", "tlfm_amm_pulse"),
    ("python", "flexlink_slfm", "slfm_pulse"),
    ("python", "flexlink_tlfm_decoupled", "tlfm_decoupled_square"),
])
def test_the_samples_are_fmpys_bit_for_bit(kind, model, scenario, request, tmp_path):
    fmus = request.getfixturevalue(f"{kind}_fmus")
    case, unzipped = case_of(fmus[model], scenario, tmp_path)
    grid = case.scenario.grid
    table = input_table(case.scenario.inputs_of(case.model), grid)
    assert applies(read_model_description(str(unzipped)), table, grid, list(case.scenario.tolerances))
    with open(tmp_path / "fmu.log", "w") as log:
        expected = by_fmpy(case, unzipped, log)
        got = runner._simulate(case, unzipped, log)
    assert got.dtype == expected.dtype  # time, then the outputs in the model description's order
    assert len(got) == grid.count + 1
    for name in expected.dtype.names:
        assert np.array_equal(got[name], expected[name]), name


def test_fmi3_and_model_exchange_stay_with_fmpy(fmi3_fmus, native_fmus, tmp_path):
    for fmu in (fmi3_fmus["flexlink_slfm"], native_fmus["flexlink_slfm"]):
        case, unzipped = case_of(fmu, "slfm_pulse", tmp_path / fmu.parent.name)
        grid = case.scenario.grid
        description = read_model_description(str(unzipped))
        if description.fmiVersion != "2.0":
            assert not applies(description, input_table(case.scenario.inputs_of(case.model), grid), grid,
                               list(case.scenario.tolerances))
    description.coSimulation = None  # an FMU without co-simulation (Model Exchange only)
    assert not applies(description, None, grid, ["theta"])


def test_a_refused_step_ends_as_with_fmpy(tmp_path):
    """An FMU whose doStep refuses from t = 0.5 s on: the same outcome as with fmpy's master,
    whatever pythonfmu reports for it (samples or an exception)."""
    (tmp_path / "build").mkdir()
    fmu = misbehaving_fmu(tmp_path / "build", "flexlink_test_cs_refuses", "return current_time < 0.5")
    case, unzipped = case_of(fmu, "slfm_pulse", tmp_path)
    outcomes = []
    for simulate in (by_fmpy, runner._simulate):
        with open(tmp_path / "fmu.log", "w") as log:
            try:
                result = simulate(case, unzipped, log)
                outcomes.append(("samples", result.dtype, [result[n].tolist() for n in result.dtype.names]))
            except Exception as error:
                outcomes.append(("error", type(error), str(error)))
    assert outcomes[0] == outcomes[1]
    if outcomes[0][0] == "samples":  # the run ends where the FMU stopped stepping
        assert outcomes[0][2][0][-1] == pytest.approx(0.5, abs=2e-3)
