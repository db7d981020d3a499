"""The SLFM and decoupled-TLFM pythonfmu FMUs, driven through fmpy like any FMI master."""
import json
import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from flexlink.catalog import MODELS
from flexlink.harness.reference import integrate_held
from flexlink.runtime import slfm, tlfm_decoupled
from flexlink.runtime.errors import number_text
from flexlink.runtime.slave import CRC_SIZE, seal


LINEAR = {"flexlink_slfm": slfm, "flexlink_tlfm_decoupled": tlfm_decoupled}
STOP = 2.0


def states_of(module):
    return [v.name for v in module.INTERFACE.outputs]


def input_at(module, t):
    """A pulse on the first input and a 2 Hz square wave on the second, if any (V)."""
    names = [v.name for v in module.INTERFACE.inputs]
    values = [1.0 if t < 0.5 - 1e-12 else 0.0, 1.0 if int(np.floor(t * 4 + 1e-9)) % 2 == 0 else -1.0]
    return dict(zip(names, values))


def reference(module, times):
    a, b = module.state_space(module.INTERFACE.defaults())
    inputs = np.array([list(input_at(module, t).values()) for t in times[:-1]])
    return integrate_held(lambda t, x, u: a @ x + b @ u, np.zeros(a.shape[0]), times, inputs)


def steps_ending_on_edges(h, stop=STOP):
    return np.full(int(round(stop / h)), h)


def variable_steps(seed=3, stop=STOP):
    """Random steps between 0.1 ms and 20 ms that land exactly on every 0.25 s edge."""
    rng = np.random.default_rng(seed)
    steps = []
    for start in np.arange(0, stop, 0.25):
        sizes = rng.uniform(1e-4, 2e-2, size=200)
        cut = np.searchsorted(np.cumsum(sizes), 0.25)
        sizes = sizes[:cut]
        steps.extend(sizes.tolist() + [0.25 - sizes.sum()])
    return np.array([s for s in steps if s > 0])


@pytest.fixture
def session(open_fmu):
    return open_fmu


@pytest.mark.parametrize("model", LINEAR)
@pytest.mark.parametrize("steps", [pytest.param(steps_ending_on_edges(1e-4), marks=pytest.mark.slow),  # 30 000 steps
                                   steps_ending_on_edges(1e-3),
                                   steps_ending_on_edges(1e-2), variable_steps()],
                         ids=["h=1e-4", "h=1e-3", "h=1e-2", "variable"])
def test_fmu_matches_independent_solution(session, model, steps):
    module = LINEAR[model]
    fmu = session(model)
    fmu.initialize()
    outputs = states_of(module)
    result = fmu.run(steps, lambda t: input_at(module, t), outputs)
    times = np.concatenate([[0.0], np.cumsum(steps)])
    expected = reference(module, times)
    angles = [i for i, v in enumerate(module.INTERFACE.outputs) if v.unit == "rad"]
    assert np.max(np.abs(result[:, angles] - expected[:, angles])) <= 1e-9
    assert np.max(np.abs(result[:, angles])) > 0.05  # the run really moved the arm


@pytest.mark.parametrize("model", LINEAR)
def test_model_description_is_valid_and_complete(python_fmus, model):
    assert validate_fmu(str(python_fmus[model])) == []
    with zipfile.ZipFile(python_fmus[model]) as archive:
        xml = archive.read("modelDescription.xml").decode()
    assert "<InitialUnknowns>" in xml and "<UnitDefinitions>" in xml
    assert 'displayUnit="deg"' in xml and 'stopTime="5.0"' in xml and 'stepSize="0.001"' in xml
    assert 'canGetAndSetFMUstate="true"' in xml and 'canSerializeFMUstate="true"' in xml


