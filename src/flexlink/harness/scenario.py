"""Scenario files: `harness/<case>/scenario.toml`, one validation case each.

Loading checks everything that can be checked without an FMU: TOML syntax, known keys,
signal shapes, times and step, tolerances, and that inputs and outputs belong to the models
named. Every problem raises InputError with the file, line and key.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..catalog import CONTROLLERS, MODELS
from ..closed_loop import DEFAULT_SETTLING_BAND, LAWS, law_of
from ..inputs.errors import InputError, at_key
from ..inputs.signals import Grid, Signal, parse_signal, read_grid
from ..inputs.toml_file import number, positive, read_toml, table_at

SCENARIO_FILE = "scenario.toml"
TOP_KEYS = {"description", "models", "start", "stop", "step", "timeout", "reference",
            "start_values", "inputs", "outputs", "profiles"}
# a closed-loop case names a plant and a controller instead of models and inputs
LOOP_KEYS = {"description", "start", "stop", "step", "timeout", "plant", "controller", "metrics",
             "outputs", "profiles"}
PART_KEYS = {"model", "parameters"}
METRICS_KEYS = {"settling_band"}
OUTPUT_KEYS = {"max_abs", "max_rel_range", "max_tube_fraction"}
# strict: the [outputs.<name>] bounds, for our FMUs (exact to rounding on any platform);
# engineering: [profiles.engineering], what the printed data can resolve, for any FMU
PROFILES = ("strict", "engineering")
ENGINEERING_KEYS = {"max_rel_range", "max_tube_fraction", "reasoning"}
DEFAULT_TIMEOUT = 120.0


@dataclass(frozen=True)
class Tolerance:
    """Pass bounds of one output: max |error| (SI), max |error| / reference range (either may
    be None: not checked), and the largest fraction of samples allowed outside fmpy's tube."""

    max_abs: float | None
    max_rel_range: float | None = None
    max_tube_fraction: float = 0.0


@dataclass(frozen=True)
class Loop:
    """A closed-loop case: the plant (the scenario's one model) under a controller FMU,
    each with its parameter values; the settling band of the metrics (a fraction of the
    move)."""

    plant: str
    controller: str
    plant_parameters: dict[str, float]
    controller_parameters: dict[str, float]
    settling_band: float = DEFAULT_SETTLING_BAND

    def controller_values(self) -> dict[str, float]:
        """Every controller parameter: the interface's defaults, overridden by the case."""
        interface = controller_interface(self.controller)
        return {**(interface.defaults() if interface is not None else {}), **self.controller_parameters}


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path
    description: str
    models: tuple[str, ...]
    grid: Grid
    inputs: dict[str, Signal]
    tolerances: dict[str, Tolerance]
    start_values: dict[str, float] = field(default_factory=dict)
    timeout: float = DEFAULT_TIMEOUT
    reference: str | None = None  # shared stem of the reference files, e.g. "measured"
    engineering: dict[str, Tolerance] | None = None   # the engineering profile's bounds
    engineering_reasoning: str = ""
    loop: Loop | None = None         # a closed-loop case: the controller around the plant

    @property
    def folder(self) -> Path:
        return self.path.parent

    def bounds(self, profile: str) -> dict[str, Tolerance]:
        """The pass bounds of every checked output under a profile (strict or engineering)."""
        if profile == "strict":
            return self.tolerances
        if profile == "engineering" and self.engineering is not None:
            return self.engineering
        if profile == "engineering":
            raise InputError(self.path, "this scenario has no [profiles.engineering] table; add one, "
                             "or pass --profile strict to apply its [outputs.<name>] bounds")
        raise InputError("--profile", f"unknown profile {profile!r} (known: {', '.join(PROFILES)})")

    def reference_stem(self, model: str) -> str:
        return self.reference or model

    def inputs_of(self, model: str) -> list[Signal]:
        """The scenario inputs this model takes, in the model's interface order."""
        names = [v.name for v in MODELS[model].interface.inputs]
        return [self.inputs[n] for n in names if n in self.inputs]


def find_scenarios(root: Path) -> list[Path]:
    return sorted(Path(root).glob(f"*/{SCENARIO_FILE}"))


def load_scenario(path: Path) -> Scenario:
    path = Path(path)
    data = read_toml(path)
    if "controller" in data:
        return _load_loop(path, data)
    for key in data:
        if key not in TOP_KEYS:
            raise InputError(at_key(path, "", key), f"unknown key (known: {', '.join(sorted(TOP_KEYS))})")
    models = _models(path, data)
    grid = read_grid(path, data)
    inputs = _inputs(path, data, grid, models)
    tolerances = _tolerances(path, data, models)
    engineering, reasoning = _engineering(path, data, tolerances)
    return Scenario(name=path.parent.name, path=path, description=str(data.get("description", "")),
                    models=models, grid=grid, inputs=inputs, tolerances=tolerances,
                    start_values=_start_values(path, data, models),
                    timeout=positive(path, data, "", "timeout", DEFAULT_TIMEOUT),
                    reference=_stem(path, data), engineering=engineering, engineering_reasoning=reasoning)


