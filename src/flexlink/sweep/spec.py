"""Sweep spec files (TOML): which FMU, which inputs and time grid, which parameters vary and
how, which outputs are measured.

Loading checks everything before anything runs, like scenario files: TOML syntax, known keys,
the FMU's variables, and that every value a parameter can take lies in its valid range.
Every problem raises InputError with the file, line and key (exit 2 in the CLI). Loading
builds nothing: an FMU named by model is built when the sweep runs.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..inputs.errors import InputError, at_key
from ..harness.scenario import load_scenario
from ..inputs.signals import Grid, Signal, parse_signal, read_grid
from ..inputs.toml_file import number, positive, read_toml, table_at
from .sampling import (DEFAULT_TRAJECTORY_POINTS, Parameter, check_size, parse_parameter, read_sampling,
                       read_trajectory_points, sample_table)

TOP_KEYS = {"description", "fmu", "scenario", "start", "stop", "step", "inputs", "start_values",
            "parameters", "sampling", "outputs", "reference", "trajectory_points"}
FMU_KEYS = {"path", "model", "variant"}
VARIANTS = ("native", "python")
OUTPUT_KEYS = {"settling_band"}
DEFAULT_SETTLING_BAND = 0.02      # fraction of the run's own range (max - min)


@dataclass(frozen=True)
class FmuVariable:
    """What the sweep needs of one FMU variable, read from its modelDescription."""

    name: str
    value_reference: int
    causality: str
    type: str
    unit: str
    min: float | None
    max: float | None
    start: float | None


@dataclass(frozen=True)
class FmuSource:
    path: Path | None                # the FMU file; None: named by model and variant, not built yet
    identifier: str                  # co-simulation model identifier ("model (variant)" until built)
    guid: str | None
    variables: dict[str, FmuVariable]
    tolerance: float | None          # DefaultExperiment tolerance, handed to setupExperiment
    model: str | None = None         # our model identifier when the FMU is one of ours
    variant: str | None = None       # native or python: what to build when path is None
    sha256: str | None = None        # of the FMU file's bytes

    def of(self, causality: str) -> list[FmuVariable]:
        return [v for v in self.variables.values() if v.causality == causality]


@dataclass(frozen=True)
class OutputSpec:
    name: str
    unit: str
    settling_band: float = DEFAULT_SETTLING_BAND


@dataclass(frozen=True)
class SweepSpec:
    path: Path
    description: str
    fmu: FmuSource
    grid: Grid
    inputs: list[Signal]                   # in the FMU's input order
    start_values: dict[str, float]         # fixed for every run (the scenario's, then the spec's)
    parameters: list[Parameter]
    method: str
    count: int                             # random draws (per grid point)
    seed: int | None
    outputs: list[OutputSpec]
    reference: dict | None = None          # output name -> (time, values), for the L1 metric
    trajectory_points: int = DEFAULT_TRAJECTORY_POINTS
    scenario_name: str | None = None
    samples: "np.ndarray | None" = field(default=None, compare=False)  # runs x parameters

    @property
    def runs(self) -> int:
        return len(self.samples)


def load_spec(path: Path, harness: Path | None = None):
    """Read and check a spec. Nothing is built: an FMU named by model and variant is described
    by the model's interface until a run builds it (`build_fmu`). A spec that names closed-loop
    `systems` gives a LoopSweepSpec (flexlink.sweep.loop_spec)."""
    path = Path(path)
    data = read_toml(path)
    from .loop_spec import is_loop_spec, load_loop_spec
    if is_loop_spec(data):
        return load_loop_spec(path, data, harness)
    scenario = _scenario(path, data, harness)  # first: a closed-loop case here is told where it goes
    for key in data:
        if key not in TOP_KEYS:
            raise InputError(at_key(path, "", key), f"unknown key (known: {', '.join(sorted(TOP_KEYS))})")
    return _checked_spec(path, data, scenario, _fmu(path, data))


def _checked_spec(path, data, scenario, fmu: FmuSource) -> SweepSpec:
    if scenario is not None:
        for key in ("start", "stop", "step", "inputs"):
            if key in data:
                raise InputError(at_key(path, "", key), "give either a scenario or inline "
                                 "start/stop/step/inputs, not both")
        grid = scenario.grid
        signals = {s.name: s for s in scenario.inputs.values()}
        start_values = dict(scenario.start_values)
    else:
        grid = read_grid(path, data)
        signals = {name: parse_signal(name, spec, grid, path) for name, spec in _input_tables(path, data)}
        start_values = {}
    inputs = _inputs(path, fmu, signals, scenario)
    start_values.update(_start_values(path, data, fmu))
    parameters = _parameters(path, data, fmu)
    method, count, seed = read_sampling(path, data, parameters)
    outputs = _outputs(path, data, fmu)
    points = read_trajectory_points(path, data)
    check_size(path, parameters, count, points, len(outputs))
    samples = sample_table(parameters, method, count, seed)
    _check_samples(path, fmu, parameters, samples)
    return SweepSpec(path=path, description=str(data.get("description", "")), fmu=fmu, grid=grid,
                     inputs=inputs, start_values=start_values, parameters=parameters, method=method,
                     count=count, seed=seed, outputs=outputs,
                     reference=_reference(path, data, scenario, fmu, outputs),
                     trajectory_points=points,
                     scenario_name=scenario.name if scenario else None,
                     samples=samples)




def _check_samples(path, fmu: FmuSource, parameters, samples) -> None:
    """Every value a run will set, through our models' own parameter rules (open bounds and
    all) when the FMU is ours; the modelDescription's min/max were checked at load."""
    if fmu.model is None:
        return
    from ..catalog import MODELS
    interface = MODELS[fmu.model].interface
    for j, parameter in enumerate(parameters):
        variable = interface[parameter.name] if parameter.name in interface else None
        if variable is None or _all_admitted(variable, samples[:, j]):
            continue
        for value in samples[:, j]:
            reason = variable.problem(float(value))
            if reason is not None:
                raise InputError(at_key(path, f"parameters.{parameter.name}"),
                                 f"{float(value)!r} is not a valid {parameter.name}: {reason}")