@pytest.mark.parametrize("model", LINEAR)
def test_rollback_and_serialised_state_replay_bit_identically(session, model):
    module = LINEAR[model]
    fmu = session(model)
    fmu.initialize()
    outputs = states_of(module)
    for _ in range(300):
        fmu.step(1e-3, input_at(module, fmu.time))
    saved_time = fmu.time
    state = fmu.slave.getFMUstate()
    blob = fmu.slave.serializeFMUstate(state)
    first = fmu.run(np.full(400, 1e-3), lambda t: input_at(module, t), outputs)
    fmu.slave.setFMUstate(state)
    fmu.time = saved_time
    second = fmu.run(np.full(400, 1e-3), lambda t: input_at(module, t), outputs)
    fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(blob))
    fmu.time = saved_time
    third = fmu.run(np.full(400, 1e-3), lambda t: input_at(module, t), outputs)
    fmu.slave.freeFMUstate(state)
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(first, third)


@pytest.mark.parametrize("model", LINEAR)
def test_reset_returns_to_the_initial_state(session, model):
    module = LINEAR[model]
    fmu = session(model)
    outputs = states_of(module)
    fmu.initialize({outputs[0] + "_start": 0.1})
    first = fmu.run(np.full(200, 1e-3), lambda t: input_at(module, t), outputs)
    fmu.slave.reset()
    assert np.all(fmu.get(*outputs) == 0.0)  # reset also restores the default parameters
    fmu.initialize({outputs[0] + "_start": 0.1})
    again = fmu.run(np.full(200, 1e-3), lambda t: input_at(module, t), outputs)
    np.testing.assert_array_equal(first, again)
    assert first[0, 0] == 0.1


def test_instances_and_models_run_side_by_side_independently(session):
    alone = {}
    for model, module in LINEAR.items():
        fmu = session(model, "alone")
        fmu.initialize()
        alone[model] = fmu.run(np.full(300, 1e-3), lambda t: input_at(module, t), states_of(module))
    together = {f"{m}-{k}": session(m, f"{m}-{k}") for m in LINEAR for k in range(2)}
    for s in together.values():
        s.initialize()
    quiet = together["flexlink_slfm-1"]  # gets no input: must stay at rest
    rows = {m: [s.get(*states_of(LINEAR[m.rsplit("-", 1)[0]]))] for m, s in together.items()}
    for _ in range(300):
        for name, s in together.items():
            module = LINEAR[name.rsplit("-", 1)[0]]
            s.step(1e-3, {} if s is quiet else input_at(module, s.time))
            rows[name].append(s.get(*states_of(module)))
    np.testing.assert_array_equal(np.array(rows["flexlink_slfm-0"]), alone["flexlink_slfm"])
    np.testing.assert_array_equal(np.array(rows["flexlink_tlfm_decoupled-1"]),
                                  alone["flexlink_tlfm_decoupled"])
    assert np.all(np.array(rows["flexlink_slfm-1"]) == 0.0)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_input_is_rejected_and_the_state_kept(session, bad):
    fmu = session("flexlink_slfm")
    fmu.initialize()
    fmu.step(1e-3, {"V_m": 1.0})
    before = fmu.get("theta", "alpha", "theta_dot", "alpha_dot")
    fmu.set("V_m", bad)
    assert fmu.step_status(1e-3) == "discard"
    assert any("V_m" in m and repr(bad) in m for m in fmu.errors())
    np.testing.assert_array_equal(fmu.get("theta", "alpha", "theta_dot", "alpha_dot"), before)
    # the input kept its last good value, 1 V, and stepping goes on from the kept state
    assert fmu.step_status(1e-3) == "ok"
    twin = session("flexlink_slfm", "twin")
    twin.initialize()
    twin.step(1e-3, {"V_m": 1.0})
    twin.step(1e-3)
    np.testing.assert_array_equal(fmu.get("theta"), twin.get("theta"))


