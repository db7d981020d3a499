"""The controller FMUs against the laws of docs/controllers.md, written a second time here
(set-point profile, LQR, boundary-layer SMC, saturation, timing), on random measurements;
their refusals of bad parameters; FMU states; the modelDescriptions (co-simulation only).

Tolerance: the FMU and this file evaluate the same sums in a different order, so a control
agrees to 1e-12 of the size of its largest term (doubles, a few roundings)."""
from __future__ import annotations

import math
import zipfile
import zlib

import numpy as np
import pytest
from controller_laws import controls, joints_of, law, limit_of, name, random_measurements, reference
from fmi_session import FmuSession
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from flexlink.build.native import build_native_fmu
from flexlink.catalog import CONTROLLERS

H = 1e-3
ROUNDING = 1e-12
SMC = sorted(c for c in CONTROLLERS if CONTROLLERS[c].law == "smc")
LQR = sorted(c for c in CONTROLLERS if CONTROLLERS[c].law == "lqr")


# --- driving the FMUs -------------------------------------------------------------------

def session(fmu, parameters=None, start_time=0.0) -> FmuSession:
    fmu_session = FmuSession(fmu, "controller")
    fmu_session.initialize(parameters, start_time)
    return fmu_session


PROFILES = {  # parameters that make a short run cross the set-point's phases
    "step": lambda j: {name("setpoint", "_initial", j): 0.1, name("setpoint", "_final", j): -0.4,
                       name("setpoint", "_time", j): 0.05, name("move", "_duration", j): 0.0},
    "quintic": lambda j: {name("setpoint", "_initial", j): -0.2, name("setpoint", "_final", j): 0.6,
                          name("setpoint", "_time", j): 0.02, name("move", "_duration", j): 0.06},
}


@pytest.mark.parametrize("profile", sorted(PROFILES))
@pytest.mark.parametrize("identifier", sorted(CONTROLLERS))
def test_each_step_holds_the_law_of_the_measurements_at_its_start(identifier, profile, controller_fmus):
    """100 steps of random measurements, spread from tiny (inside the boundary layer, no
    saturation) to large (saturated): after doStep(t, h) the output is the law at t, the
    reference r(t + h), the surface s at t."""
    interface = CONTROLLERS[identifier].interface
    p = interface.defaults()
    for joint in joints_of(identifier):
        p |= PROFILES[profile](joint)
    rng = np.random.default_rng(zlib.crc32(f"{identifier} {profile}".encode()))
    fmu = session(controller_fmus[identifier], {k: v for k, v in p.items() if k in interface})
    seen = {"saturated": 0, "linear": 0, "in layer": 0, "outside layer": 0}
    t = 0.0
    for k in range(100):
        # half of them near the set-point: small errors, inside the boundary layer
        near = {j: reference(p, j, t)[0] for j in joints_of(identifier)} if k % 2 else None
        y = random_measurements(rng, identifier, 10.0 ** rng.uniform(-4, 1), near)
        fmu.step(H, y)
        for joint in joints_of(identifier):
            u, raw, s, size = law(identifier, p, joint, y, t)
            out = dict(zip(("u", "r", "s"), fmu.get(*controls(identifier, joint)) if identifier in SMC
                           else (*fmu.get(*controls(identifier, joint)[:2]), 0.0)))
            assert out["u"] == pytest.approx(u, abs=ROUNDING * max(size, 1.0)), (k, joint)
            assert out["r"] == pytest.approx(reference(p, joint, t + H)[0], abs=1e-14), (k, joint)
            assert out["s"] == pytest.approx(s, abs=ROUNDING * max(abs(s), 1.0)), (k, joint)
            seen["saturated" if abs(raw) > limit_of(identifier, p) else "linear"] += 1
            if identifier in SMC:
                seen["in layer" if abs(s) < p[name("boundary", "_layer", joint)] else "outside layer"] += 1
        t += H
    assert seen["saturated"] and seen["linear"]
    assert identifier in LQR or (seen["in layer"] and seen["outside layer"])