def _all_admitted(variable, values: np.ndarray) -> bool:
    """Whether every value passes the variable's rule, from its extremes: the rule is an
    interval (and whole numbers, for an Integer), so a column between two admitted values
    passes. False sends the caller through every value, to name the first that fails."""
    if not len(values) or not np.isfinite(values).all():
        return not len(values)
    if variable.bounds.integer and not np.array_equal(values, np.floor(values)):
        return False
    return variable.problem(float(values.min())) is None and variable.problem(float(values.max())) is None


def _scenario(path, data, harness):
    name = data.get("scenario")
    if name is None:
        return None
    if not isinstance(name, str) or not name:
        raise InputError(at_key(path, "", "scenario"), f"{name!r} must be a case name or a scenario file")
    if harness is None:
        from ..paths import HARNESS as harness
    candidates = [path.parent / name, Path(harness) / name]
    for candidate in candidates:
        file = candidate / "scenario.toml" if candidate.is_dir() else candidate
        if file.is_file():
            scenario = load_scenario(file)
            if scenario.loop is not None:
                raise InputError(at_key(path, "", "scenario"), f"{name!r} is a closed-loop case (a plant "
                                 f"and a controller FMU): name it in `systems = [\"{name}\"]` for a "
                                 "closed-loop sweep (docs/sweeps.md)")
            return scenario
    raise InputError(at_key(path, "", "scenario"), f"{name!r} is neither a case under "
                     f"{harness} nor a scenario file beside the spec")


def _fmu(path, data) -> FmuSource:
    table = data.get("fmu")
    if not isinstance(table, dict):
        raise InputError(at_key(path, "", "fmu"), "missing [fmu] table (path, or model and variant)")
    for key in table:
        if key not in FMU_KEYS:
            raise InputError(at_key(path, "fmu", key), f"unknown key (known: {', '.join(sorted(FMU_KEYS))})")
    if ("path" in table) == ("model" in table):
        raise InputError(at_key(path, "fmu"), "give exactly one of 'path' and 'model'")
    if "path" in table:
        if "variant" in table:
            raise InputError(at_key(path, "fmu", "variant"), "a variant goes with 'model', not 'path'")
        fmu_path = path.parent / str(table["path"])
        if not fmu_path.is_file():
            raise InputError(at_key(path, "fmu", "path"), f"{str(fmu_path)!r} is not a file")
        return read_fmu(fmu_path, where=at_key(path, "fmu", "path"))
    return _named_fmu(path, table)


