"""modelDescription.xml from a model's interface, for every backend and both standards.

pythonfmu writes no units, no InitialUnknowns and a random GUID; we write the whole file
ourselves so that the pythonfmu and native variants describe the same interface. The FMI 3.0
description (model_description_fmi3) has the same variables, names and value references.
"""
from __future__ import annotations

import hashlib
from xml.etree.ElementTree import Element, SubElement, indent, tostring

from ..runtime.interface import DISPLAY_UNITS, TIME_VALUE_REFERENCE, UNITS, ModelInterface, Variable

FMI_BOOLEAN = {True: "true", False: "false"}
# The native variant's categories; the pythonfmu variant declares its own (runtime/slave.py).
LOG_CATEGORIES = {
    "logStatusError": "Errors: rejected inputs, parameters, steps and calls.",
    "logAll": "All messages.",
}


def deterministic_guid(*contents: bytes) -> str:
    """A GUID that depends only on the FMU's sources: same sources, same GUID."""
    digest = hashlib.sha256()
    for content in contents:
        digest.update(hashlib.sha256(content).digest())
    h = digest.hexdigest()
    return "{%s-%s-%s-%s-%s}" % (h[:8], h[8:12], h[12:16], h[16:20], h[20:32])


def _number(value: float) -> str:
    return repr(float(value))


def _initial(variable: Variable) -> str | None:
    if variable.causality == "parameter":
        return "exact"
    if variable.causality in ("output", "local"):
        return "calculated"
    return None


def _unit_definitions(root: Element, variables, extra_units=()) -> None:
    used = sorted({v.unit for v in variables} | set(extra_units))
    units = SubElement(root, "UnitDefinitions")
    for name in used:
        unit = SubElement(units, "Unit", name=name)
        SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
        for display, (base, factor) in DISPLAY_UNITS.items():
            if base == name:
                SubElement(unit, "DisplayUnit", name=display, factor=_number(factor))


def _scalar_variable(parent: Element, variable: Variable, derivative_of: int | None = None,
                     nominal: float | None = None) -> None:
    attributes = {
        "name": variable.name,
        "valueReference": str(variable.value_reference),
        "description": variable.description,
        "causality": variable.causality,
        "variability": variable.variability,
    }
    initial = _initial(variable)
    if initial:
        attributes["initial"] = initial
    scalar = SubElement(parent, "ScalarVariable", attributes)
    typed = {}
    if variable.type == "Real":
        typed["unit"] = variable.unit
        if variable.display_unit:
            typed["displayUnit"] = variable.display_unit
    if derivative_of is not None:
        typed["derivative"] = str(derivative_of)
    if nominal is not None:
        typed["nominal"] = _number(nominal)
    if variable.min is not None:
        typed["min"] = _number(variable.min) if variable.type == "Real" else str(int(variable.min))
    if variable.max is not None:
        typed["max"] = _number(variable.max) if variable.type == "Real" else str(int(variable.max))
    if variable.start is not None and variable.causality in ("parameter", "input"):
        typed["start"] = _number(variable.start) if variable.type == "Real" else str(int(variable.start))
    SubElement(scalar, variable.type, typed)


def package_attributes() -> dict[str, str]:
    """author, version, copyright and license: what FMI tools show about an FMU's origin."""
    from importlib.metadata import metadata
    from .. import COPYRIGHT, __version__
    package = metadata("flexlink-fmu")
    return {"author": package["Author"], "version": __version__, "copyright": COPYRIGHT,
            "license": f"{package['License-Expression']} (the LICENSE file of flexlink-fmu)"}


def _categories_and_experiment(root: Element, interface: ModelInterface,
                               log_categories: dict[str, str]) -> None:
    """<LogCategories> and <DefaultExperiment>, the same in FMI 2.0 and 3.0."""
    categories = SubElement(root, "LogCategories")
    for name, text in log_categories.items():
        SubElement(categories, "Category", name=name, description=text)
    experiment = {"startTime": "0.0", "stopTime": _number(interface.default_stop_time),
                  "stepSize": _number(interface.default_step_size)}
    if interface.default_tolerance is not None:
        experiment["tolerance"] = _number(interface.default_tolerance)
    SubElement(root, "DefaultExperiment", experiment)


