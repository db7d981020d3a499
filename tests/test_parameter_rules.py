"""Each parameter's rule lives in the interface; the Python models and the native FMUs refuse
the same values with the same words, and the modelDescription shows the same bounds."""
from __future__ import annotations

import math

import pytest
from fmi_session import FmuSession
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from flexlink.catalog import MODELS
from flexlink.runtime.errors import ParameterError, number_text

# (model, parameter, value, expected reason) from the physics: an efficiency lies in (0, 1],
# inertias and resistances are positive, damping may vanish, the AMM has 1..3 modes a link.
LOOSEST_TOLERANCE = ("must lie in (0, 0.1] (a looser one lets the error control carry the state out of the "
                     "small-deflection range; a master's looser tolerance is tightened to 0.1)")
REFUSED = [
    ("flexlink_slfm", "gear_efficiency", 0.0, "must lie in (0, 1]"),
    ("flexlink_slfm", "gear_efficiency", 1.0000000000000002, "must lie in (0, 1]"),
    ("flexlink_slfm", "hub_inertia", 0.0, "must be positive"),
    ("flexlink_slfm", "viscous_damping", -5e-324, "must not be negative"),
    ("flexlink_tlfm_decoupled", "elbow_deflection_acc_per_deflection", 0.0,
     "must be negative (positive link stiffness)"),
    ("flexlink_tlfm_decoupled", "shoulder_hub_acc_per_hub_rate", 1e-9,
     "must not be positive (non-negative damping)"),
    ("flexlink_tlfm_amm", "modes_link1", 4, "must be a whole number of at least 1 and at most 3"),
    ("flexlink_tlfm_amm", "modes_link2", 0, "must be a whole number of at least 1 and at most 3"),
    ("flexlink_tlfm_amm", "max_internal_steps", 1_000_001,
     "must be a whole number of at least 1 and at most 1000000"),
    ("flexlink_tlfm_amm", "relative_tolerance", 0.0, LOOSEST_TOLERANCE),
    ("flexlink_tlfm_amm", "relative_tolerance", 0.5, LOOSEST_TOLERANCE),
    ("flexlink_tlfm_amm", "delta13_start", 0.01, "link 1 has only 2 modes"),
]
# the closed ends are accepted
ACCEPTED = [("flexlink_slfm", "gear_efficiency", 1.0), ("flexlink_slfm", "viscous_damping", 0.0),
            ("flexlink_tlfm_decoupled", "shoulder_hub_acc_per_hub_rate", 0.0),
            ("flexlink_tlfm_amm", "modes_link2", 3), ("flexlink_tlfm_amm", "max_internal_steps", 1_000_000)]


def python_refusal(model, name, value) -> str | None:
    try:
        MODELS[model](MODELS[model].interface.defaults() | {name: value})
    except ParameterError as error:
        return str(error)
    return None


def native_refusal(fmu, model, name, value) -> str | None:
    session = FmuSession(fmu, "rules")
    try:
        session.slave.setupExperiment(startTime=0.0)
        session.slave.enterInitializationMode()
        variable = MODELS[model].interface[name]
        if variable.type == "Integer":
            session.slave.setInteger([variable.value_reference], [int(value)])
        else:
            session.set(name, value)
        try:
            session.slave.exitInitializationMode()
        except FMICallException:
            return session.errors()[-1]
        return None
    finally:
        session.close()


@pytest.mark.parametrize("model, name, value, reason", REFUSED)
def test_both_variants_refuse_with_the_same_message(native_fmus, model, name, value, reason):
    expected = f"parameter {name} = {number_text(value)} is invalid: {reason}"
    assert python_refusal(model, name, value) == expected
    assert native_refusal(native_fmus[model], model, name, value) == expected


@pytest.mark.parametrize("model, name, value", ACCEPTED)
def test_closed_ends_are_accepted_by_both_variants(native_fmus, model, name, value):
    assert python_refusal(model, name, value) is None
    assert native_refusal(native_fmus[model], model, name, value) is None


def test_model_description_bounds_come_from_the_rules(native_fmus):
    description = read_model_description(str(native_fmus["flexlink_tlfm_amm"]))
    bounds = {v.name: (v.min, v.max) for v in description.modelVariables}
    assert bounds["modes_link1"] == ("1", "3")
    assert bounds["max_internal_steps"] == ("1", "1000000")
    assert bounds["link1_length"] == ("0.0", None)
    slfm = {v.name: (v.min, v.max) for v in read_model_description(str(native_fmus["flexlink_slfm"])).modelVariables}
    assert slfm["gear_efficiency"] == ("0.0", "1.0")


@pytest.mark.parametrize("value, text", [(0.1, "0.1"), (-70.0, "-70"), (1e200, "1e+200"), (1 / 3, "0.3333333333333333"),
                                         (0.1 + 0.2, "0.30000000000000004"), (math.inf, "inf")])
def test_numbers_are_printed_shortest_round_trip(value, text):
    assert number_text(value) == text
