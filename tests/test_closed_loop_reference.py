"""The closed-loop reference data against second derivations: the sampled loop of a linear
plant solved exactly (scipy's expm, the law written in matrix form here), the timing of the
contract, the metrics against closed-form step responses, and the scenario checks."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from flexlink.catalog import MODELS
from flexlink.closed_loop import joint_metrics
from flexlink.harness.loop_metrics import case_metrics
from flexlink.harness.scenario import load_scenario
from flexlink.inputs.csvio import read_csv
from flexlink.inputs.errors import InputError
from harness_support import HARNESS

LINEAR = ("slfm_lqr_step", "tlfm_lqr_move", "slfm_smc_step", "tlfm_smc_move")


def committed(case: str):
    scenario = load_scenario(HARNESS / case / "scenario.toml")
    return scenario, read_csv(scenario.folder / f"{scenario.loop.plant}_ref.csv")


def sampled_plant(plant: str, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Phi, Gamma of the plant's state space with the input held over a step (scipy's expm)."""
    a, b = MODELS[plant](MODELS[plant].interface.defaults()).state_space()
    n, m = b.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = a, b
    transition = expm(augmented * h)
    return transition[:n, :n], transition[:n, n:]


def quintic(t: float, initial: float, final: float, t0: float, duration: float) -> tuple[float, float, float]:
    """r, r_dot and r_ddot of the minimum-jerk move, from the polynomial's coefficients."""
    if duration == 0:
        return (initial if t < t0 else final), 0.0, 0.0
    tau = np.clip((t - t0) / duration, 0.0, 1.0)
    move = final - initial
    return (initial + move * np.polyval([6, -15, 10, 0, 0, 0], tau), move * np.polyval([30, -60, 30, 0, 0], tau) / duration,
            move * np.polyval([120, -180, 60, 0], tau) / duration**2)


def joint_values(values: dict, joint: str) -> dict:
    """A joint's parameters without its number: gain1_theta -> gain_theta."""
    return {name.replace(joint, "", 1) if joint else name: v for name, v in values.items()
            if not joint or joint in name.split("_")[0]}


def lqr_in_matrix_form(p, values, x, a, b, r, r_dot, r_ddot) -> float:
    gains = np.array([p["gain_theta"], p["gain_alpha"], p["gain_theta_dot"], p["gain_alpha_dot"]])
    return -gains @ (x - np.array([r, 0.0, r_dot, 0.0]))


def smc_in_matrix_form(p, values, x, a, b, r, r_dot, r_ddot) -> float:
    """With c = (slope, deflection, 1, deflection_rate): s = c (x - x_r), and on the nominal
    model (here the plant itself) s_dot = c A x + c b u - slope r_dot - r_ddot; the law sets
    s_dot = -k clamp(s / phi)."""
    c = np.array([p["surface_slope"], p["surface_deflection"], 1.0, p["surface_deflection_rate"]])
    s = c @ (x - np.array([r, 0.0, r_dot, 0.0]))
    drift = c @ a @ x - p["surface_slope"] * r_dot - r_ddot
    return -(drift + p["switching_gain"] * np.clip(s / p["boundary_layer"], -1, 1)) / (c @ b)


LAW_IN_MATRIX_FORM = {"lqr": lqr_in_matrix_form, "smc": smc_in_matrix_form}


def stage_matrices(plant: str, joint: int) -> tuple[np.ndarray, np.ndarray]:
    a, b = MODELS[plant](MODELS[plant].interface.defaults()).state_space()
    rows = slice(4 * joint, 4 * joint + 4)
    return a[rows, rows], b[rows, joint]


@pytest.mark.parametrize("case", LINEAR)
@pytest.mark.slow  # closed-loop runs
def test_linear_reference_is_the_exactly_sampled_loop(case):
    """x_k+1 = Phi x_k + Gamma u_k with u_0 = 0 and u_k+1 = sat(law(x_k, r(t_k))): the loop
    the contract's timing describes, solved exactly, with the law in matrix form (the LQR's
    -K (x - x_r); the SMC's s_dot = -k clamp(s / phi) on the plant's own A and b). The
    committed reference (scipy DOP853 between samples, the scalar law of control_laws.py)
    is within 1e-9 of it, saturation and the boundary layer included."""
    scenario, reference = committed(case)
    values = scenario.loop.controller_values()
    law = LAW_IN_MATRIX_FORM[scenario.loop.controller.rsplit("_", 1)[1]]
    joints = [""] if scenario.loop.plant == "flexlink_slfm" else ["1", "2"]
    phi, gamma = sampled_plant(scenario.loop.plant, scenario.grid.step)
    stages = [stage_matrices(scenario.loop.plant, i) for i in range(len(joints))]
    x, u = np.zeros(4 * len(joints)), np.zeros(len(joints))
    states = [x]
    for t in scenario.grid.times()[:-1]:
        command = []
        for i, joint in enumerate(joints):
            p = joint_values(values, joint)
            r = quintic(t, p["setpoint_initial"], p["setpoint_final"], p["setpoint_time"], p["move_duration"])
            a, b = stages[i]
            command.append(np.clip(law(p, values, x[4 * i:4 * i + 4], a, b, *r),
                                   -values["voltage_limit"], values["voltage_limit"]))
        x, u = phi @ x + gamma @ u, np.array(command)
        states.append(x)
    states = np.array(states)
    names = [v.name for v in MODELS[scenario.loop.plant].interface.outputs]
    for j, name in enumerate(names):
        assert np.max(np.abs(reference[name] - states[:, j])) < 1e-9, name
    controls = [n for n in reference.dtype.names if n.startswith("V_m")]
    assert max(np.max(np.abs(reference[n])) for n in controls) <= values["voltage_limit"]