def _common_capabilities(needs_execution_tool: bool) -> dict[str, str]:
    """The attributes that <ModelExchange> and <CoSimulation> share."""
    return {
        "needsExecutionTool": FMI_BOOLEAN[needs_execution_tool],
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    }


def _source_files(parent: Element, source_files) -> None:
    if source_files:
        files = SubElement(parent, "SourceFiles")
        for name in source_files:
            SubElement(files, "File", name=name)


def model_description(interface: ModelInterface, *, guid: str, model_identifier: str,
                      generation_tool: str, needs_execution_tool: bool,
                      source_files: list[str] = (), model_exchange: bool = False,
                      log_categories: dict[str, str] = LOG_CATEGORIES) -> bytes:
    """The complete FMI 2.0 modelDescription.xml of one FMU variant: co-simulation, and
    with `model_exchange` also Model Exchange (its continuous states and derivatives)."""
    root = Element("fmiModelDescription", {
        "fmiVersion": "2.0",
        "modelName": interface.model_name,
        "guid": guid,
        "description": interface.description,
        **package_attributes(),
        "generationTool": generation_tool,
        "variableNamingConvention": "flat",
        "numberOfEventIndicators": "0",
    })
    variables = interface.model_exchange_variables() if model_exchange else interface.variables
    if model_exchange:
        # no events: nothing a completedIntegratorStep could detect
        me = SubElement(root, "ModelExchange", {"modelIdentifier": model_identifier,
                                                "completedIntegratorStepNotNeeded": "true",
                                                **_common_capabilities(needs_execution_tool)})
        _source_files(me, source_files)
    cosim = SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier,
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        **_common_capabilities(needs_execution_tool),
    })
    _source_files(cosim, source_files)
    _unit_definitions(root, variables)
    _categories_and_experiment(root, interface, log_categories)

    ordered = sorted(variables, key=lambda v: v.value_reference)
    index = {v.name: i + 1 for i, v in enumerate(ordered)}
    states = interface.continuous_states if model_exchange else ()
    state_of = {s.derivative: s.name for s in states}
    nominal = {s.name: s.nominal for s in states}
    model_variables = SubElement(root, "ModelVariables")
    for variable in ordered:
        state = state_of.get(variable.name)
        _scalar_variable(model_variables, variable, index[state] if state else None,
                         nominal.get(variable.name))
    _model_structure(root, ordered, index, states)
    indent(root)
    return tostring(root, encoding="UTF-8", xml_declaration=True)


def _model_structure(root: Element, ordered: list[Variable], index: dict[str, int],
                     states) -> None:
    structure = SubElement(root, "ModelStructure")
    # The outputs are functions of the state alone: no direct feedthrough from the inputs.
    # In co-simulation the knowns are the inputs only, so they depend on none; with Model
    # Exchange the states are knowns too, and an output may depend on any of them.
    dependencies = " ".join(str(index[s.name]) for s in states)
    outputs = SubElement(structure, "Outputs")
    for variable in ordered:
        if variable.causality == "output":
            SubElement(outputs, "Unknown", index=str(index[variable.name]),
                       dependencies=dependencies)
    if states:
        derivatives = SubElement(structure, "Derivatives")
        for state in states:
            SubElement(derivatives, "Unknown", index=str(index[state.derivative]))
    # outputs, and the states and derivatives (all initial="calculated"), in index order
    unknowns = {v.name for v in ordered if v.causality == "output"}
    unknowns |= {s.name for s in states} | {s.derivative for s in states}
    initial_unknowns = SubElement(structure, "InitialUnknowns")
    for variable in ordered:
        if variable.name in unknowns:
            SubElement(initial_unknowns, "Unknown", index=str(index[variable.name]))


# --- FMI 3.0 ------------------------------------------------------------------------------

FMI3_TYPES = {"Real": "Float64", "Integer": "Int32"}