@pytest.mark.parametrize("h, current, cause", [
    (0.0, None, "step size 0.0"), (-1e-3, None, "step size -0.001"),
    (float("nan"), None, "step size nan"), (1e-3, 0.5, "0.5 does not match the FMU time 0.001"),
])
def test_bad_step_size_or_time_is_rejected_and_the_state_kept(session, h, current, cause):
    fmu = session("flexlink_tlfm_decoupled")
    fmu.initialize()
    fmu.step(1e-3, {"V_m1": 1.0, "V_m2": -1.0})
    before = fmu.get("theta1", "theta2")
    assert fmu.step_status(h, current) == "discard"
    assert any(cause in m for m in fmu.errors()), fmu.errors()
    np.testing.assert_array_equal(fmu.get("theta1", "theta2"), before)
    assert fmu.step_status(1e-3) == "ok"


@pytest.mark.parametrize("model, name, value", [
    ("flexlink_slfm", "link_inertia", -1e-3), ("flexlink_slfm", "gear_efficiency", 1.5),
    ("flexlink_slfm", "armature_resistance", 0.0), ("flexlink_slfm", "gear_ratio", -70.0),
    ("flexlink_slfm", "link_stiffness", 0.0), ("flexlink_slfm", "gear_ratio", 1e200),
    ("flexlink_tlfm_decoupled", "elbow_hub_acc_per_deflection", -2271.7),
])
def test_unphysical_parameter_is_rejected_at_exit_initialization(session, model, name, value):
    fmu = session(model)
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    fmu.set(name, value)
    # pythonfmu ignores exitInitializationMode's result, so the rejection is logged there
    # and every doStep is refused until a reset
    fmu.slave.exitInitializationMode()
    assert any("fmi2ExitInitializationMode" in m and name in m and number_text(value) in m
               for m in fmu.errors()), fmu.errors()
    assert fmu.step_status(1e-3) == "discard"
    assert fmu.step_status(1e-3) == "discard"
    fmu.slave.reset()
    fmu.initialize()
    assert fmu.step_status(1e-3) == "ok"


def test_unknown_reference_or_wrong_type_is_reported_without_crashing(session):
    fmu = session("flexlink_slfm")
    fmu.initialize()
    assert fmu.slave.getReal([9999]) == [0.0]
    assert fmu.step_status(1e-3) == "discard"
    assert any("unknown value reference 9999" in m for m in fmu.errors())
    fmu.slave.getInteger([fmu.refs["theta"]])
    assert fmu.step_status(1e-3) == "discard"
    assert any("theta" in m and "not a Integer" in m for m in fmu.errors())
    assert fmu.step_status(1e-3) == "ok"


