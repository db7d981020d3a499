"""Native FMU states: the documented byte layout, a restore rebuilt from the saved
parameters, and a refusal by field name - leaving the instance as it was - for every kind
of damaged or forged state. States are forged with tests/state_blob.py, a codec written from
the layout's specification with zlib's CRC-32."""
from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from fmi_session import FmuSession
from fmpy.fmi1 import FMICallException
from state_blob import HEADER, Blob

from flexlink.catalog import MODELS

SLFM, DECOUPLED, AMM = "flexlink_slfm", "flexlink_tlfm_decoupled", "flexlink_tlfm_amm"
INPUTS = {SLFM: {"V_m": 1.0}, DECOUPLED: {"V_m1": 1.0, "V_m2": -0.5}, AMM: {"tau1": 0.2, "tau2": 0.2}}


@pytest.fixture
def open_native(native_fmus):
    opened = []

    def open_(model: str, parameters=None, steps: int = 20) -> FmuSession:
        session = FmuSession(native_fmus[model], "state")
        opened.append(session)
        session.initialize(parameters)
        for _ in range(steps):
            session.step(1e-3, INPUTS[model])
        return session

    yield open_
    for session in opened:
        session.close()


def blob_of(session: FmuSession) -> bytes:
    return bytes(session.slave.serializeFMUstate(session.slave.getFMUstate()))


def every_value(session: FmuSession) -> np.ndarray:
    names = [v.name for v in MODELS[next(m for m in MODELS if session.description.coSimulation.modelIdentifier
                                          .startswith(m))].interface.variables if v.type == "Real"]
    return session.get(*names)


def restore(session: FmuSession, data: bytes) -> int:
    """Deserialise and set; the FMI status (0 OK, 3 error)."""
    try:
        session.slave.setFMUstate(session.slave.deSerializeFMUstate(data))
    except FMICallException as error:
        return error.status
    return 0


@pytest.mark.parametrize("model", [SLFM, DECOUPLED, AMM])
def test_layout_holds_the_independent_state_only(open_native, model):
    session = open_native(model)
    blob = Blob.parse(blob_of(session))
    interface = MODELS[model].interface
    assert (blob.magic, blob.version, blob.phase) == (b"FLXS", 1, 4)
    assert blob.identifier.rstrip(b"\0").decode() == f"{model}_native"
    assert blob.guid.rstrip(b"\0").decode() == session.description.guid
    assert blob.time == pytest.approx(0.02, abs=1e-15)
    saved = sorted(v.value_reference for v in interface.variables if v.causality in ("parameter", "input"))
    assert [vr for vr, _ in blob.variables] == saved
    for name, value in INPUTS[model].items():
        assert blob.value(interface[name].value_reference) == value
    # the continuous state (+ the AMM's integrator memory), nothing derived
    if model == AMM:
        n = 2 + 2 + 2
        assert len(blob.model) == 2 * n + 1 and blob.model[-1] > 0
        q = [blob.model[k] for k in range(n)]
        assert q[:2] == list(session.get("theta1", "theta2"))
    else:
        assert blob.model == list(session.get(*interface.states))


@pytest.mark.parametrize("model", [SLFM, DECOUPLED, AMM])
def test_state_of_an_instance_with_other_parameters_is_rebuilt_from_them(open_native, model):
    """The restored instance continues like the source, not like its own parameters."""
    changed = {SLFM: {"link_stiffness": 2.0}, DECOUPLED: {"elbow_hub_acc_per_deflection": 1000.0},
               AMM: {"payload_mass": 0.3}}[model]
    source = open_native(model, changed)
    target = open_native(model, steps=3)
    assert restore(target, blob_of(source)) == 0
    assert not target.errors()
    target.time = source.time
    for _ in range(10):
        source.step(1e-3, INPUTS[model])
        target.step(1e-3, INPUTS[model])
    np.testing.assert_array_equal(every_value(target), every_value(source))


def forge(field: str, model: str):
    """(mutation of a parsed Blob, words the refusal must contain)."""
    interface = MODELS[model].interface

    def set_value(name, value):
        return lambda b: b.set_value(interface[name].value_reference, value)

    first_state = interface.states[2]
    cases = {
        "nan state": (lambda b: b.model.__setitem__(2, math.nan), f"field {first_state} = nan"),
        "nan time": (lambda b: setattr(b, "time", math.nan), "field time = nan"),
        "phase": (lambda b: setattr(b, "phase", 3), "field phase = 3"),
        "tolerance": (lambda b: setattr(b, "tolerance", -1.0), "field tolerance = -1"),
        "input": (set_value(interface.inputs[0].name, math.inf), f"field {interface.inputs[0].name} = inf"),
        "value reference": (lambda b: b.variables[0].__setitem__(0, 9999), "field value reference = 9999"),
        "parameter rule": (set_value(interface.parameters[0].name, -1.0),
                           f"field {interface.parameters[0].name} = -1 is invalid: must"),
        "version": (lambda b: setattr(b, "version", 2), "layout version 2"),
        "magic": (lambda b: setattr(b, "magic", b"JSON"), "not a flexlink FMU state"),
        "identifier": (lambda b: setattr(b, "identifier", b"%s%n%x"), "belongs to %s%n%x"),
    }
    return cases[field]


def assert_refused_and_unchanged(session: FmuSession, data: bytes, words: str):
    before, errors = every_value(session), len(session.errors())
    assert restore(session, data) == 3
    assert any(words in m for m in session.errors()[errors:]), session.errors()[errors:]
    np.testing.assert_array_equal(every_value(session), before)


