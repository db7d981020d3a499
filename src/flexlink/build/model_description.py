"""modelDescription.xml from a model's interface, for every backend and both standards.

pythonfmu writes no units, no InitialUnknowns and a random GUID; we write the whole file
ourselves so that the pythonfmu and native variants describe the same interface. One writer
serves FMI 2.0 and FMI 3.0: what differs between the standards (element and attribute names,
how the model structure refers to a variable, the capability flags) is in one `Standard`
record each, so both descriptions always list the same variables, names and value references.
"""
from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement, indent, tostring

from ..runtime.interface import DISPLAY_UNITS, TIME_VALUE_REFERENCE, UNITS, ModelInterface, Variable

FMI_BOOLEAN = {True: "true", False: "false"}
# The native variant's categories; the pythonfmu variant declares its own (runtime/slave.py).
LOG_CATEGORIES = {
    "logStatusError": "Errors: rejected inputs, parameters, steps and calls.",
    "logAll": "All messages.",
}


def _fmi2_capabilities(needs_execution_tool: bool) -> dict[str, str]:
    """The attributes that FMI 2.0's <ModelExchange> and <CoSimulation> share."""
    return {
        "needsExecutionTool": FMI_BOOLEAN[needs_execution_tool],
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    }


def _fmi3_capabilities(needs_execution_tool: bool) -> dict[str, str]:
    """FMI 3.0 has no needsExecutionTool flag (and no memory callbacks to refuse)."""
    return {"canGetAndSetFMUState": "true", "canSerializeFMUState": "true",
            "canBeInstantiatedOnlyOncePerProcess": "false"}


@dataclass(frozen=True)
class Standard:
    """What one FMI version writes differently."""

    version: str
    token: str                      # the root attribute holding the GUID / instantiation token
    root: dict[str, str]            # further fixed root attributes
    model_exchange: dict[str, str]  # <ModelExchange> attributes before the capabilities
    co_simulation: dict[str, str]   # <CoSimulation> attributes before the capabilities
    capabilities: Callable[[bool], dict[str, str]]
    types: dict[str, str]           # interface type -> variable element
    scalar_variable: bool           # FMI 2.0: <ScalarVariable> with a typed child element
    typed_attributes: tuple[str, ...]  # order of the type-specific attributes
    reference: str                  # how the model structure names a variable: "index" or "valueReference"
    structure: dict[str, tuple[str | None, str]]  # part -> (group element or None, element)
    source_files: bool              # <SourceFiles> inside the interface elements
    time_variable: bool             # FMI 3.0 declares the independent variable


FMI2 = Standard(
    version="2.0", token="guid", root={"numberOfEventIndicators": "0"},
    # no events: nothing a completedIntegratorStep could detect
    model_exchange={"completedIntegratorStepNotNeeded": "true"},
    co_simulation={"canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
                   "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false"},
    capabilities=_fmi2_capabilities, types={"Real": "Real", "Integer": "Integer"},
    scalar_variable=True,
    typed_attributes=("unit", "displayUnit", "derivative", "nominal", "min", "max", "start"),
    reference="index",
    structure={"outputs": ("Outputs", "Unknown"), "derivatives": ("Derivatives", "Unknown"),
               "initial_unknowns": ("InitialUnknowns", "Unknown")},
    source_files=True, time_variable=False)

FMI3 = Standard(
    version="3.0", token="instantiationToken", root={},
    model_exchange={"needsCompletedIntegratorStep": "false"},
    # no event mode, no early return
    co_simulation={"canHandleVariableCommunicationStepSize": "true", "hasEventMode": "false",
                   "providesIntermediateUpdate": "false", "maxOutputDerivativeOrder": "0"},
    capabilities=_fmi3_capabilities, types={"Real": "Float64", "Integer": "Int32"},
    scalar_variable=False,
    typed_attributes=("unit", "displayUnit", "min", "max", "nominal", "derivative", "start"),
    reference="valueReference",
    structure={"outputs": (None, "Output"), "derivatives": (None, "ContinuousStateDerivative"),
               "initial_unknowns": (None, "InitialUnknown")},
    source_files=False, time_variable=True)