@pytest.mark.parametrize("identifier", sorted(CONTROLLERS))
def test_timing_initial_output_zero_and_no_direct_feedthrough(identifier, controller_fmus):
    p = CONTROLLERS[identifier].interface.defaults()
    start = 0.3  # past every default set-point's start
    fmu = session(controller_fmus[identifier], start_time=start)
    for joint in joints_of(identifier):
        u, r, s = controls(identifier, joint)
        assert fmu.get(u)[0] == 0.0
        assert fmu.get(r)[0] == pytest.approx(reference(p, joint, start)[0], abs=1e-15)
        if identifier in SMC:
            assert fmu.get(s)[0] == 0.0
    outputs = [name_ for joint in joints_of(identifier) for name_ in controls(identifier, joint)
               if identifier in SMC or not name_.startswith("surface")]
    rng = np.random.default_rng(7)
    before = fmu.get(*outputs)
    for _ in range(3):  # inputs set between steps never show before the next step
        y = random_measurements(rng, identifier, 0.1)
        for key, value in y.items():
            fmu.set(key, value)
        np.testing.assert_array_equal(fmu.get(*outputs), before)
        fmu.step(H)
        after = fmu.get(*outputs)
        for joint in joints_of(identifier):
            assert after[outputs.index(controls(identifier, joint)[0])] == pytest.approx(
                law(identifier, p, joint, y, fmu.time - H)[0], abs=1e-9)
        before = after


def test_the_step_set_point_switches_at_t0_up_to_rounding(controller_fmus):
    """A master whose time reaches t0 = 0.1 as 0.1 - 1e-15 (accumulated sums) still steps
    there: the reference after the step ending at t0 is the final value."""
    p = {"setpoint_initial": 0.0, "setpoint_final": 1.0, "setpoint_time": 0.1, "move_duration": 0.0}
    fmu = session(controller_fmus["flexlink_slfm_lqr"], p)
    t = 0.0
    while t + H < 0.1 - 5e-4:
        fmu.slave.doStep(currentCommunicationPoint=t, communicationStepSize=H)
        t += H
    assert t + H != 0.1 and abs(t + H - 0.1) < 1e-12  # ten additions of 0.001 fall short of 0.1
    assert fmu.get("theta_ref")[0] == 0.0
    fmu.slave.doStep(currentCommunicationPoint=t, communicationStepSize=H)
    assert fmu.get("theta_ref")[0] == 1.0


BAD = [  # (controller, parameters, the parameter named)
    ("flexlink_slfm_lqr", {"voltage_limit": 0.0}, "voltage_limit"),
    ("flexlink_slfm_lqr", {"gain_theta": math.inf}, None),  # refused by fmi2SetReal itself
    ("flexlink_tlfm_lqr", {"move2_duration": -1.0}, "move2_duration"),
    ("flexlink_tlfm_amm_lqr", {"torque_limit": -0.5}, "torque_limit"),
    ("flexlink_slfm_smc", {"switching_gain": 0.0}, "switching_gain"),
    ("flexlink_slfm_smc", {"boundary_layer": -1.0}, "boundary_layer"),
    ("flexlink_slfm_smc", {"surface_slope": 0.0}, "surface_slope"),
    # G = b_h + c_dr b_d = 0: b_d = -b_h in the SLFM, so c_dr = 1 cancels it
    ("flexlink_slfm_smc", {"surface_deflection_rate": 1.0}, "surface_deflection_rate"),
    ("flexlink_tlfm_smc", {"nominal_elbow_hub_acc_per_volt": 0.0, "nominal_elbow_deflection_acc_per_volt": 0.0},
     "nominal_elbow_hub_acc_per_volt"),
    ("flexlink_tlfm_amm_smc", {"move1_duration": 1e-300}, "move1_duration"),
]