def _engineering(path, data, tolerances) -> tuple[dict[str, Tolerance] | None, str]:
    """[profiles.engineering]: one relative bound and tube for every checked output, with the
    reasoning behind it."""
    profiles = table_at(path, data, "profiles")
    for name in profiles:
        if name != "engineering":
            raise InputError(at_key(path, "profiles", name), "unknown profile (known: engineering; "
                             "strict is the [outputs.<name>] bounds)")
    if "engineering" not in profiles:
        return None, ""
    table = "profiles.engineering"
    spec = profiles["engineering"]
    if not isinstance(spec, dict):
        raise InputError(at_key(path, "profiles", "engineering"), "must be a table")
    for key in spec:
        if key not in ENGINEERING_KEYS:
            raise InputError(at_key(path, table, key), f"unknown key (known: {', '.join(sorted(ENGINEERING_KEYS))})")
    reasoning = spec.get("reasoning")
    if not isinstance(reasoning, str) or not reasoning.strip():
        raise InputError(at_key(path, table), "needs a 'reasoning' text: why these bounds")
    rel = positive(path, spec, table, "max_rel_range")
    tube = number(path, spec, table, "max_tube_fraction", 0.0)
    if not 0.0 <= tube <= 1.0:
        raise InputError(at_key(path, table, "max_tube_fraction"), f"{tube!r} must lie in [0, 1]")
    return {name: Tolerance(None, rel, tube) for name in tolerances}, " ".join(reasoning.split())


def _stem(path, data) -> str | None:
    stem = data.get("reference")
    if stem is not None and (not isinstance(stem, str) or not stem or "/" in stem):
        raise InputError(at_key(path, "", "reference"),
                         f"{stem!r} must be a file stem such as \"measured\" (for measured_ref.csv)")
    return stem


def _models(path, data) -> tuple[str, ...]:
    models = data.get("models")
    if not isinstance(models, list) or not models or not all(isinstance(m, str) for m in models):
        raise InputError(at_key(path, "", "models"), "must be a non-empty list of model identifiers")
    for model in models:
        if model not in MODELS:
            raise InputError(at_key(path, "", "models"),
                             f"unknown model {model!r} (known: {', '.join(MODELS)})")
    return tuple(models)


def _inputs(path, data, grid, models) -> dict[str, Signal]:
    inputs = {}
    for name, spec in table_at(path, data, "inputs").items():
        if not isinstance(spec, dict):
            raise InputError(at_key(path, "inputs", name), "must be a table with a 'shape'")
        if not any(name in MODELS[m].interface and MODELS[m].interface[name].causality == "input"
                   for m in models):
            raise InputError(at_key(path, f"inputs.{name}"),
                             f"{name!r} is not an input of {', '.join(models)}")
        inputs[name] = parse_signal(name, spec, grid, path)
    for model in models:
        for variable in MODELS[model].interface.inputs:
            if variable.name not in inputs:
                # an undriven input would silently keep its start value in one tool and not another
                raise InputError(at_key(path, "inputs"),
                                 f"input {variable.name!r} of {model} is not given")
    return inputs


def _tolerances(path, data, models) -> dict[str, Tolerance]:
    tolerances = {}
    for name, spec in table_at(path, data, "outputs").items():
        table = f"outputs.{name}"
        if not isinstance(spec, dict):
            raise InputError(at_key(path, "outputs", name), "must be a table of bounds")
        for model in models:
            if name not in MODELS[model].interface or MODELS[model].interface[name].causality != "output":
                raise InputError(at_key(path, table), f"{name!r} is not an output of {model}")
        tolerances[name] = _tolerance(path, spec, table)
    if not tolerances:
        raise InputError(path, "no [outputs.<name>] table: nothing would be checked")
    return tolerances


def _tolerance(path, spec, table) -> Tolerance:
    for key in spec:
        if key not in OUTPUT_KEYS:
            raise InputError(at_key(path, table, key), f"unknown key (known: {', '.join(sorted(OUTPUT_KEYS))})")
    rel = positive(path, spec, table, "max_rel_range") if "max_rel_range" in spec else None
    tube = number(path, spec, table, "max_tube_fraction", 0.0)
    if not 0.0 <= tube <= 1.0:
        raise InputError(at_key(path, table, "max_tube_fraction"), f"{tube!r} must lie in [0, 1]")
    return Tolerance(positive(path, spec, table, "max_abs"), rel, tube)


def _start_values(path, data, models) -> dict[str, float]:
    values = {}
    for name, value in table_at(path, data, "start_values").items():
        for model in models:
            if name not in MODELS[model].interface or MODELS[model].interface[name].causality != "parameter":
                raise InputError(at_key(path, "start_values", name), f"{name!r} is not a parameter of {model}")
        values[name] = number(path, {name: value}, "start_values", name)
    return values