def _variable_fmi3(parent: Element, variable: Variable, derivative_of: int | None,
                   nominal: float | None) -> None:
    """One FMI 3.0 variable: the attributes of FMI 2.0's ScalarVariable and its typed child
    in one element; `derivative` names the state by value reference."""
    attributes = {"name": variable.name, "valueReference": str(variable.value_reference),
                  "description": variable.description, "causality": variable.causality,
                  "variability": variable.variability}
    initial = _initial(variable)
    if initial:
        attributes["initial"] = initial
    real = variable.type == "Real"
    if real:
        attributes["unit"] = variable.unit
        if variable.display_unit:
            attributes["displayUnit"] = variable.display_unit
    for key, value in (("min", variable.min), ("max", variable.max)):
        if value is not None:
            attributes[key] = _number(value) if real else str(int(value))
    if nominal is not None:
        attributes["nominal"] = _number(nominal)
    if derivative_of is not None:
        attributes["derivative"] = str(derivative_of)
    if variable.start is not None and variable.causality in ("parameter", "input"):
        attributes["start"] = _number(variable.start) if real else str(int(variable.start))
    SubElement(parent, FMI3_TYPES[variable.type], attributes)


def model_description_fmi3(interface: ModelInterface, *, token: str, model_identifier: str,
                           generation_tool: str) -> bytes:
    """The FMI 3.0 modelDescription.xml of a native FMU: Model Exchange and co-simulation
    (without event mode or early return)."""
    root = Element("fmiModelDescription", {
        "fmiVersion": "3.0",
        "modelName": interface.model_name,
        "instantiationToken": token,
        "description": interface.description,
        **package_attributes(),
        "generationTool": generation_tool,
        "variableNamingConvention": "flat",
    })
    state_capabilities = {"canGetAndSetFMUState": "true", "canSerializeFMUState": "true",
                          "canBeInstantiatedOnlyOncePerProcess": "false"}
    SubElement(root, "ModelExchange", {"modelIdentifier": model_identifier,
                                       "needsCompletedIntegratorStep": "false",
                                       **state_capabilities})
    SubElement(root, "CoSimulation", {"modelIdentifier": model_identifier,
                                      "canHandleVariableCommunicationStepSize": "true",
                                      "hasEventMode": "false", "providesIntermediateUpdate": "false",
                                      "maxOutputDerivativeOrder": "0", **state_capabilities})
    variables = sorted(interface.model_exchange_variables(), key=lambda v: v.value_reference)
    _unit_definitions(root, variables, extra_units=("s",))
    _categories_and_experiment(root, interface, LOG_CATEGORIES)

    states = interface.continuous_states
    vr = {v.name: v.value_reference for v in variables}
    state_of = {s.derivative: s.name for s in states}
    nominal = {s.name: s.nominal for s in states}
    model_variables = SubElement(root, "ModelVariables")
    SubElement(model_variables, "Float64", name="time", valueReference=str(TIME_VALUE_REFERENCE),
               causality="independent", variability="continuous", unit="s",
               description="Simulation time")
    for variable in variables:
        state = state_of.get(variable.name)
        _variable_fmi3(model_variables, variable, vr[state] if state else None,
                       nominal.get(variable.name))

    structure = SubElement(root, "ModelStructure")
    # as in FMI 2.0: the outputs depend on the state alone, not on the inputs
    dependencies = " ".join(str(vr[s.name]) for s in states)
    for variable in variables:
        if variable.causality == "output":
            SubElement(structure, "Output", valueReference=str(variable.value_reference),
                       dependencies=dependencies)
    for state in states:
        SubElement(structure, "ContinuousStateDerivative", valueReference=str(vr[state.derivative]))
    unknowns = {v.name for v in variables if v.causality == "output"}
    unknowns |= {s.name for s in states} | {s.derivative for s in states}
    for variable in variables:
        if variable.name in unknowns:
            SubElement(structure, "InitialUnknown", valueReference=str(variable.value_reference))
    indent(root)
    return tostring(root, encoding="UTF-8", xml_declaration=True)