@pytest.mark.parametrize("identifier, parameters, named", BAD)
def test_bad_parameters_are_refused_at_initialisation_naming_them(identifier, parameters, named, controller_fmus):
    fmu = FmuSession(controller_fmus[identifier], "controller")
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    if named is None:
        (key, value), = parameters.items()
        with pytest.raises(FMICallException):
            fmu.set(key, value)
        assert f"{key} = inf is not finite" in fmu.errors()[-1]
        return
    for key, value in parameters.items():
        fmu.set(key, value)
    with pytest.raises(FMICallException):
        fmu.slave.exitInitializationMode()
    assert fmu.errors()[-1].startswith(f"parameter {named} = ")
    # the instance is as it was: the defaults back, initialisation ends and the law runs
    defaults = CONTROLLERS[identifier].interface.defaults()
    for key in parameters:
        fmu.set(key, defaults[key])
    fmu.slave.exitInitializationMode()
    fmu.step(H)
    assert fmu.get(controls(identifier, joints_of(identifier)[0])[0])[0] == 0.0  # nothing measured: u = 0


@pytest.mark.parametrize("identifier", sorted(CONTROLLERS))
def test_fmu_state_round_trip_replays_the_held_outputs(identifier, controller_fmus):
    rng = np.random.default_rng(3)
    inputs = [random_measurements(rng, identifier, 0.3) for _ in range(40)]
    outputs = [n for j in joints_of(identifier) for n in controls(identifier, j)
               if identifier in SMC or not n.startswith("surface")]
    # parameters other than the defaults: the state carries them to the fresh instance
    limit = "torque_limit" if "amm" in identifier else "voltage_limit"
    changed = {limit: 0.7 * CONTROLLERS[identifier].interface.defaults()[limit]}
    fmu = session(controller_fmus[identifier], changed)
    for y in inputs[:20]:
        fmu.step(H, y)
    state = fmu.slave.getFMUstate()
    blob = fmu.slave.serializeFMUstate(state)
    saved_time, saved = fmu.time, fmu.get(*outputs)
    first = []
    for y in inputs[20:]:
        fmu.step(H, y)
        first.append(fmu.get(*outputs))
    fmu.slave.setFMUstate(state)
    fmu.time = saved_time
    np.testing.assert_array_equal(fmu.get(*outputs), saved)
    again = []
    for y in inputs[20:]:
        fmu.step(H, y)
        again.append(fmu.get(*outputs))
    np.testing.assert_array_equal(again, first)
    # the serialised state, into a fresh instance of the defaults, continues the same
    other = session(controller_fmus[identifier])
    other.slave.setFMUstate(other.slave.deSerializeFMUstate(blob))
    other.time = saved_time
    replay = []
    for y in inputs[20:]:
        other.step(H, y)
        replay.append(other.get(*outputs))
    np.testing.assert_array_equal(replay, first)


@pytest.mark.parametrize("value, words", [(10.5, "10.5 is invalid: must lie within the saturation limit"),
                                          (math.nan, "nan is invalid: must be a finite number")])
def test_a_forged_held_control_is_refused(value, words, controller_fmus):
    """The held control is the state: one beyond the saturation limit, or not a number, is no
    state of this FMU (a forged blob with a valid checksum); the instance is kept."""
    fmu = session(controller_fmus["flexlink_slfm_lqr"])
    fmu.step(H, {"theta": -10.0})  # saturates at +10 V
    assert fmu.get("V_m")[0] == 10.0
    blob = bytearray(fmu.slave.serializeFMUstate(fmu.slave.getFMUstate()))
    control = blob.rfind(np.float64(10.0).tobytes(), 0, len(blob) - 4)
    blob[control:control + 8] = np.float64(value).tobytes()
    blob[-4:] = zlib.crc32(bytes(blob[:-4])).to_bytes(4, "little")
    with pytest.raises(FMICallException):
        fmu.slave.deSerializeFMUstate(bytes(blob))
    assert f"V_m = {words}" in fmu.errors()[-1]
    assert fmu.get("V_m")[0] == 10.0


