"""The pythonfmu slave under hostile calls: no exception may reach pythonfmu (it would be
fmi2Fatal and then a host crash), no `%` may reach the printf format of the FMI logger,
no corrupt FMU state may be taken in, and the calling sequence is enforced.

Most tests drive SlaveCore directly (what every FMU's slave script delegates to), with a
recording stand-in for pythonfmu's Fmi2Slave; the end-to-end tests run the built FMUs
through fmpy, some in a subprocess so that a host crash is a failed test.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from shared_cases import UNUSABLE

from flexlink.catalog import MODELS
from flexlink.runtime import slave as slave_module
from flexlink.runtime.amm import TLFMAmm
from flexlink.runtime.errors import number_text
from flexlink.runtime.slave import CRC_SIZE, SlaveCore, printf_safe, seal, state_from_bytes, state_to_bytes
from flexlink.runtime.slfm import SLFM
from slave_support import RecordingSlave, printed

HERE = Path(__file__).resolve().parent
def ref(model, name: str) -> int:
    return model.interface[name].value_reference


def stepping_core(model=SLFM) -> SlaveCore:
    core = SlaveCore(RecordingSlave(), model)
    core.setup_experiment(0.0)
    core.enter_initialization_mode()
    core.exit_initialization_mode()
    inputs = [v.value_reference for v in model.interface.inputs]
    core.set(inputs, [0.2] * len(inputs), "Real")
    assert core.do_step(0.0, 1e-3)
    return core


def snapshot(core: SlaveCore) -> str:
    return json.dumps(core.get_fmu_state(), sort_keys=True)


def test_printf_safe_prints_literally():
    for text in ["%s%s%s%n", "100 %", "%%d", "a %x b %p c %.*s", "\udc80 lone surrogate %n"]:
        safe = printf_safe(text)
        assert printed(safe) == text.encode("utf-8", "backslashreplace").decode("utf-8")
    assert printed(printf_safe("x" * 5000)).startswith("x" * 1000)
    assert len(printf_safe("x" * 5000)) < 1100


# --- every entry point survives an exception, keeps the state, reports it -------------

def _break(core: SlaveCore, monkeypatch, attribute: str, owner=None):
    def broken(*args, **kwargs):
        raise LookupError("injected %s%s%n")
    monkeypatch.setattr(owner if owner is not None else core, attribute, broken)


ENTRY_POINTS = {
    # entry point: (how pythonfmu calls it, what inside it is broken, its safe result)
    "fmi2GetReal": (lambda c: c.get([0, 1, 9999], "Real"), "_variable", [0.0, 0.0, 0.0]),
    "fmi2GetInteger": (lambda c: c.get([0, 1], "Integer"), "_variable", [0, 0]),
    "fmi2SetReal": (lambda c: c.set([ref(SLFM, "V_m")], [3.0], "Real"), "_variable", None),
    "fmi2SetupExperiment": (lambda c: c.setup_experiment(5.0), "_allowed", None),
    "fmi2EnterInitializationMode": (lambda c: c.enter_initialization_mode(), "_allowed", None),
    "fmi2ExitInitializationMode": (lambda c: c.exit_initialization_mode(), "_allowed", None),
    "fmi2Terminate": (lambda c: c.terminate(), "_allowed", None),
    "fmi2SetFMUstate": (lambda c: c.set_fmu_state({"model": "x"}), "_restored", None),
}


@pytest.mark.parametrize("function", ENTRY_POINTS)
def test_an_exception_in_any_entry_point_is_logged_and_changes_nothing(function, monkeypatch):
    core = stepping_core()
    call, broken, safe_result = ENTRY_POINTS[function]
    before = snapshot(core)
    with monkeypatch.context() as patch:
        _break(core, patch, broken)
        assert call(core) == safe_result
    assert snapshot(core) == before
    message = core.slave.texts()[-1]
    assert message == (f"{function}: internal error, nothing was changed: "
                       "LookupError: injected %s%s%n")
    assert not core.do_step(core._time, 1e-3)  # reports it
    assert core.do_step(core._time, 1e-3)  # and goes on from the kept state


@pytest.mark.parametrize("broken", ["step", "observed"])
def test_an_exception_in_the_model_during_do_step_is_a_refused_step(broken, monkeypatch):
    core = stepping_core()
    before = snapshot(core)
    with monkeypatch.context() as patch:
        _break(core, patch, broken, owner=core._model)
        assert core.do_step(core._time, 1e-3) is False
    assert snapshot(core) == before
    assert core.slave.texts()[-1].startswith("fmi2DoStep: internal error, nothing was changed: "
                                             "LookupError: injected %s%s%n")
    assert core.do_step(core._time, 1e-3)  # a failed step does not poison the next one


def test_an_exception_while_taking_the_state_gives_a_state_that_is_refused(monkeypatch):
    core = stepping_core(TLFMAmm)
    before = snapshot(core)
    with monkeypatch.context() as patch:
        _break(core, patch, "get_memory", owner=core._model)
        taken = core.get_fmu_state()
    core.set_fmu_state(state_from_bytes(state_to_bytes(taken)))
    assert snapshot(core) == before
    assert any("fmi2GetFMUstate: internal error" in m for m in core.slave.texts())
    assert "it is a state of '<no state was taken>'" in core.slave.texts()[-1]


def test_serialisation_never_raises(monkeypatch):
    with monkeypatch.context() as patch:
        _break(None, patch, "dumps", owner=slave_module.json)
        blob = state_to_bytes({"model": "flexlink_slfm"})
    assert b"unserialisable state" in blob
    deep = b"[" * 100_000 + b"]" * 100_000  # the JSON decoder recurses past Python's limit
    core = stepping_core()
    before = snapshot(core)
    for blob in (deep, b"\xff\xfe", b'{"model": "flexlink_slfm", "values": {'):
        core.set_fmu_state(state_from_bytes(seal(blob)))  # intact: the content is what is wrong
        assert core.slave.texts()[-1].startswith("fmi2SetFMUstate: cannot restore the FMU state "
                                                 "into flexlink_slfm: the serialized state is "
                                                 "unreadable (")
    assert "(RecursionError" in core.slave.texts()[-3]
    assert snapshot(core) == before


# --- the triggers the fuzzer found, on the models themselves --------------------------

@pytest.mark.parametrize("model, parameters, culprit, reason", UNUSABLE)
def test_absurd_but_finite_parameters_are_refused_at_exit_initialization(model, parameters, culprit, reason):
    """Positive finite values the rules let through (the triggers the fuzzer found, and the
    cases the native FMUs refuse alike): the FMU stays in initialization mode, names the
    parameter at every doStep, and can be corrected."""
    model = MODELS[model]
    core = SlaveCore(RecordingSlave(), model)
    core.setup_experiment(0.0)
    core.enter_initialization_mode()
    core.set([ref(model, n) for n in parameters], list(parameters.values()), "Real")
    core.exit_initialization_mode()
    problem = core.slave.texts()[-1]
    assert problem == ("fmi2ExitInitializationMode: the parameters were rejected: parameter "
                       f"{culprit} = {number_text(parameters[culprit])} is invalid: {reason}")
    for _ in range(2):
        assert core.do_step(0.0, 1e-3) is False
        assert core.slave.texts()[-1].endswith(f"not allowed in initialization mode ({problem})")
    defaults = model.interface.defaults()
    core.set([ref(model, n) for n in parameters], [defaults[n] for n in parameters], "Real")
    core.exit_initialization_mode()
    assert core.do_step(0.0, 1e-3)


def test_a_huge_linear_step_is_exact_or_refused():
    """theta grows as omega h once the transient has died out, with omega the steady rate
    from the velocity rows of x' = A x + b u (theta_ddot = alpha_ddot = 0, alpha const)."""
    core = stepping_core()
    model = core._model
    rows = np.array([[model.a[2, 1], model.a[2, 2]], [model.a[3, 1], model.a[3, 2]]])
    alpha, omega = np.linalg.solve(rows, -model.b[2:, 0] * 0.2)
    theta0 = core._state[0]
    assert core.do_step(core._time, 1e305)
    assert core._state[0] == pytest.approx(theta0 + omega * 1e305, rel=1e-9)
    assert core._state[1] == pytest.approx(alpha, abs=1e-12)
    assert core._state[2] == pytest.approx(omega, rel=1e-9)
    before = snapshot(core)
    assert core.do_step(core._time, 1e307) is False
    assert "transition matrix for step size 1e+307 is not finite" in core.slave.texts()[-1]
    assert snapshot(core) == before