STANDARDS = {standard.version: standard for standard in (FMI2, FMI3)}


def deterministic_guid(*contents: bytes) -> str:
    """A GUID that depends only on the FMU's sources: same sources, same GUID."""
    digest = hashlib.sha256()
    for content in contents:
        digest.update(hashlib.sha256(content).digest())
    h = digest.hexdigest()
    return "{%s-%s-%s-%s-%s}" % (h[:8], h[8:12], h[12:16], h[16:20], h[20:32])


def _number(value: float) -> str:
    return repr(float(value))


def _typed(value, variable: Variable) -> str:
    return _number(value) if variable.type == "Real" else str(int(value))


def _initial(variable: Variable) -> str | None:
    if variable.causality == "parameter":
        return "exact"
    if variable.causality in ("output", "local"):
        return "calculated"
    return None


def package_attributes() -> dict[str, str]:
    """author, version, copyright and license: what FMI tools show about an FMU's origin."""
    from importlib.metadata import metadata
    from .. import COPYRIGHT, __version__
    package = metadata("flexlink-fmu")
    return {"author": package["Author"], "version": __version__, "copyright": COPYRIGHT,
            "license": f"{package['License-Expression']} (the LICENSE file of flexlink-fmu)"}


def _unit_definitions(root: Element, variables, extra_units=()) -> None:
    used = sorted({v.unit for v in variables} | set(extra_units))
    units = SubElement(root, "UnitDefinitions")
    for name in used:
        unit = SubElement(units, "Unit", name=name)
        SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
        for display, (base, factor) in DISPLAY_UNITS.items():
            if base == name:
                SubElement(unit, "DisplayUnit", name=display, factor=_number(factor))


def _categories_and_experiment(root: Element, interface: ModelInterface,
                               log_categories: dict[str, str]) -> None:
    categories = SubElement(root, "LogCategories")
    for name, text in log_categories.items():
        SubElement(categories, "Category", name=name, description=text)
    experiment = {"startTime": "0.0", "stopTime": _number(interface.default_stop_time),
                  "stepSize": _number(interface.default_step_size)}
    if interface.default_tolerance is not None:
        experiment["tolerance"] = _number(interface.default_tolerance)
    SubElement(root, "DefaultExperiment", experiment)


def _interfaces(root: Element, standard: Standard, model_identifier: str, model_exchange: bool,
                needs_execution_tool: bool, source_files) -> None:
    """<ModelExchange> (if offered) and <CoSimulation>."""
    capabilities = standard.capabilities(needs_execution_tool)
    offered = ([("ModelExchange", standard.model_exchange)] if model_exchange else []) + [
        ("CoSimulation", standard.co_simulation)]
    for name, attributes in offered:
        element = SubElement(root, name, {"modelIdentifier": model_identifier, **attributes,
                                          **capabilities})
        if standard.source_files and source_files:
            files = SubElement(element, "SourceFiles")
            for file in source_files:
                SubElement(files, "File", name=file)


def _variable(parent: Element, standard: Standard, variable: Variable, derivative_of: str | None,
              nominal: float | None) -> None:
    attributes = {"name": variable.name, "valueReference": str(variable.value_reference),
                  "description": variable.description, "causality": variable.causality,
                  "variability": variable.variability}
    initial = _initial(variable)
    if initial:
        attributes["initial"] = initial
    real = variable.type == "Real"
    values = {
        "unit": variable.unit if real else None,
        "displayUnit": (variable.display_unit or None) if real else None,
        "derivative": derivative_of,
        "nominal": None if nominal is None else _number(nominal),
        "min": None if variable.min is None else _typed(variable.min, variable),
        "max": None if variable.max is None else _typed(variable.max, variable),
        "start": (_typed(variable.start, variable) if variable.start is not None
                  and variable.causality in ("parameter", "input") else None),
    }
    typed = {key: values[key] for key in standard.typed_attributes if values[key] is not None}
    element = standard.types[variable.type]
    if standard.scalar_variable:
        SubElement(SubElement(parent, "ScalarVariable", attributes), element, typed)
    else:
        SubElement(parent, element, {**attributes, **typed})