def test_a_step_whose_law_overflows_is_refused_and_keeps_the_state(controller_fmus):
    """Finite measurements and gains whose product is past the double range: the step is an
    error, the held control and the time stay."""
    fmu = session(controller_fmus["flexlink_slfm_lqr"], {"gain_theta": 1e300})
    fmu.step(H, {"theta": 1e-300})  # 1 V the other way: -gain_theta theta = -1
    assert fmu.get("V_m")[0] == pytest.approx(-1.0)
    fmu.set("theta", 1e10)
    assert fmu.step_status(H) == "error"
    assert "the law gives a non-finite control (-inf)" in fmu.errors()[-1]
    assert fmu.get("V_m")[0] == pytest.approx(-1.0)
    fmu.set("theta", 0.0)
    assert fmu.step_status(H) == "ok"  # at the same time: the failed step did not advance it


def fmi3_fmu(fmu_cache, identifier: str):
    """The controller's FMI 3.0 FMU with this machine's binary."""
    return fmu_cache.get(f"fmi3-host-{identifier}",
                         lambda out: build_native_fmu(identifier, out, "3.0", ("x86_64-linux",)))


@pytest.mark.parametrize("identifier", sorted(CONTROLLERS))
def test_co_simulation_only_and_no_validation_findings(identifier, controller_fmus, fmu_cache):
    fmi3 = fmi3_fmu(fmu_cache, identifier)
    for fmu in (controller_fmus[identifier], fmi3):
        assert validate_fmu(str(fmu)) == []
        description = read_model_description(str(fmu))
        assert description.modelExchange is None and description.coSimulation is not None
        assert description.outputs and all(output.dependencies == [] for output in description.outputs)
        with zipfile.ZipFile(fmu) as archive:
            assert not any(n.endswith(("fmi2_me.c", "dopri.c", "linear.c")) for n in archive.namelist())
    # every platform's binary in the FMI 2.0 FMU, as for the plants
    with zipfile.ZipFile(controller_fmus[identifier]) as archive:
        binaries = {n.split("/")[1] for n in archive.namelist() if n.startswith("binaries/")}
    assert binaries == {"linux64", "win64", "darwin64"}


def test_the_fmi3_fmu_runs_the_same_law(fmu_cache):
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave
    identifier = "flexlink_tlfm_amm_smc"
    fmu = fmi3_fmu(fmu_cache, identifier)
    description = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in description.modelVariables}
    slave = FMU3Slave(guid=description.instantiationToken, unzipDirectory=extract(str(fmu)),
                      modelIdentifier=description.coSimulation.modelIdentifier, instanceName="controller3")
    slave.instantiate()
    slave.enterInitializationMode(startTime=0.0)
    slave.exitInitializationMode()
    p = CONTROLLERS[identifier].interface.defaults()
    rng = np.random.default_rng(11)
    t = 0.0
    for _ in range(20):
        y = random_measurements(rng, identifier, 0.05)
        slave.setFloat64([refs[k] for k in y], list(y.values()))
        slave.doStep(currentCommunicationPoint=t, communicationStepSize=H)
        for joint in (1, 2):
            assert slave.getFloat64([refs[f"tau{joint}"]])[0] == pytest.approx(law(identifier, p, joint, y, t)[0],
                                                                              abs=1e-12)
        t += H
    slave.terminate()
    slave.freeInstance()


def test_model_exchange_instantiation_is_refused(controller_fmus):
    """A co-simulation-only FMU has no Model Exchange functions, and its fmi2Instantiate
    refuses the Model Exchange type."""
    from fmi_session import CALLBACKS
    from fmpy.fmi2 import fmi2ModelExchange
    slave = FmuSession(controller_fmus["flexlink_slfm_smc"], "controller").slave
    assert not hasattr(slave.dll, "fmi2GetDerivatives")
    component = slave.fmi2Instantiate(b"me#0", fmi2ModelExchange, slave.guid.encode(), b"file:///", CALLBACKS,
                                      False, True)
    assert not component