# --- corrupt FMU states ----------------------------------------------------------------

def _set(path, value):
    def damage(saved):
        target = saved
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return damage


MEMORY = "field next_internal_step (the integrator's memory) = "
CORRUPT_AMM_STATES = [
    (_set(["memory"], [float("nan")]), MEMORY + "nan is invalid: must be 0 (no step taken yet) or"),
    (_set(["memory"], [-1.0]), MEMORY + "-1 is invalid"),
    (_set(["memory"], [1e-300]), MEMORY + "1e-300 is invalid: must be 0 (no step taken yet) or a "
                                          "finite step of at least 1e-12 s"),
    (_set(["memory"], [1e-3, 1e-3]), MEMORY + "0.001 is invalid"),
    (_set(["memory"], "%n"), "field memory = '%n' is invalid: must be a list of numbers"),
    (_set(["state", 0], float("nan")), "field theta1 = nan is invalid: must be a finite number"),
    (_set(["state", 0], 10**400), "field theta1 = inf is invalid: must be a finite number"),
    (_set(["state", 0], "%s%n"), "field state[0] = '%s%n' is invalid: must be a number"),
    (_set(["state", 1], True), "field state[1] = True is invalid: must be a number"),
    (_set(["state"], [0.0] * 5), "field model state count = 5 is invalid"),
    (_set(["state", 6], 1e200), "field energy = nan is invalid: the saved model state gives a "
                                "non-finite value"),  # from theta1_dot
    (_set(["values", "tau1"], 10**400), "field tau1 = inf is invalid: must be a finite number"),
    (_set(["values", "link1_length"], "%s%s%n"), "field link1_length = '%s%s%n' is invalid"),
    (_set(["values", "link1_length"], -0.5), "parameter link1_length = -0.5 is invalid"),
    (_set(["values", "modes_link1"], 2.5), "field modes_link1 = 2.5 is invalid: must be a 32-bit"),
    (_set(["values", "max_internal_steps"], 1e10), "field max_internal_steps = 10000000000 is"),
    (_set(["time"], float("inf")), "field time = inf is invalid: must be a finite number"),
    (_set(["time"], "%s%n"), "field time = '%s%n' is invalid"),
    (_set(["phase"], "%n%s"), "field phase = '%n%s' is invalid: must be one of"),
    (_set(["model"], "%s%s%s%n"), "it is a state of '%s%s%s%n'"),
    (lambda saved: saved["values"].pop("tau2"), "field tau2 is missing"),
    (lambda saved: saved.pop("memory"), "it lacks memory"),
]