def _named_fmu(path, table) -> FmuSource:
    """One of our models, described by its interface: the variables its modelDescription will
    have, without building it."""
    from ..catalog import MODELS
    model, variant = table["model"], table.get("variant", "native")
    if model not in MODELS:
        raise InputError(at_key(path, "fmu", "model"), f"unknown model {model!r} (known: {', '.join(MODELS)})")
    if variant not in VARIANTS:
        raise InputError(at_key(path, "fmu", "variant"), f"{variant!r} must be one of {', '.join(VARIANTS)}")
    interface = MODELS[model].interface
    variables = {v.name: FmuVariable(v.name, v.value_reference, v.causality, v.type, v.unit, v.min, v.max,
                                     None if v.start is None else float(v.start))
                 for v in interface.variables}
    return FmuSource(None, f"{model} ({variant})", None, variables, interface.default_tolerance,
                     model=model, variant=variant)


def build_fmu(spec: SweepSpec, folder: Path) -> SweepSpec:
    """The spec with its model-named FMU: dist/'s when its sources are the current ones,
    else built into `folder` for this machine (a spec that names a file is returned as it
    is)."""
    source = spec.fmu
    if source.path is not None:
        return spec
    from ..build import sweep_fmu  # this machine's binary only; dist/'s FMU if its sources match
    fmu = sweep_fmu(source.model, source.variant, folder)
    built = read_fmu(fmu, where=at_key(spec.path, "fmu", "model"))
    return replace(spec, fmu=replace(built, variant=source.variant))


def _float_or_none(text) -> float | None:
    return None if text is None else float(text)


def read_fmu(fmu: Path, where) -> FmuSource:
    from ..inputs.fmu_archive import check_archive
    check_archive(fmu, where)
    try:
        from fmpy import read_model_description
        description = read_model_description(str(fmu))
    except Exception as error:  # fmpy raises many kinds; the message says what is wrong
        raise InputError(where, f"cannot read the FMU's modelDescription: {type(error).__name__}: {error}") from None
    if description.fmiVersion != "2.0" or description.coSimulation is None:
        raise InputError(where, f"{fmu} is not an FMI 2.0 co-simulation FMU")
    variables = {v.name: FmuVariable(v.name, v.valueReference, v.causality, v.type, v.unit or "",
                                     _float_or_none(v.min), _float_or_none(v.max),
                                     float(v.start) if v.start is not None and v.type in ("Real", "Integer") else None)
                 for v in description.modelVariables}
    experiment = description.defaultExperiment
    identifier = description.coSimulation.modelIdentifier
    from ..catalog import our_model
    return FmuSource(Path(fmu), identifier, description.guid, variables,
                     _float_or_none(experiment.tolerance) if experiment else None,
                     model=our_model(identifier, description.generationTool),
                     sha256=hashlib.sha256(Path(fmu).read_bytes()).hexdigest())


def _input_tables(path, data):
    for name, spec in table_at(path, data, "inputs").items():
        if not isinstance(spec, dict):
            raise InputError(at_key(path, "inputs", name), "must be a table with a 'shape'")
        yield name, spec


def _inputs(path, fmu: FmuSource, signals: dict[str, Signal], scenario) -> list[Signal]:
    where = scenario.path if scenario else path
    for name in signals:
        if name not in fmu.variables or fmu.variables[name].causality != "input":
            raise InputError(at_key(where, f"inputs.{name}"), f"{name!r} is not an input of {fmu.identifier}")
    for variable in fmu.of("input"):
        if variable.name not in signals:
            # an undriven input would silently keep its start value
            raise InputError(at_key(where, "inputs"), f"input {variable.name!r} of {fmu.identifier} is not given")
    return [signals[v.name] for v in fmu.of("input")]


def _start_values(path, data, fmu: FmuSource) -> dict[str, float]:
    values = {}
    for name, value in table_at(path, data, "start_values").items():
        where = at_key(path, "start_values", name)
        variable = _settable_parameter(where, fmu, name)
        values[name] = number(path, {name: value}, "start_values", name)
        _check_whole(where, variable, [values[name]])
        check_in_range(where, variable, [values[name]])
    return values