@pytest.mark.parametrize("model", [SLFM, AMM])
@pytest.mark.parametrize("field", ["nan state", "nan time", "phase", "tolerance", "input", "value reference",
                                   "parameter rule", "version", "magic", "identifier"])
def test_forged_field_is_refused_by_name_and_the_instance_kept(open_native, model, field):
    session = open_native(model)
    twin = open_native(model)
    mutate, words = forge(field, model)
    blob = Blob.parse(blob_of(session))
    mutate(blob)
    assert_refused_and_unchanged(session, blob.bytes(), words)
    session.step(1e-3, INPUTS[model])
    twin.step(1e-3, INPUTS[model])
    np.testing.assert_array_equal(every_value(session), every_value(twin))


@pytest.mark.parametrize("memory, words", [(1e-300, "= 1e-300"), (math.nan, "= nan"), (-1.0, "= -1"),
                                           (math.inf, "= inf")])
def test_amm_integrator_memory_is_checked(open_native, memory, words):
    session = open_native(AMM)
    blob = Blob.parse(blob_of(session))
    blob.model[-1] = memory
    assert_refused_and_unchanged(session, blob.bytes(), f"field next_internal_step (the integrator's memory) {words}")
    assert session.step_status(1e-3) == "ok"


def test_amm_mode_count_that_disagrees_with_the_state_is_refused(open_native):
    """modes_link1 = 3 wants 2 (2 + 3 + 2) + 1 entries; the state has 13."""
    session = open_native(AMM)
    blob = Blob.parse(blob_of(session))
    blob.set_value(MODELS[AMM].interface["modes_link1"].value_reference, 3.0)
    assert_refused_and_unchanged(session, blob.bytes(), "field model state count = 13 is invalid")
    blob.set_value(MODELS[AMM].interface["modes_link1"].value_reference, 2.5)
    assert_refused_and_unchanged(session, blob.bytes(), "field modes_link1 = 2.5 is invalid: must be a whole number")
    blob = Blob.parse(blob_of(session))
    blob.model += [0.0] * 1000  # a count past the model's largest state
    assert_refused_and_unchanged(session, blob.bytes(), "1013 model entries")


def test_amm_state_whose_energy_overflows_is_refused(open_native):
    session = open_native(AMM)
    blob = Blob.parse(blob_of(session))
    blob.model[6] = 1e200  # theta1_dot: finite, but T = 1/2 B11 theta1_dot^2 overflows
    assert_refused_and_unchanged(session, blob.bytes(), "field energy = inf")


@pytest.mark.parametrize("model", [SLFM, AMM])
def test_damaged_bytes_are_refused(open_native, native_fmus, model):
    session = open_native(model)
    data = blob_of(session)
    flipped = bytearray(data)
    flipped[200] ^= 0x10
    assert_refused_and_unchanged(session, bytes(flipped), "is damaged: its CRC-32")
    assert_refused_and_unchanged(session, data[:-9], f"has {len(data) - 9} bytes and its header says {len(data)}")
    assert_refused_and_unchanged(session, data + b"\0" * 8, f"has {len(data) + 8} bytes")
    assert_refused_and_unchanged(session, data[:16], "16 bytes are too few")
    assert_refused_and_unchanged(session, Blob.parse(data).bytes(crc=False), "CRC-32")
    other = open_native(DECOUPLED if model == SLFM else SLFM)
    assert_refused_and_unchanged(session, blob_of(other), f"belongs to {other.description.coSimulation.modelIdentifier}")


def test_state_damaged_in_memory_is_refused_at_set(open_native):
    session = open_native(SLFM)
    state = session.slave.getFMUstate()
    before = every_value(session)
    session.step(1e-3, INPUTS[SLFM])
    ctypes.memset(state.value + HEADER.size, 3, 1)  # the phase byte, behind the host's back
    with pytest.raises(FMICallException):
        session.slave.setFMUstate(state)
    assert any("CRC-32" in m for m in session.errors())
    assert not np.array_equal(every_value(session), before)  # still the stepped state


def test_state_saved_in_initialization_mode_restores_there(native_fmus):
    """Before initialisation the parameters need not pass their rules yet; the state keeps
    the value and the phase, and exitInitializationMode then refuses it as it would have."""
    session = FmuSession(native_fmus[SLFM], "init")
    try:
        session.slave.setupExperiment(startTime=0.0)
        session.slave.enterInitializationMode()
        session.set("gear_efficiency", 1.5)
        data = blob_of(session)
        session.set("gear_efficiency", 0.5)
        assert restore(session, data) == 0
        assert session.get("gear_efficiency")[0] == 1.5
        with pytest.raises(FMICallException):
            session.slave.exitInitializationMode()
        assert any("gear_efficiency = 1.5 is invalid" in m for m in session.errors())
    finally:
        session.close()


def test_rollback_with_the_same_parameters_replays_exactly(open_native):
    """The restore reuses the instance's model data (same parameters) but not its caches:
    the AMM's first-same-as-last derivative belongs to the state it left."""
    session = open_native(AMM)
    saved, t = session.slave.getFMUstate(), session.time
    rows = []
    for _ in range(2):
        session.slave.setFMUstate(saved)
        session.time = t
        for _ in range(5):
            session.step(1e-3, INPUTS[AMM])
        rows.append(every_value(session))
    np.testing.assert_array_equal(rows[0], rows[1])