@pytest.mark.parametrize("damage, cause", CORRUPT_AMM_STATES)
def test_a_corrupt_state_is_refused_by_field_and_the_state_kept(damage, cause):
    core = stepping_core(TLFMAmm)
    saved = json.loads(state_to_bytes(core.get_fmu_state())[:-CRC_SIZE])
    before = snapshot(core)
    damage(saved)
    core.set_fmu_state(state_from_bytes(seal(json.dumps(saved).encode())))
    assert snapshot(core) == before
    message = core.slave.texts()[-1]
    assert message.startswith("fmi2SetFMUstate: cannot restore the FMU state into "
                              "flexlink_tlfm_amm: ") and message.endswith("; the state is unchanged")
    assert cause in message, message
    assert not core.do_step(core._time, 1e-3)
    assert core.do_step(core._time, 1e-3)


def test_a_restored_state_shows_outputs_of_its_own_state_not_of_the_file():
    source, target = stepping_core(TLFMAmm), SlaveCore(RecordingSlave(), TLFMAmm)
    saved = json.loads(state_to_bytes(source.get_fmu_state())[:-CRC_SIZE])
    saved["values"]["energy"] = 123.0  # not part of a state: recomputed on the way in
    target.set_fmu_state(state_from_bytes(seal(json.dumps(saved).encode())))
    energy = ref(TLFMAmm, "energy")
    assert target.get([energy], "Real") == source.get([energy], "Real") != [123.0]
    assert not target.slave.messages


# --- the calling sequence and setupExperiment -------------------------------------------

@pytest.mark.parametrize("start", [float("nan"), float("inf"), -float("inf")])
def test_a_non_finite_start_time_is_refused(start):
    core = SlaveCore(RecordingSlave(), SLFM)
    core.setup_experiment(start)
    assert core.slave.texts()[-1].startswith(f"fmi2SetupExperiment: start time {start!r}")
    core.enter_initialization_mode()
    core.exit_initialization_mode()
    assert not core.do_step(0.0, 1e-3)  # reports the refused call
    assert core.do_step(0.0, 1e-3)  # the clock stayed at 0


@pytest.mark.parametrize("tolerance", [float("nan"), -1e-6, float("inf")])
def test_a_bad_tolerance_is_refused(tolerance):
    core = SlaveCore(RecordingSlave(), TLFMAmm)
    core.setup_experiment(0.0, None, tolerance)
    assert f"tolerance {tolerance!r} must be finite" in core.slave.texts()[-1]
    assert core._tolerance is None


