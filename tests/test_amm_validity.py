"""Where the AMM FMUs run and how they fail: the payload sweep on the harness pulse, a tiny
first step, three modes per link on the square wave, and a short pythonfmu result refused
by the harness. Both variants, through fmpy."""
from __future__ import annotations

import functools
import re
import shutil

import numpy as np
import pytest
from fmi_session import FmuSession
from fmpy import simulate_fmu

from flexlink.harness.reference import reference_result
from flexlink.harness.scenario import load_scenario
from flexlink.inputs.signals import input_table
from harness_support import HARNESS, run_cli
from flexlink.runtime.amm import INTERFACE
from pulse_cases import pulse_case

MODEL = "flexlink_tlfm_amm"
ANGLES = ["theta1", "theta2", "alpha1", "alpha2", "tip_angle1", "tip_angle2"]
VARIANTS = ("native", "python")


@pytest.fixture(scope="module")
def fmus(native_fmus, python_fmus):
    return {"native": native_fmus[MODEL], "python": python_fmus[MODEL]}


def simulate(fmu, scenario, start_values, stop=None):
    """Run a scenario through raw FMI calls, stopping at the first refused step: (time
    reached, outputs ANGLES at every point reached, logged error messages, last status).

    Not fmpy's simulate_fmu with a logger: that replaces the one logger fmpy's proxy keeps
    for the whole process, which the other tests' sessions rely on."""
    session = FmuSession(fmu, "validity")
    try:
        session.slave.setupExperiment(startTime=0.0)
        session.slave.enterInitializationMode()
        for name, value in start_values.items():
            if INTERFACE[name].type == "Integer":
                session.slave.setInteger([session.refs[name]], [int(value)])
            else:
                session.set(name, value)
        session.slave.exitInitializationMode()
        grid, signals = scenario.grid, scenario.inputs_of(MODEL)
        rows, status = [session.get(*ANGLES)], "ok"
        for k in range(int(round(((stop or grid.stop) - grid.start) / grid.step))):
            for signal in signals:
                session.set(signal.name, signal.value_at_index(k))
            status = session.step_status(grid.step)
            if status != "ok":
                break
            rows.append(session.get(*ANGLES))
        rows = np.array(rows)
        return session.time, {name: rows[:, j] for j, name in enumerate(ANGLES)}, \
            session.errors(), status
    finally:
        session.close()


@pytest.fixture(scope="module")
def tight_solution():
    """The 0.12 kg pulse by scipy DOP853 at rtol 1e-11 on the dense equations of motion
    (the harness's reference solver; neither the FMU integrator nor its reduced solve)."""
    scenario, _ = pulse_case(MODEL)
    scenario = type(scenario)(**{**scenario.__dict__, "start_values": {"payload_mass": 0.12}})
    return reference_result(scenario, MODEL)[1]


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.slow  # a sweep of AMM runs
def test_payload_sweep_runs_to_the_end_where_the_first_order_model_holds(fmus, variant,
                                                                         tight_solution):
    """0.11 and 0.12 kg run the 5 s pulse (0.10 kg, the nominal, is the harness's pulse case,
    which the full validation runs on both variants against the committed reference). At
    0.12 kg a trial stage leaves the region where the first-order B(q) is positive definite;
    that trial is now rejected and retried, and the run agrees with the tight solution
    within the harness bound (1e-6 rad)."""
    scenario, committed = pulse_case(MODEL)
    maxima = [committed["theta2"].max()]  # the nominal 0.10 kg, by the reference solver
    for payload in (0.11, 0.12):
        reached, result, messages, status = simulate(fmus[variant], scenario,
                                                     {"payload_mass": payload})
        assert status == "ok" and reached == pytest.approx(5.0), (payload, messages)
        assert len(result["theta2"]) == 5001
        if payload == 0.12:
            for name in ANGLES:
                assert np.abs(result[name] - tight_solution[name]).max() < 1e-6, (payload, name)
        maxima.append(result["theta2"].max())
    # a heavier payload swings the elbow less (50.46, 49.91, 49.38 deg measured)
    assert maxima[0] > maxima[1] > maxima[2]


@functools.cache
def tight_failure_interval(payload: float) -> tuple[float, float]:
    """The input segment in which the harness's reference solver (scipy DOP853 at rtol 1e-11
    on the dense equations, not the FMU's integrator) gives up on the pulse at `payload`."""
    scenario, _ = pulse_case(MODEL)
    scenario = type(scenario)(**{**scenario.__dict__, "start_values": {"payload_mass": payload}})
    with pytest.raises(RuntimeError, match="reference integration failed") as failed:
        reference_result(scenario, MODEL)
    start, end = re.search(r"failed on \[([^,]+), ([^\]]+)\]", str(failed.value)).groups()
    return float(start), float(end)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("payload, fails_at", [(0.15, 0.494), (0.30, 0.327)])
