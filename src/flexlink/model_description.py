"""modelDescription.xml from a model's interface, for every backend.

pythonfmu writes no units, no InitialUnknowns and a random GUID; we write the whole file
ourselves so that the pythonfmu and native variants describe the same interface.
"""
from __future__ import annotations

import hashlib
from xml.etree.ElementTree import Element, SubElement, indent, tostring

from .runtime.interface import DISPLAY_UNITS, UNITS, ModelInterface, Variable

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


def _unit_definitions(root: Element, interface: ModelInterface) -> None:
    used = sorted({v.unit for v in interface.variables})
    units = SubElement(root, "UnitDefinitions")
    for name in used:
        unit = SubElement(units, "Unit", name=name)
        SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
        for display, (base, factor) in DISPLAY_UNITS.items():
            if base == name:
                SubElement(unit, "DisplayUnit", name=display, factor=_number(factor))


def _scalar_variable(parent: Element, variable: Variable) -> None:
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
    from . import COPYRIGHT, __version__
    package = metadata("flexlink-fmu")
    return {"author": package["Author"], "version": __version__, "copyright": COPYRIGHT,
            "license": f"{package['License-Expression']} (the LICENSE file of flexlink-fmu)"}


def model_description(interface: ModelInterface, *, guid: str, model_identifier: str,
                      generation_tool: str, needs_execution_tool: bool,
                      source_files: list[str] = (),
                      log_categories: dict[str, str] = LOG_CATEGORIES) -> bytes:
    """The complete modelDescription.xml of one FMU variant."""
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
    cosim = SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier,
        "needsExecutionTool": FMI_BOOLEAN[needs_execution_tool],
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    if source_files:
        files = SubElement(cosim, "SourceFiles")
        for name in source_files:
            SubElement(files, "File", name=name)
    _unit_definitions(root, interface)
    categories = SubElement(root, "LogCategories")
    for name, text in log_categories.items():
        SubElement(categories, "Category", name=name, description=text)
    experiment = {"startTime": "0.0", "stopTime": _number(interface.default_stop_time),
                  "stepSize": _number(interface.default_step_size)}
    if interface.default_tolerance is not None:
        experiment["tolerance"] = _number(interface.default_tolerance)
    SubElement(root, "DefaultExperiment", experiment)

    ordered = sorted(interface.variables, key=lambda v: v.value_reference)
    variables = SubElement(root, "ModelVariables")
    for variable in ordered:
        _scalar_variable(variables, variable)

    structure = SubElement(root, "ModelStructure")
    index = {v.name: i + 1 for i, v in enumerate(ordered)}
    # Outputs depend on the state, which the inputs change only through a step: no direct
    # feedthrough, so outputs list no dependencies on inputs.
    outputs = SubElement(structure, "Outputs")
    for variable in ordered:
        if variable.causality == "output":
            SubElement(outputs, "Unknown", index=str(index[variable.name]), dependencies="")
    initial_unknowns = SubElement(structure, "InitialUnknowns")
    for variable in ordered:
        if variable.causality == "output":
            SubElement(initial_unknowns, "Unknown", index=str(index[variable.name]))
    indent(root)
    return tostring(root, encoding="UTF-8", xml_declaration=True)