@pytest.mark.parametrize("call, phase", [
    (lambda c: c.setup_experiment(5.0), "stepping"),
    (lambda c: c.enter_initialization_mode(), "stepping"),
    (lambda c: c.exit_initialization_mode(), "stepping"),
])
def test_calls_out_of_sequence_are_refused(call, phase):
    core = stepping_core()
    before = snapshot(core)
    call(core)
    assert core.slave.texts()[-1].endswith(f"is not allowed in {phase}")
    assert snapshot(core) == before
    assert not core.do_step(1e-3, 1e-3)
    assert core.do_step(1e-3, 1e-3)  # the clock did not move


def test_the_phases_before_initialisation_and_after_termination():
    core = SlaveCore(RecordingSlave(), SLFM)
    core.exit_initialization_mode()
    assert core.slave.texts()[-1] == "fmi2ExitInitializationMode is not allowed in instantiated"
    core.terminate()
    assert core.slave.texts()[-1] == "fmi2Terminate is not allowed in instantiated"
    core._take_error()
    assert not core.do_step(0.0, 1e-3)
    assert core.slave.texts()[-1].endswith("fmi2DoStep is not allowed in instantiated")
    core = stepping_core()
    core.terminate()
    core.set([ref(SLFM, "V_m")], [1.0], "Real")
    assert core.slave.texts()[-1] == "fmi2SetReal is not allowed in terminated"
    assert not core.do_step(core._time, 1e-3)
    assert core.get([ref(SLFM, "V_m")], "Real") == [0.2]  # reading stays allowed


# --- end to end: fmpy, the built FMUs ----------------------------------------------------

def test_every_message_carries_the_one_declared_category(python_fmus, open_fmu):
    """fmi2SetDebugLogging with the declared category, or with none, delivers everything;
    pythonfmu drops a message whose category the master did not name."""
    for model, fmu in python_fmus.items():
        categories = [c.name for c in read_model_description(str(fmu)).logCategories]
        assert categories == ["logAll"], (model, categories)
    for categories in ([], ["logAll"]):
        session = open_fmu("flexlink_slfm")
        session.slave.setDebugLogging(True, categories)
        session.initialize()
        session.slave.getReal([9999])
        assert session.step_status(1e-3) == "discard"
        assert [s for s, m in session.log] == ["error", "error"], (categories, session.log)


def test_hostile_calls_through_fmpy_neither_crash_the_host_nor_give_fatal(python_fmus):
    """Two instances of each FMU, every trigger the fuzzer found, then fresh instances: in
    a subprocess, so that a crash fails the test instead of ending the run."""
    run = subprocess.run([sys.executable, str(HERE / "hostile_host.py"),
                          *(str(python_fmus[m]) for m in ("flexlink_slfm", "flexlink_tlfm_amm"))],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-3000:]
    report = json.loads(run.stdout)
    assert report["fatal"] == [], report["fatal"]
    statuses, messages = report["statuses"], report["messages"]
    for trigger in ("gear_ratio", "link2_length", "link1_density_and_length", "hub2_mass"):
        assert statuses[trigger] == ["discard", "discard"], (trigger, statuses)
        assert any(m.startswith("fmi2ExitInitializationMode: ") for m in messages[trigger])
    assert statuses["400-digit state"] == ["discard", "ok"]
    assert any("field theta = inf is invalid" in m for m in messages["400-digit state"])
    assert statuses["huge step"] == ["ok", "discard", "ok"]
    assert math.isfinite(report["theta_after_huge_step"]) and report["theta_after_huge_step"] > 1e304
    for text in ("'%s%s%s%n'", "'%n%s'", "field link_stiffness = '%s%n'"):
        assert any(text in m for m in messages["percent"]), (text, messages["percent"])
    assert statuses["percent"] == ["discard", "ok"]
    assert statuses["fresh instances"] == ["ok", "ok"]


def test_phases_through_fmpy(open_fmu):
    """pythonfmu forwards setupExperiment, enter/exitInitializationMode and terminate to
    the slave, so the phases hold in a real host too."""
    fmu = open_fmu("flexlink_slfm")
    fmu.initialize()
    fmu.slave.setupExperiment(startTime=5.0)  # after initialisation: would move the clock
    assert fmu.step_status(1e-3, 5.0) == "discard"
    assert fmu.errors()[-2] == "fmi2SetupExperiment is not allowed in stepping"
    assert fmu.step_status(1e-3, 0.0) == "ok"
    fmu.slave.terminate()
    assert fmu.step_status(1e-3) == "discard"
    assert fmu.errors()[-1].endswith("fmi2DoStep is not allowed in terminated")