def test_the_amm_deflection_rates_are_the_derivatives_of_the_deflections(native_fmus):
    """alpha_i_dot against the central difference of alpha_i at a step of 1e-4 s (its error,
    h^2/6 times the third derivative, is about 1e-5 of alpha_dot for modes up to 16 Hz) while
    both torques drive the arm; not within 5 ms of a torque step, which excites the AMM's
    fast overdamped mode (1145 1/s, docs/controllers.md) whose third derivative is large."""
    fmu = session(native_fmus["flexlink_tlfm_amm"])
    h, rows = 1e-4, []
    for k in range(4000):
        torque = 0.3 if k < 1500 else -0.2
        fmu.step(h, {"tau1": torque, "tau2": -torque})
        rows.append(fmu.get("alpha1", "alpha2", "alpha1_dot", "alpha2_dot"))
    rows = np.array(rows)
    for i in (0, 1):
        difference = (rows[2:, i] - rows[:-2, i]) / (2 * h)
        rate = rows[1:-1, 2 + i]
        away = np.r_[50:1490, 1550:len(rate)]  # rows[k] is at (k + 1) h; the steps are at 0 and 0.15 s
        difference, rate = difference[away], rate[away]
        assert np.max(np.abs(rate)) > 0.05
        assert np.max(np.abs(difference - rate)) < 1e-4 * np.max(np.abs(rate))


# --- the responses docs/controllers.md quotes --------------------------------------------

def responses_table() -> list[list[str]]:
    from flexlink.paths import CHECKOUT
    page = (CHECKOUT / "docs" / "controllers.md").read_text()
    section = page.split("## Responses with the default parameters\n", 1)[1].split("\n## ", 1)[0]
    return [[cell.strip().strip("`") for cell in line.split("|")[1:-1]] for line in section.splitlines()
            if line.startswith("| `")]


def half_a_digit(text: str) -> float:
    """Half a unit of the last digit printed: how far a value rounded to `text` may be."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return 0.5 * 10.0 ** -decimals


@pytest.mark.parametrize("identifier", sorted(CONTROLLERS))
def test_the_quoted_default_responses_are_measured(identifier, controller_fmus, native_fmus):
    """Each controller's default loop, run by the harness's master, has the metrics the page
    quotes (to the digits printed)."""
    from fmi_session import extracted
    from flexlink.harness.loop_master import run_loop
    from flexlink.closed_loop import joint_metrics
    from flexlink.inputs.signals import Grid
    controller = CONTROLLERS[identifier]
    d = controller.interface.defaults()
    names = [v.name for v in controller.interface.outputs] + [role[m] for role in controller.joints for m in
                                                              ("theta", "alpha")]
    table = run_loop(extracted(native_fmus[controller.plant]), {}, extracted(controller_fmus[identifier]), {},
                     Grid(0.0, controller.interface.default_stop_time, H), names, lambda *args: None)
    rows = {row[1]: row[2:] for row in responses_table() if row[0] == identifier}
    assert set(rows) == {role["theta"] for role in controller.joints}
    for role in controller.joints:
        m = joint_metrics(role["theta"], table["time"], table[role["theta"]], table[role["alpha"]], table[role["control"]],
                          table[role["reference"]], d[role["setpoint_initial"]], d[role["setpoint_final"]],
                          d[role["setpoint_time"]])
        measured = (m.overshoot, m.settling_time, math.degrees(m.peak_deflection), m.peak_effort)
        for text, value in zip(rows[role["theta"]], measured):
            assert abs(float(text) - value) <= half_a_digit(text) * 1.0001, (role["theta"], text, value)