def test_foreign_or_corrupt_state_is_rejected_and_the_state_kept(session):
    slfm_fmu, other = session("flexlink_slfm"), session("flexlink_tlfm_decoupled")
    for s in (slfm_fmu, other):
        s.initialize()
    slfm_fmu.step(1e-3, {"V_m": 1.0})
    before = slfm_fmu.get("theta_dot")
    foreign = other.slave.serializeFMUstate(other.slave.getFMUstate())
    slfm_fmu.slave.setFMUstate(slfm_fmu.slave.deSerializeFMUstate(foreign))
    good = slfm_fmu.slave.serializeFMUstate(slfm_fmu.slave.getFMUstate())
    slfm_fmu.slave.setFMUstate(slfm_fmu.slave.deSerializeFMUstate(good[: len(good) // 2]))
    np.testing.assert_array_equal(slfm_fmu.get("theta_dot"), before)
    assert any("flexlink_tlfm_decoupled" in m for m in slfm_fmu.errors())
    assert any("the serialized state is unreadable" in m for m in slfm_fmu.errors())


@pytest.mark.parametrize("damage, cause", [
    (lambda saved: saved.pop("state"), "it lacks state"),
    (lambda saved: saved["values"].pop("link_stiffness"), "field link_stiffness is missing"),
    (lambda saved: saved.update(state=[0.0, 1.0]), "field model state count = 2 is invalid"),
    (lambda saved: saved.update(time="soon"), "field time = 'soon' is invalid"),
    (lambda saved: saved["values"].update(link_stiffness=-1.0), "link_stiffness = -1 is invalid"),
])
def test_malformed_saved_state_is_rejected_by_name_and_the_state_kept(session, damage, cause):
    fmu = session("flexlink_slfm")
    fmu.initialize()
    fmu.step(1e-3, {"V_m": 1.0})
    before = fmu.get("theta", "theta_dot")
    saved = json.loads(bytes(fmu.slave.serializeFMUstate(fmu.slave.getFMUstate()))[:-CRC_SIZE].decode())
    damage(saved)
    fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(seal(json.dumps(saved).encode())))
    assert fmu.step_status(1e-3) == "discard"  # an error, not fmi2Fatal
    assert any(cause in m for m in fmu.errors()), fmu.errors()
    np.testing.assert_array_equal(fmu.get("theta", "theta_dot"), before)
    assert fmu.step_status(1e-3) == "ok"


def test_state_of_an_instance_with_other_parameters_replays_that_instance(session):
    source, target = session("flexlink_slfm", "source"), session("flexlink_slfm", "target")
    source.initialize({"link_stiffness": 2.0})
    target.initialize()
    for _ in range(100):
        source.step(1e-3, {"V_m": 1.0})
    blob = source.slave.serializeFMUstate(source.slave.getFMUstate())
    target.slave.setFMUstate(target.slave.deSerializeFMUstate(blob))
    target.time = source.time
    outputs = states_of(slfm)
    expected = source.run(np.full(100, 1e-3), lambda t: {"V_m": 1.0}, outputs)
    np.testing.assert_array_equal(target.run(np.full(100, 1e-3), lambda t: {"V_m": 1.0}, outputs),
                                  expected)
    assert target.get("link_stiffness")[0] == 2.0 and not target.errors()


def test_fixed_parameter_cannot_change_after_initialisation(session):
    fmu = session("flexlink_slfm")
    fmu.initialize()
    fmu.set("link_stiffness", 2.0)
    assert fmu.step_status(1e-3) == "discard"
    assert any("link_stiffness" in m and "fixed" in m for m in fmu.errors())
    assert fmu.get("link_stiffness")[0] == 0.7883


def test_fmu_runs_from_its_resources_alone(python_fmus, tmp_path):
    """Unpacked FMU, driven in a process where neither src/ nor the installed package exist."""
    with zipfile.ZipFile(python_fmus["flexlink_slfm"]) as archive:
        archive.extractall(tmp_path / "unpacked")
    script = """
import sys
sys.path = [p for p in sys.path if 'src' not in p.split('/')]
sys.modules['flexlink'] = None  # any import of the installed package now fails
import json
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
d = sys.argv[1]
md = read_model_description(d + '/modelDescription.xml')
refs = {v.name: v.valueReference for v in md.modelVariables}
s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier='flexlink_slfm', instanceName='x')
s.instantiate(); s.setupExperiment(startTime=0); s.enterInitializationMode(); s.exitInitializationMode()
s.setReal([refs['V_m']], [1.0])
for k in range(100):
    s.doStep(k * 1e-3, 1e-3)
print(json.dumps([s.getReal([refs['theta']])[0], [m for m in sys.modules if 'flexlink' in m]]))
s.terminate(); s.freeInstance()
"""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run([sys.executable, "-c", script, str(tmp_path / "unpacked")],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=60)
    assert done.returncode == 0, done.stderr
    theta, modules = json.loads(done.stdout.strip().splitlines()[-1])
    expected = reference(slfm, np.arange(101) * 1e-3)[-1, 0]  # 1 V for 0.1 s, no edge
    assert abs(theta - expected) < 1e-9
    assert "flexlink_slfm_rt" in modules


def test_resources_declare_numpy_only(python_fmus):
    for model in MODELS:
        with zipfile.ZipFile(python_fmus[model]) as archive:
            assert archive.read("resources/requirements.txt").decode().split() == ["numpy"]
