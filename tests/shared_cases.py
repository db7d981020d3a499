"""Cases that several test modules run: the harness's pulse and square cases of every model
with fmpy's CVode, and the parameters that pass their rules but give no usable model."""
from __future__ import annotations

import numpy as np
from fmpy import simulate_fmu

from flexlink.catalog import CATALOG, MODELS
from flexlink.harness.refdata import load_reference
from flexlink.harness.scenario import load_scenario
from flexlink.paths import HARNESS

SLFM, DECOUPLED, AMM = "flexlink_slfm", "flexlink_tlfm_decoupled", "flexlink_tlfm_amm"

CASES = [(model, f"{CATALOG[model].case_prefix}_{shape}") for model in sorted(MODELS)
         for shape in ("pulse", "square")]

# CVode (BDF) keeps each step's local error below rtol |x| + atol with atol = rtol * nominal
# (fmpy's setting); the global error of these damped systems stays within two orders of
# magnitude of that, so an output may differ from the reference by 100 rtol (max|ref| + 1)
# in SI units. At rtol = 1e-9 that is 1e-7 to 3e-7: a 1 % parameter change moves some
# output by 1e-6 or more in every model (test_a_one_percent_change_fails_the_bound).
CVODE_RTOL = 1e-9
CVODE_FACTOR = 100.0


def case(name: str, model: str):
    """A harness case's scenario and its reference data for one model."""
    scenario = load_scenario(HARNESS / name / "scenario.toml")
    return scenario, load_reference(scenario, model).data


def input_table(scenario, model: str) -> np.ndarray:
    return np.genfromtxt(scenario.folder / f"{model}_in.csv", delimiter=",", names=True)


def cvode_errors(fmu, model, name, start_values=None, fmi_type="ModelExchange"):
    """max |FMU - reference| of each output, and the bound each must meet."""
    scenario, reference = case(name, model)
    outputs = [v.name for v in MODELS[model].interface.outputs]
    result = simulate_fmu(str(fmu), fmi_type=fmi_type, solver="CVode", relative_tolerance=CVODE_RTOL,
                          input=input_table(scenario, model), output=outputs,
                          output_interval=scenario.grid.step, stop_time=scenario.grid.stop,
                          start_values=start_values or {}, **({"record_events": False} if fmi_type == "ModelExchange" else {}))
    assert np.allclose(result["time"], reference["time"], rtol=0, atol=1e-9)
    errors = {n: np.max(np.abs(result[n] - reference[n])) for n in outputs}
    bounds = {n: CVODE_FACTOR * CVODE_RTOL * (np.max(np.abs(reference[n])) + 1.0) for n in outputs}
    return errors, bounds


# --- parameters that pass their rules but give no usable model ---------------------------

# (model, parameters, the parameter to name, why): each value is finite and inside its rule
UNUSABLE = [
    (SLFM, {"gear_ratio": 1e200}, "gear_ratio", "gives derived matrices or frequencies that are not finite"),
    # J_eq + J_m K_g^2 eta_g = 1e-200 and J_l = 1e-200: p4 = K_s (J_l + J) / (J_l J) overflows
    (SLFM, {"link_inertia": 1e-200, "hub_inertia": 1e-200, "rotor_inertia": 0.0}, "hub_inertia",
     "gives derived matrices or frequencies that are not finite"),
    (DECOUPLED, {"elbow_hub_acc_per_volt": 1e308, "elbow_hub_acc_per_deflection": 1e308},
     "elbow_hub_acc_per_deflection", "gives derived matrices or frequencies that are not finite"),
    (AMM, {"theta1_dot_start": 1e300}, "theta1_dot_start", "gives a non-finite initial energy"),
    (AMM, {"link2_length": 1e200}, "link2_length", "gives derived matrices or frequencies that are not finite"),
    (AMM, {"link1_density": 1e-200, "link1_length": 1e-200}, "link1_length",
     "gives derived matrices or frequencies that are not finite"),
    # hub 2 outweighs the links by 1e31: B0's smallest pivot is 1e-31 of its largest entry
    (AMM, {"hub2_mass": 1e30}, "hub2_mass", "gives an inertia matrix B0 that is singular in double precision"),
]