def test_the_controller_output_lags_one_step():
    """The plant rests until the first sample that sees the step (t = 0.1 s); the control
    computed there, -K (x - x_r) = K_theta r_final at rest, is published at 0.101 s and moves
    the plant from then on."""
    scenario, reference = committed("slfm_lqr_step")
    values = scenario.loop.controller_values()
    k = int(round(0.1 / scenario.grid.step))
    assert np.all(reference["V_m"][:k + 1] == 0.0) and np.all(reference["theta"][:k + 2] == 0.0)
    expected = np.clip(values["gain_theta"] * values["setpoint_final"], -values["voltage_limit"], values["voltage_limit"])
    assert reference["V_m"][k + 1] == pytest.approx(expected, rel=1e-12)
    assert reference["theta"][k + 2] > 0


def second_order_step(zeta: float, omega: float, t: np.ndarray) -> np.ndarray:
    root = math.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * omega * t) * (np.cos(omega * root * t) + zeta / root * np.sin(omega * root * t))


def test_metrics_of_a_second_order_step_response():
    """Overshoot exp(-zeta pi / sqrt(1 - zeta^2)), the 2 % settling time of the envelope
    bound and the zero steady-state error of y = 1 - e^(-zeta w t)(cos + ...)."""
    zeta, omega = 0.3, 10.0
    t = np.linspace(0, 5, 500_001)
    y = second_order_step(zeta, omega, t)
    u = np.ones_like(t)
    m = joint_metrics("theta", t, y, 0.1 * y, u, np.ones_like(t), 0.0, 1.0, 0.0)
    assert m.overshoot == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-6)
    # the last excursion out of the 2 % band lies below the envelope's bound
    envelope = -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * omega)
    assert 0.8 * envelope < m.settling_time <= envelope
    assert abs(m.steady_state_error) < 1e-6 and m.peak_effort == 1.0 and m.rms_effort == 1.0
    assert m.peak_deflection == pytest.approx(0.1 * np.max(y))
    # IAE of |1 - y| for this response, by the error's own integral on a finer rule
    assert m.iae == pytest.approx(np.sum(np.abs(1 - y)[:-1]) * (t[1] - t[0]), rel=1e-4)


def test_reference_metrics_of_the_slfm_step():
    """What the reference says the LQR does: zero steady-state error (a type-1 plant under
    state feedback to x_r = (r, 0, 0, 0)), an overshoot of a few per cent, within the limit."""
    scenario, reference = committed("slfm_lqr_step")
    (m,) = case_metrics(scenario.loop, reference)
    assert abs(m.steady_state_error) < 1e-8 and 0 < m.overshoot < 10 and m.settling_time < 1.0
    assert m.peak_effort == scenario.loop.controller_parameters["voltage_limit"]  # saturated


HEAD = ('description = "x"\nstop = 1.0\nstep = 1e-3\n[plant]\nmodel = "flexlink_slfm"\n'
        '[outputs.theta]\nmax_abs = 1e-8\n[controller]\nmodel = "flexlink_slfm_lqr"\n')   # 9 lines
# (what follows the head, the line the message must name (None: the file only), its text)
BAD = [
    ('[controller.parameters]\nvoltage_limit = "ten"\n', 11, "[controller.parameters] voltage_limit: 'ten' is not a finite number"),
    ('[plant.parameters]\nlink_stiffness = -1.0\n', 11, "[plant.parameters] link_stiffness: -1.0 must be positive"),
    ('[metrics]\nsettling_band = 2.0\n', 11, "[metrics] settling_band: 2.0 must be a fraction of the move below 1"),
    ('[outputs.tau1]\nmax_abs = 1.0\n', 10, "[outputs.tau1]: 'tau1' is not an output of flexlink_slfm or flexlink_slfm_lqr"),
    ('[inputs.V_m]\nshape = "constant"\nvalue = 1.0\n', None, "inputs: a closed-loop case has no inputs: its controller "
     "drives the plant's inputs"),
]
WRONG_CONTROLLER = [("flexlink_tlfm_lqr", "flexlink_tlfm_lqr closes the loop on flexlink_tlfm_decoupled, not on flexlink_slfm"),
                    ("flexlink_slfm_pid", "unknown controller 'flexlink_slfm_pid'")]


