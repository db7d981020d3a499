"""Both AMM variants integrate at the tolerance a master gives in fmi2SetupExperiment
(pythonfmu 0.7.0 passes it on to Python), and it takes precedence over the parameter
`relative_tolerance`. Judged against the harness reference (scipy DOP853 at rtol 1e-11,
no FMU code): a looser tolerance must show as a larger error."""
from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu
from pulse_cases import pulse_case

from flexlink.catalog import MODELS
from flexlink.inputs.signals import input_table

AMM = "flexlink_tlfm_amm"
ANGLES = [v.name for v in MODELS[AMM].interface.outputs if v.unit == "rad"]


def worst_angle_error(result, reference) -> float:
    return max(float(np.max(np.abs(result[name] - reference[name]))) for name in ANGLES)


def simulate(fmu, master_tolerance, start_values=None):
    scenario, _ = pulse_case(AMM)
    grid = scenario.grid
    return simulate_fmu(str(fmu), stop_time=grid.stop, output_interval=grid.step,
                        relative_tolerance=master_tolerance, start_values=start_values or {},
                        input=input_table(scenario.inputs_of(AMM), grid))


@pytest.fixture(scope="module")
def runs(python_fmus, native_fmus):
    """Each variant at a master's 1e-6, and with the parameter at 1e-6 but a master's 1e-8."""
    fmus = {"python": python_fmus[AMM], "native": native_fmus[AMM]}
    return {(variant, case): simulate(fmu, *arguments)
            for variant, fmu in fmus.items()
            for case, arguments in {"master 1e-6": (1e-6,),
                                    "parameter 1e-6, master 1e-8": (1e-8, {"relative_tolerance": 1e-6})}.items()}


@pytest.mark.parametrize("variant", ["python", "native"])
@pytest.mark.slow  # validation runs
def test_a_masters_loose_tolerance_shows_in_the_error(variant, runs):
    reference = pulse_case(AMM)[1]
    loose = worst_angle_error(runs[variant, "master 1e-6"], reference)
    tight = worst_angle_error(runs[variant, "parameter 1e-6, master 1e-8"], reference)
    # 1e-6 per step costs about 1e-8 rad over the pulse, 1e-8 about 3e-11 rad
    assert 1e-9 < loose < 1e-6 and tight < 1e-10, (loose, tight)


@pytest.mark.slow  # validation runs
def test_the_two_variants_agree_at_the_same_master_tolerance(runs):
    python, native = runs["python", "master 1e-6"], runs["native", "master 1e-6"]
    assert max(float(np.max(np.abs(python[n] - native[n]))) for n in ANGLES) < 1e-12