def _settable_parameter(where, fmu: FmuSource, name: str) -> FmuVariable:
    variable = fmu.variables.get(name)
    if variable is None or variable.causality != "parameter":
        known = ", ".join(v.name for v in fmu.of("parameter"))
        raise InputError(where, f"{name!r} is not a parameter of {fmu.identifier} (parameters: {known})")
    if variable.type not in ("Real", "Integer"):
        raise InputError(where, f"{name!r} is a {variable.type} parameter; only Real and Integer "
                         "parameters can be set")
    return variable


def _check_whole(where, variable: FmuVariable, values) -> None:
    for value in values if variable.type == "Integer" else ():
        if value != math.floor(value):
            raise InputError(where, f"{value!r} is not a whole number, and {variable.name} is an Integer")


def check_in_range(where, variable: FmuVariable, values) -> None:
    """Refuse a value outside the FMU's declared [min, max] before anything runs."""
    low = -math.inf if variable.min is None else variable.min
    high = math.inf if variable.max is None else variable.max
    for value in values:
        if not low <= value <= high:
            raise InputError(where, f"{value!r} lies outside the valid range of {variable.name} "
                             f"[{low:g}, {high:g}] {variable.unit}".rstrip())


def _parameters(path, data, fmu: FmuSource) -> list[Parameter]:
    tables = table_at(path, data, "parameters")
    if not tables:
        raise InputError(at_key(path, "", "parameters"), "no [parameters.<name>] table: nothing varies")
    parameters = []
    for name, spec in tables.items():
        table = f"parameters.{name}"
        if not isinstance(spec, dict):
            raise InputError(at_key(path, "parameters", name), "must be a table")
        variable = _settable_parameter(at_key(path, table), fmu, name)
        parameter = parse_parameter(path, table, name, spec, variable.min, variable.max)
        if variable.type == "Integer":
            if parameter.is_random:
                raise InputError(at_key(path, table), f"{name!r} is an Integer parameter: give a grid "
                                 "(values = [...]), not a distribution")
            _check_whole(at_key(path, table), variable, parameter.values)
        check_in_range(at_key(path, table), variable, parameter.extremes())
        parameters.append(parameter)
    return parameters




def _outputs(path, data, fmu: FmuSource) -> list[OutputSpec]:
    tables = table_at(path, data, "outputs")
    if not tables:
        return [OutputSpec(v.name, v.unit) for v in fmu.of("output")]
    outputs = []
    for name, spec in tables.items():
        table = f"outputs.{name}"
        if name not in fmu.variables or fmu.variables[name].causality != "output":
            known = ", ".join(v.name for v in fmu.of("output"))
            raise InputError(at_key(path, table), f"{name!r} is not an output of {fmu.identifier} (outputs: {known})")
        if not isinstance(spec, dict):
            raise InputError(at_key(path, "outputs", name), "must be a table (it may be empty)")
        for key in spec:
            if key not in OUTPUT_KEYS:
                raise InputError(at_key(path, table, key), f"unknown key (known: {', '.join(sorted(OUTPUT_KEYS))})")
        band = positive(path, spec, table, "settling_band", DEFAULT_SETTLING_BAND)
        if band >= 1:
            raise InputError(at_key(path, table, "settling_band"), f"{band!r} must be a fraction of the range below 1")
        outputs.append(OutputSpec(name, fmu.variables[name].unit, band))
    return outputs


def _reference(path, data, scenario, fmu: FmuSource, outputs) -> dict | None:
    """`reference = "scenario"`: the scenario's reference data; else a CSV file (time first)."""
    value = data.get("reference")
    if value is None:
        return None
    where = at_key(path, "", "reference")
    if not isinstance(value, str) or not value:
        raise InputError(where, f"{value!r} must be \"scenario\" or a CSV file")
    if value == "scenario":
        if scenario is None:
            raise InputError(where, "\"scenario\" needs a scenario in the spec")
        from ..harness.refdata import load_reference
        # an FMU that is not ours compares with the reference of the scenario's first model
        model = fmu.model if fmu.model in scenario.models else scenario.models[0]
        data_ = load_reference(scenario, model).data
    else:
        from ..inputs.csvio import read_csv
        data_ = read_csv(path.parent / value)
    names = [o.name for o in outputs if o.name in data_.dtype.names]
    if not names:
        raise InputError(where, "the reference has none of the measured outputs")
    return {n: (data_["time"].astype(float), data_[n].astype(float)) for n in names}

