"""Scenario files: `harness/<case>/scenario.toml`, one validation case each.

Loading checks everything that can be checked without an FMU: TOML syntax, known keys,
signal shapes, times and step, tolerances, and that inputs and outputs belong to the models
named. Every problem raises InputError with the file, line and key.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..catalog import MODELS
from ..inputs.errors import InputError, at_key
from ..inputs.signals import Grid, Signal, parse_signal, read_grid
from ..inputs.toml_file import number, positive, read_toml, table_at

SCENARIO_FILE = "scenario.toml"
TOP_KEYS = {"description", "models", "start", "stop", "step", "timeout", "reference",
            "start_values", "inputs", "outputs", "profiles"}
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
        for key in spec:
            if key not in OUTPUT_KEYS:
                raise InputError(at_key(path, table, key), f"unknown key (known: {', '.join(sorted(OUTPUT_KEYS))})")
        rel = positive(path, spec, table, "max_rel_range") if "max_rel_range" in spec else None
        tube = number(path, spec, table, "max_tube_fraction", 0.0)
        if not 0.0 <= tube <= 1.0:
            raise InputError(at_key(path, table, "max_tube_fraction"), f"{tube!r} must lie in [0, 1]")
        tolerances[name] = Tolerance(positive(path, spec, table, "max_abs"), rel, tube)
    if not tolerances:
        raise InputError(path, "no [outputs.<name>] table: nothing would be checked")
    return tolerances


def _start_values(path, data, models) -> dict[str, float]:
    values = {}
    for name, value in table_at(path, data, "start_values").items():
        for model in models:
            if name not in MODELS[model].interface or MODELS[model].interface[name].causality != "parameter":
                raise InputError(at_key(path, "start_values", name), f"{name!r} is not a parameter of {model}")
        values[name] = number(path, {name: value}, "start_values", name)
    return values
