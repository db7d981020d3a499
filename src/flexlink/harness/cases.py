"""Which FMU runs which scenario: FMU discovery, pairing and the variable checks.

A dist FMU applies to a scenario model when its model identifier is the model's or the model's
with a variant suffix (`flexlink_slfm_native` for `flexlink_slfm`). A foreign FMU given with
`--fmu` and no identifier match applies where it has the variables the scenario uses.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path

from ..catalog import GENERATION_TOOL_PREFIX, identifier_matches
from ..inputs.errors import InputError, at_key
from ..inputs.fmu_archive import check_archive
from .refdata import ReferenceSet
from ..closed_loop import law_name, law_of
from .scenario import Scenario


def default_profile(fmu: "FmuInfo", scenario: Scenario) -> str:
    """Our FMUs are exact to rounding: strict. Anyone else's FMU of the same plant is held to
    what the printed data can resolve: engineering. A scenario with one bound set (a lab
    scenario with the user's own bounds) applies it to every FMU."""
    return "strict" if fmu.ours or scenario.engineering is None else "engineering"


@dataclass(frozen=True)
class FmuInfo:
    path: Path
    label: str                       # how reports name it, e.g. "python/flexlink_slfm"
    identifier: str | None = None    # co-simulation model identifier
    inputs: frozenset[str] = frozenset()
    outputs: frozenset[str] = frozenset()
    parameters: frozenset[str] = frozenset()
    load_error: str | None = None    # why its modelDescription could not be read
    interface: str = "CoSimulation"  # what the case runs: fmpy's fmi_type
    fmi_version: str = ""
    interfaces: tuple[str, ...] = ()  # every interface the FMU offers
    ours: bool = False               # built by this project (its generationTool says so)


@dataclass(frozen=True)
class Case:
    scenario: Scenario
    model: str
    fmu: FmuInfo
    reference: ReferenceSet | None = None
    profile: str = "strict"          # which bound set of the scenario applies
    controller: FmuInfo | None = None  # a closed-loop case: the controller FMU around the plant

    @property
    def bounds(self):
        return self.scenario.bounds(self.profile)

    @property
    def id(self) -> str:
        return f"{self.scenario.name}[{self.fmu.label}]"

    @property
    def slug(self) -> str:
        """A file-name-safe id for the report folder."""
        return re.sub(r"[^A-Za-z0-9_.-]+", "-", f"{self.scenario.name}__{self.fmu.label}")


def fmu_info(path: Path, label: str | None = None) -> FmuInfo:
    path = Path(path)
    label = label or path.stem
    try:
        check_archive(path)
    except InputError as error:
        return FmuInfo(path, label, load_error=str(error))
    try:
        from fmpy import read_model_description
        description = read_model_description(str(path))
    except Exception as error:  # fmpy raises many kinds; the case reports the message
        return FmuInfo(path, label, load_error=f"{type(error).__name__}: {error}")
    by = lambda c: frozenset(v.name for v in description.modelVariables if v.causality == c)
    offered = {"CoSimulation": description.coSimulation, "ModelExchange": description.modelExchange}
    interfaces = tuple(name for name, offer in offered.items() if offer is not None)
    first = next((offer for offer in offered.values() if offer is not None), None)
    ours = (description.generationTool or "").startswith(GENERATION_TOOL_PREFIX)
    return FmuInfo(path, label, first.modelIdentifier if first else None, by("input"), by("output"),
                   by("parameter"), ours=ours, interface=interfaces[0] if interfaces else "CoSimulation",
                   fmi_version=description.fmiVersion, interfaces=interfaces)


INTERFACE_NAMES = {"CoSimulation": "CS", "ModelExchange": "ME"}


def dist_fmus(dist: Path) -> list[FmuInfo]:
    """Every FMU under dist/ in every interface it offers, labelled by its variant folder
    (python/, native/, fmi3/), FMI version and interface: "fmi3/flexlink_slfm_native FMI 3.0 ME"."""
    fmus = []
    for path in sorted(Path(dist).rglob("*.fmu")):
        info = fmu_info(path, str(path.relative_to(dist).with_suffix("")))
        fmus += [replace(info, interface=interface,
                         label=f"{info.label} FMI {info.fmi_version} {INTERFACE_NAMES[interface]}")
                 for interface in info.interfaces] or [info]
    return fmus


def plant_outputs_checked(scenario: Scenario) -> list[str]:
    """The checked outputs the plant FMU must have (a closed-loop case also checks the
    controller's)."""
    if scenario.loop is None:
        return list(scenario.tolerances)
    controlled = set(law_of(scenario.loop.controller).outputs)
    return [name for name in scenario.tolerances if name not in controlled]


def _fits(fmu: FmuInfo, scenario: Scenario, model: str) -> bool:
    used_inputs = {s.name for s in scenario.inputs_of(model)}
    return used_inputs <= fmu.inputs and set(plant_outputs_checked(scenario)) <= fmu.outputs


def _model_for(fmu: FmuInfo, scenario: Scenario, by_variables: bool) -> str | None:
    # an unreadable FMU goes by its file name, so that its case can report fmpy's error
    name = fmu.path.stem if fmu.load_error else fmu.identifier
    for model in scenario.models:
        if identifier_matches(name, model):
            return model
    if by_variables and fmu.load_error is None:
        return next((m for m in scenario.models if _fits(fmu, scenario, m)), None)
    return None


def is_controller(identifier: str) -> bool:
    try:
        law_name(identifier)
    except KeyError:
        return False
    return True


def controller_fmus(fmus: list[FmuInfo]) -> dict[str, FmuInfo]:
    """Controller FMUs by the law they implement: FMI 2.0 co-simulation ones, the native
    variant first."""
    found = {}
    for fmu in sorted(fmus, key=lambda f: not f.label.startswith("native/")):
        try:
            law = law_name(fmu.identifier or "")
        except KeyError:
            continue
        if fmu.interface == "CoSimulation" and fmu.fmi_version == "2.0":
            found.setdefault(law, fmu)
    return found


def _closes_loop(fmu: FmuInfo, scenario: Scenario, controllers: dict[str, FmuInfo], explicit: bool) -> bool:
    """A closed-loop case runs FMI 2.0 co-simulation plants, with its controller's FMU. Without
    that FMU the case does not apply, unless the user named it."""
    if fmu.load_error is None and (fmu.interface != "CoSimulation" or fmu.fmi_version != "2.0"):
        return False
    if scenario.loop.controller not in controllers and explicit:
        raise InputError(at_key(scenario.path, "controller", "model"),
                         f"no FMI 2.0 co-simulation FMU of {scenario.loop.controller} found (build it "
                         "with `flexlink build`, or pass --dist)")
    return scenario.loop.controller in controllers


def pair(fmus: list[FmuInfo], scenarios: list[Scenario], explicit: bool, foreign: bool,
         controllers: dict[str, FmuInfo] | None = None) -> list[Case]:
    """Cases for every (scenario, FMU) that apply. `explicit`: the user named the scenarios,
    so every FMU must run every one of them. `foreign`: FMUs given with --fmu may match by
    variables. `controllers`: the controller FMUs the closed-loop cases close the loop with."""
    cases = []
    for fmu in fmus:
        matched = []
        for scenario in scenarios:
            model = _model_for(fmu, scenario, by_variables=foreign)
            if model is None and explicit and foreign:
                model = scenario.models[0]
            if model is not None and scenario.loop is not None:
                if _closes_loop(fmu, scenario, controllers or {}, explicit):
                    matched.append(Case(scenario, model, fmu, controller=controllers[scenario.loop.controller]))
            elif model is not None:
                matched.append(Case(scenario, model, fmu))
        if not matched and fmu.load_error:
            raise InputError(fmu.path, f"cannot be read ({fmu.load_error}) and no scenario "
                             "names it; pass --scenario to run it anyway")
        if not matched and foreign:
            raise InputError(fmu.path, "no scenario applies: its variables do not cover any "
                             "scenario's inputs and checked outputs")
        cases += matched
    for case in cases:
        check_variables(case)
    return cases


def check_variables(case: Case) -> None:
    """An FMU lacking a variable the scenario uses is unusable input (exit 2), not a failure."""
    fmu, scenario = case.fmu, case.scenario
    if fmu.load_error:
        return  # the case itself fails with fmpy's message
    for signal in scenario.inputs_of(case.model):
        if signal.name not in fmu.inputs:
            raise InputError(at_key(scenario.path, f"inputs.{signal.name}"),
                             f"FMU {fmu.path} has no input {signal.name!r} "
                             f"(inputs: {', '.join(sorted(fmu.inputs)) or 'none'})")
    for name in plant_outputs_checked(scenario):
        if name not in fmu.outputs:
            raise InputError(at_key(scenario.path, f"outputs.{name}"),
                             f"FMU {fmu.path} has no output {name!r} "
                             f"(outputs: {', '.join(sorted(fmu.outputs)) or 'none'})")
    for name in scenario.start_values:
        if name not in fmu.parameters:
            raise InputError(at_key(scenario.path, "start_values", name),
                             f"FMU {fmu.path} has no parameter {name!r}")