def scenario_file(tmp_path, text: str):
    path = tmp_path / "case" / "scenario.toml"
    path.parent.mkdir()
    path.write_text(text)
    return path


@pytest.mark.parametrize("tail, line, message", BAD, ids=[b[2].split(":")[0] for b in BAD])
def test_bad_closed_loop_scenarios_are_refused_with_file_and_line(tmp_path, tail, line, message):
    path = scenario_file(tmp_path, HEAD + tail)
    with pytest.raises(InputError) as error:
        load_scenario(path)
    where = f"{path}:{line}: " if line else f"{path}: "
    assert str(error.value) == where + message


@pytest.mark.parametrize("controller, message", WRONG_CONTROLLER)
def test_a_controller_for_another_plant_is_refused(tmp_path, controller, message):
    path = scenario_file(tmp_path, HEAD.replace("flexlink_slfm_lqr", controller))
    with pytest.raises(InputError) as error:
        load_scenario(path)
    assert str(error.value).startswith(f"{path}:9: [controller] model: {message}")


def jacobian(f, x0: np.ndarray, eps: float = 1e-7) -> np.ndarray:
    return np.array([(f(x0 + eps * e) - f(x0 - eps * e)) / (2 * eps) for e in np.eye(len(x0))]).T


@pytest.mark.slow  # closed-loop AMM runs
def test_amm_reference_of_a_small_move_is_the_linearised_sampled_loop():
    """A 1e-3 rad move of the AMM under its SMC: the nonlinear closed-loop reference against
    the AMM linearised at rest (central differences of its equations of motion), sampled
    exactly by scipy's expm, under the SMC in matrix form on its nominal models. Inside the
    boundary layer and below the torque limit the loop is then linear; what is left is the
    plant's nonlinearity, of second order in the move: measured 3e-7 of each signal's peak."""
    from flexlink.closed_loop import law_of
    from flexlink.harness.loop_reference import loop_reference
    from flexlink.harness.reference import continuous_model
    from flexlink.inputs.signals import Grid
    scenario = load_scenario(HARNESS / "tlfm_amm_smc_move" / "scenario.toml")
    loop, grid, move = scenario.loop, Grid(0.0, 1.5, 1e-3), 1e-3
    values = {**loop.controller_values(), "setpoint1_final": move, "setpoint2_final": 1.5 * move,
              "setpoint1_time": 0.1, "setpoint2_time": 0.1, "move1_duration": 0.5, "move2_duration": 0.5}
    reference = loop_reference(loop.plant, {}, loop.controller, values, grid)
    model = continuous_model(loop.plant, {})
    n = len(model.initial_state)
    a = jacobian(lambda x: model.rhs(0.0, x, np.zeros(2)), np.zeros(n))
    b = jacobian(lambda u: model.rhs(0.0, np.zeros(n), u), np.zeros(2))
    c = jacobian(lambda x: np.asarray(model.outputs(x)), np.zeros(n))
    augmented = np.zeros((n + 2, n + 2))
    augmented[:n, :n], augmented[:n, n:] = a, b
    transition = expm(augmented * grid.step)
    names = list(model.output_names)
    joints = law_of(loop.controller).joints
    x, u, outputs = np.zeros(n), np.zeros(2), []
    for t in grid.times():
        y = c @ x
        outputs.append(y)
        command = []
        for i, joint in enumerate(joints):
            p = joint_values(values, str(i + 1))
            nominal = lambda name: values[f"nominal_{joint.stage}_{name}"]  # noqa: E731
            a_joint = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                                [0, nominal("hub_acc_per_deflection"), nominal("hub_acc_per_hub_rate"),
                                 nominal("hub_acc_per_deflection_rate")],
                                [0, nominal("deflection_acc_per_deflection"), nominal("deflection_acc_per_hub_rate"),
                                 nominal("deflection_acc_per_deflection_rate")]])
            b_joint = np.array([0, 0, nominal("hub_acc_per_torque"), nominal("deflection_acc_per_torque")])
            measured = np.array([y[names.index(joint.measurement(w))] for w in ("theta", "alpha", "theta_dot", "alpha_dot")])
            r = quintic(t, p["setpoint_initial"], p["setpoint_final"], p["setpoint_time"], p["move_duration"])
            command.append(smc_in_matrix_form(p, values, measured, a_joint, b_joint, *r))
        x, u = transition[:n, :n] @ x + transition[:n, n:] @ u, np.array(command)
    outputs = np.array(outputs)
    assert max(np.max(np.abs(reference[f"surface{i}"])) / values[f"boundary{i}_layer"] for i in (1, 2)) < 0.01
    for name in ("theta1", "theta2", "alpha1", "alpha2", "theta1_dot", "theta2_dot", "alpha1_dot", "alpha2_dot"):
        peak = np.max(np.abs(reference[name]))
        assert np.max(np.abs(reference[name] - outputs[:, names.index(name)])) < 1e-5 * peak, name