# ---- closed-loop cases -----------------------------------------------------------------------

def _load_loop(path: Path, data: dict) -> Scenario:
    for key in data:
        if key == "inputs":
            raise InputError(at_key(path, "", key), "a closed-loop case has no inputs: its controller "
                             "drives the plant's inputs")
        if key not in LOOP_KEYS:
            raise InputError(at_key(path, "", key), f"unknown key in a closed-loop case "
                             f"(known: {', '.join(sorted(LOOP_KEYS))})")
    plant, plant_parameters = _part(path, data, "plant")
    controller, controller_parameters = _part(path, data, "controller")
    _check_pair(path, plant, controller)
    _check_parameters(path, "plant", plant_parameters, MODELS[plant].interface)
    interface = controller_interface(controller)
    if interface is not None:
        _check_parameters(path, "controller", controller_parameters, interface)
    metrics = table_at(path, data, "metrics")
    for key in metrics:
        if key not in METRICS_KEYS:
            raise InputError(at_key(path, "metrics", key), f"unknown key (known: {', '.join(sorted(METRICS_KEYS))})")
    band = positive(path, metrics, "metrics", "settling_band", DEFAULT_SETTLING_BAND)
    if band >= 1:
        raise InputError(at_key(path, "metrics", "settling_band"), f"{band!r} must be a fraction of the move below 1")
    loop = Loop(plant, controller, plant_parameters, controller_parameters, band)
    tolerances = _loop_tolerances(path, data, loop)
    engineering, reasoning = _engineering(path, data, tolerances)
    return Scenario(name=path.parent.name, path=path, description=str(data.get("description", "")),
                    models=(plant,), grid=read_grid(path, data), inputs={}, tolerances=tolerances,
                    start_values=plant_parameters, timeout=positive(path, data, "", "timeout", DEFAULT_TIMEOUT),
                    engineering=engineering, engineering_reasoning=reasoning, loop=loop)


def controller_interface(controller: str):
    """The controller FMU's interface from the catalog (None for a law the catalog does not
    ship yet)."""
    entry = CONTROLLERS.get(controller)
    return entry.interface if entry is not None else None


def _part(path, data, name) -> tuple[str, dict[str, float]]:
    """[plant] or [controller]: its model identifier and parameter values."""
    spec = table_at(path, data, name)
    if not spec:
        raise InputError(at_key(path, "", name), f"a closed-loop case needs a [{name}] table with a 'model'")
    for key in spec:
        if key not in PART_KEYS:
            raise InputError(at_key(path, name, key), f"unknown key (known: {', '.join(sorted(PART_KEYS))})")
    model = spec.get("model")
    if not isinstance(model, str) or not model:
        raise InputError(at_key(path, name, "model"), f"{model!r} must be a model identifier")
    table = f"{name}.parameters"
    values = table_at(path, spec, "parameters")
    return model, {key: number(path, values, table, key) for key in values}


def _check_pair(path, plant, controller) -> None:
    if plant not in MODELS:
        raise InputError(at_key(path, "plant", "model"), f"unknown plant {plant!r} (known: {', '.join(MODELS)})")
    try:
        law = law_of(controller)
    except KeyError:
        raise InputError(at_key(path, "controller", "model"), f"unknown controller {controller!r} "
                         f"(known: {', '.join(LAWS)})") from None
    if law.plant != plant:
        raise InputError(at_key(path, "controller", "model"), f"{controller} closes the loop on "
                         f"{law.plant}, not on {plant}")


def _check_parameters(path, part, values, interface) -> None:
    for name, value in values.items():
        key = (f"{part}.parameters", name)
        if name not in interface or interface[name].causality != "parameter":
            raise InputError(at_key(path, *key), f"{name!r} is not a parameter of {interface.model_identifier}")
        problem = interface[name].problem(value)
        if problem:
            raise InputError(at_key(path, *key), f"{value!r} {problem}")


def _loop_tolerances(path, data, loop: Loop) -> dict[str, Tolerance]:
    """[outputs.<name>] of a closed-loop case: plant outputs and controller outputs."""
    known = {v.name for v in MODELS[loop.plant].interface.outputs} | set(law_of(loop.controller).outputs)
    tolerances = {}
    for name, spec in table_at(path, data, "outputs").items():
        table = f"outputs.{name}"
        if name not in known:
            raise InputError(at_key(path, table), f"{name!r} is not an output of {loop.plant} or {loop.controller}")
        if not isinstance(spec, dict):
            raise InputError(at_key(path, "outputs", name), "must be a table of bounds")
        tolerances[name] = _tolerance(path, spec, table)
    if not tolerances:
        raise InputError(path, "no [outputs.<name>] table: nothing would be checked")
    return tolerances