def _model_structure(root: Element, standard: Standard, ordered: list[Variable],
                     reference: dict[str, str], states) -> None:
    # The outputs are functions of the state alone: no direct feedthrough from the inputs.
    # In co-simulation the knowns are the inputs only, so they depend on none; with Model
    # Exchange the states are knowns too, and an output may depend on any of them.
    dependencies = " ".join(reference[s.name] for s in states)
    outputs = [v.name for v in ordered if v.causality == "output"]
    # outputs, and the states and derivatives (all initial="calculated"), in index order
    unknowns = set(outputs) | {s.name for s in states} | {s.derivative for s in states}
    parts = {"outputs": [(name, {"dependencies": dependencies}) for name in outputs],
             "derivatives": [(s.derivative, {}) for s in states],
             "initial_unknowns": [(v.name, {}) for v in ordered if v.name in unknowns]}
    structure = SubElement(root, "ModelStructure")
    for part, entries in parts.items():
        group, element = standard.structure[part]
        parent = SubElement(structure, group) if group and entries else structure
        for name, extra in entries:
            SubElement(parent, element, {standard.reference: reference[name], **extra})


def model_description(interface: ModelInterface, standard: str = "2.0", *, token: str,
                      model_identifier: str, generation_tool: str,
                      needs_execution_tool: bool = False, source_files=(),
                      model_exchange: bool = False,
                      log_categories: dict[str, str] = LOG_CATEGORIES) -> bytes:
    """The complete modelDescription.xml of one FMU variant in one FMI version (`standard`,
    "2.0" or "3.0"): co-simulation, and with `model_exchange` also Model Exchange (the
    continuous states and their derivatives). `token` is the GUID (FMI 2.0) or
    instantiation token (FMI 3.0); `source_files` are listed in FMI 2.0 (FMI 3.0 lists
    them in the FMU's sources/buildDescription.xml)."""
    std = STANDARDS[standard]
    root = Element("fmiModelDescription", {
        "fmiVersion": std.version,
        "modelName": interface.model_name,
        std.token: token,
        "description": interface.description,
        **package_attributes(),
        "generationTool": generation_tool,
        "variableNamingConvention": "flat",
        **std.root,
    })
    _interfaces(root, std, model_identifier, model_exchange, needs_execution_tool, source_files)
    variables = interface.model_exchange_variables() if model_exchange else interface.variables
    ordered = sorted(variables, key=lambda v: v.value_reference)
    _unit_definitions(root, ordered, extra_units=("s",) if std.time_variable else ())
    _categories_and_experiment(root, interface, log_categories)

    if std.reference == "index":  # FMI 2.0: the 1-based position in ModelVariables
        reference = {v.name: str(i + 1) for i, v in enumerate(ordered)}
    else:
        reference = {v.name: str(v.value_reference) for v in ordered}
    states = interface.continuous_states if model_exchange else ()
    state_of = {s.derivative: s.name for s in states}
    nominal = {s.name: s.nominal for s in states}
    model_variables = SubElement(root, "ModelVariables")
    if std.time_variable:
        SubElement(model_variables, "Float64", name="time", valueReference=str(TIME_VALUE_REFERENCE),
                   causality="independent", variability="continuous", unit="s",
                   description="Simulation time")
    for variable in ordered:
        state = state_of.get(variable.name)
        _variable(model_variables, std, variable, reference[state] if state else None,
                  nominal.get(variable.name))
    _model_structure(root, std, ordered, reference, states)
    indent(root)
    return tostring(root, encoding="UTF-8", xml_declaration=True)