@pytest.mark.slow  # a validation run of the AMM
def test_payload_beyond_the_first_order_model_fails_naming_the_inertia_matrix(
        fmus, variant, payload, fails_at):
    """Where the first-order B(q) turns singular (a tight scipy run of the same equations
    fails there too), the native FMU refuses the step with fmi2Error and the pythonfmu one
    with fmi2Discard, keeping the state. The message names B(q), its smallest eigenvalue
    and the untruncated model."""
    scenario, _ = pulse_case(MODEL)
    reached, _, messages, status = simulate(fmus[variant], scenario, {"payload_mass": payload})
    assert status == ("error" if variant == "native" else "discard")
    assert reached == pytest.approx(fails_at, abs=1e-9)
    start, end = tight_failure_interval(payload)
    assert start - scenario.grid.step <= reached <= end
    failure = next(m for m in messages if "near-singular" in m)
    assert "smallest eigenvalue" in failure and "inertia_model = 1" in failure


@pytest.mark.slow  # a pythonfmu AMM run
def test_fmpy_returns_a_short_pythonfmu_result_without_raising(fmus):
    """The trap the harness guards against: after fmi2Discard, fmpy's simulate_fmu stops and
    returns the rows it has."""
    scenario, _ = pulse_case(MODEL)
    grid = scenario.grid
    result = simulate_fmu(str(fmus["python"]), stop_time=grid.stop, output_interval=grid.step,
                          input=input_table(scenario.inputs_of(MODEL), grid),
                          start_values={"payload_mass": 0.3}, output=["theta2"])
    assert result["time"][-1] == pytest.approx(0.327) and len(result) < 400


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.slow  # a validation run of the AMM
def test_three_modes_per_link_fail_naming_a_near_singular_inertia_matrix(fmus, variant):
    """The nominal +-0.2 N.m square with 3 modes per link: the first-order B(q) becomes
    near-singular at t = 1.343 s (smallest eigenvalue about 1e-7 and falling, against 1.6e-5
    at rest); the message says so instead of only "step-size underflow"."""
    scenario = load_scenario(HARNESS / "tlfm_amm_square" / "scenario.toml")
    reached, _, messages, status = simulate(fmus[variant], scenario,
                                            {"modes_link1": 3, "modes_link2": 3}, stop=1.5)
    assert status != "ok" and reached == pytest.approx(1.343, abs=1e-9)
    failure = next(m for m in messages if "B(q)" in m)
    assert "near-singular" in failure and "fell below the minimum" in failure
    smallest = float(failure.split("smallest eigenvalue ")[1].split()[0])
    assert 0 < smallest < 1e-6


@pytest.mark.parametrize("variant", VARIANTS)
def test_a_tiny_first_step_does_not_poison_later_steps(fmus, variant):
    """A first doStep of 1e-13 s (below the 1e-12 s minimum internal step) is taken, and the
    following 1 ms steps run and give what they give without it."""
    tiny, plain = FmuSession(fmus[variant], "tiny"), FmuSession(fmus[variant], "plain")
    try:
        tiny.initialize()
        plain.initialize()
        assert tiny.step_status(1e-13) == "ok"
        for _ in range(100):
            tiny.step(1e-3, {"tau1": 0.42, "tau2": 0.42})
            plain.step(1e-3, {"tau1": 0.42, "tau2": 0.42})
        assert not tiny.errors()
        assert np.abs(tiny.get(*ANGLES) - plain.get(*ANGLES)).max() < 1e-9
        assert abs(plain.get("theta1")[0]) > 1e-3
    finally:
        tiny.close()
        plain.close()


@pytest.mark.slow  # a validation run of the AMM
def test_harness_refuses_a_short_pythonfmu_result(python_fmus, tmp_path, capsys):
    """The untruncated scenario with the first-order model: the pythonfmu FMU discards the
    step at t = 0.327 s and fmpy hands back the rows up to there without an exception. The
    harness must report that as a failure, not compare the rows it got."""
    case = tmp_path / "tlfm_amm_untruncated_pulse"
    shutil.copytree(HARNESS / "tlfm_amm_untruncated_pulse", case)
    scenario = case / "scenario.toml"
    scenario.write_text(scenario.read_text().replace("inertia_model = 1", "inertia_model = 0"))
    code, out, err = run_cli(capsys, "validate", "--fmu", python_fmus[MODEL], "--scenario", case,
                             "--report", tmp_path / "report")
    assert code != 0
    assert "stopped at t = 0.327 s before stop = 5 s" in out + err
