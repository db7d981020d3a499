"""Closed-loop sweep specs: one or more closed-loop systems (a plant under a controller), the
plant and controller parameters that vary, and the limits a run must keep to pass.

    description = "SMC against LQR under payload uncertainty"
    systems = ["tlfm_amm_smc_move", "tlfm_amm_lqr_move"]   # closed-loop cases, or .ssp files
    plant_variant = "native"   # the cases' plant FMU: native (default) or python (pythonfmu)
    [start_values.plant]
    inertia_model = 1
    [parameters.plant.payload_mass]
    linspace = [0.05, 0.3, 26]
    [limits]
    overshoot = 5.0          # %
    peak_deflection = 0.02   # rad

Every system runs every sample, so their rows compare controllers on the same plants. The
systems must share the plant model, the communication grid and the joints; a parameter under
[parameters.controller] must be a parameter of every system's controller. As with open-loop
specs, every problem raises InputError with file, line and key, and loading builds nothing.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..inputs.errors import InputError, at_key
from ..inputs.signals import Grid
from ..inputs.toml_file import number, positive, table_at
from .loop_system import LoopSystem, part_interface
from .sampling import Parameter, check_size, parse_parameter, read_sampling, read_trajectory_points, sample_table

TOP_KEYS = {"description", "systems", "plant_variant", "start_values", "parameters", "sampling",
            "limits", "trajectory_points"}
VARIANTS = ("native", "python")   # the plant FMU of a case; controllers are native only
PARTS = ("plant", "controller")
# what [limits] can bound, each a LoopMetrics field (flexlink.closed_loop) and its unit
LIMITS = {"overshoot": "%", "settling_time": "s", "steady_state_error": "rad", "peak_deflection": "rad",
          "peak_effort": "V or N.m", "rms_effort": "V or N.m", "iae": "rad.s"}
METRICS = tuple(LIMITS)


@dataclass(frozen=True)
class LoopSweepSpec:
    path: Path
    description: str
    systems: tuple[LoopSystem, ...]
    start_values: dict[str, dict[str, float]]   # part -> name -> value, for every run
    parameters: list[Parameter]                 # names "plant.<name>" / "controller.<name>"
    method: str
    count: int
    seed: int | None
    limits: dict[str, float]
    trajectory_points: int
    plant_variant: str = "native"
    samples: np.ndarray = field(compare=False, default=None)   # runs of ONE system x parameters

    @property
    def plant(self) -> str:
        return self.systems[0].plant

    @property
    def grid(self) -> Grid:
        return self.systems[0].grid

    @property
    def runs(self) -> int:
        """Every system runs every sample."""
        return len(self.samples) * len(self.systems)


def is_loop_spec(data: dict) -> bool:
    return "systems" in data


def load_loop_spec(path: Path, data: dict, harness: Path | None = None) -> LoopSweepSpec:
    for key in data:
        if key not in TOP_KEYS:
            raise InputError(at_key(path, "", key), f"unknown key in a closed-loop sweep "
                             f"(known: {', '.join(sorted(TOP_KEYS))})")
    systems = _systems(path, data, harness)
    start_values = {part: _start_values(path, data, part, systems) for part in PARTS}
    systems = tuple(replace(s, plant_values={**s.plant_values, **start_values["plant"]},
                            controller_values={**s.controller_values, **start_values["controller"]})
                    for s in systems)
    parameters = _parameters(path, data, systems)
    method, count, seed = read_sampling(path, data, parameters)
    points = read_trajectory_points(path, data)
    joints = len(_law(systems[0]).joints)
    check_size(path, parameters, count * len(systems), points, 4 * joints)
    samples = sample_table(parameters, method, count, seed)
    _check_samples(path, systems, parameters, samples)
    return LoopSweepSpec(path, str(data.get("description", "")), systems, start_values, parameters,
                         method, count, seed, _limits(path, data), points, _variant(path, data), samples)


def _variant(path, data) -> str:
    variant = data.get("plant_variant", "native")
    if variant not in VARIANTS:
        raise InputError(at_key(path, "", "plant_variant"), f"{variant!r} must be one of {', '.join(VARIANTS)}")
    return variant


def _law(system: LoopSystem):
    from ..closed_loop import law_of
    return law_of(system.controller)


def _systems(path, data, harness) -> tuple[LoopSystem, ...]:
    names = data["systems"]
    where = at_key(path, "", "systems")
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) and n for n in names):
        raise InputError(where, f"{names!r} must be a closed-loop case name or .ssp file, or a list of them")
    if len(set(names)) != len(names):
        raise InputError(where, "a system is named twice")
    systems = tuple(_system(path, name, harness) for name in names)
    first = systems[0]
    for system in systems[1:]:
        for what, a, b in (("plant", first.plant, system.plant), ("grid", first.grid, system.grid),
                           ("joints", _law(first).joints, _law(system).joints)):
            if a != b:
                raise InputError(where, f"{system.name} and {first.name} differ in their {what} "
                                 f"({b} and {a}); the systems of one sweep are compared run for run")
    return systems


def _system(path, name: str, harness) -> LoopSystem:
    where = at_key(path, "", "systems")
    if name.endswith(".ssp"):
        from .loop_ssp import read_ssp_system
        return read_ssp_system(path.parent / name, where)
    from ..harness.scenario import load_scenario
    if harness is None:
        from ..paths import HARNESS as harness
    for candidate in (path.parent / name, Path(harness) / name):
        file = candidate / "scenario.toml" if candidate.is_dir() else candidate
        if file.is_file():
            scenario = load_scenario(file)
            loop = scenario.loop
            if loop is None:
                raise InputError(where, f"{name!r} is an open-loop case; give it as `scenario` in an "
                                 "open-loop sweep")
            return LoopSystem(scenario.name, file, loop.plant, loop.controller, dict(loop.plant_parameters),
                              loop.controller_values(), scenario.grid, loop.settling_band)
    raise InputError(where, f"{name!r} is neither a closed-loop case under {harness}, nor a case "
                     "folder or .ssp file beside the spec")


def _variable(where, systems, part: str, name: str):
    """The parameter `name` of every system's plant or controller (their interfaces)."""
    found = None
    for system in systems:
        interface = part_interface(system, part)
        if name not in interface or interface[name].causality != "parameter":
            known = ", ".join(v.name for v in interface.parameters)
            raise InputError(where, f"{name!r} is not a parameter of {interface.model_identifier} "
                             f"(the {part} of {system.name}; parameters: {known})")
        found = interface[name]
    return found


def _part_tables(path, data, key: str):
    tables = table_at(path, data, key)
    for part, table in tables.items():
        if part not in PARTS:
            raise InputError(_part_where(path, key, part, table), f"unknown part (known: {', '.join(PARTS)}): "
                             f"a closed-loop sweep names each value under [{key}.plant] or [{key}.controller]")
        if not isinstance(table, dict):
            raise InputError(at_key(path, key, part), "must be a table")
        yield part, table


def _part_where(path, key: str, part: str, table) -> str:
    """Where [key.part] or its first sub-table [key.part.name] begins."""
    first = next(iter(table), None) if isinstance(table, dict) else None
    if first is not None and isinstance(table[first], dict):
        return at_key(path, f"{key}.{part}.{first}")
    return at_key(path, f"{key}.{part}") if isinstance(table, dict) else at_key(path, key, part)


def _start_values(path, data, part: str, systems) -> dict[str, float]:
    values = {}
    for found, table in _part_tables(path, data, "start_values"):
        if found != part:
            continue
        for name in table:
            where = at_key(path, f"start_values.{part}", name)
            variable = _variable(where, systems, part, name)
            values[name] = number(path, table, f"start_values.{part}", name)
            problem = variable.problem(values[name])
            if problem:
                raise InputError(where, f"{values[name]!r} {problem}")
    return values


def _parameters(path, data, systems) -> list[Parameter]:
    parameters = []
    for part, table in _part_tables(path, data, "parameters"):
        for name, spec in table.items():
            key = f"parameters.{part}.{name}"
            if not isinstance(spec, dict):
                raise InputError(at_key(path, f"parameters.{part}", name), "must be a table")
            variable = _variable(at_key(path, key), systems, part, name)
            if variable.type == "Integer" and "distribution" in spec:
                raise InputError(at_key(path, key), f"{name!r} is an Integer parameter: give a grid "
                                 "(values = [...]), not a distribution")
            parameters.append(parse_parameter(path, key, f"{part}.{name}", spec, variable.min, variable.max))
    if not parameters:
        raise InputError(at_key(path, "", "parameters"), "no [parameters.plant.<name>] or "
                         "[parameters.controller.<name>] table: nothing varies")
    return parameters


def _check_samples(path, systems, parameters, samples) -> None:
    """Every value a run will set, through the models' own parameter rules."""
    for j, parameter in enumerate(parameters):
        part, _, name = parameter.name.partition(".")
        where = at_key(path, f"parameters.{part}.{name}")
        variable = _variable(where, systems, part, name)
        for value in samples[:, j]:
            reason = variable.problem(float(value))
            if reason is None and variable.type == "Integer" and value != math.floor(value):
                reason = "must be a whole number"
            if reason is not None:
                raise InputError(where, f"{float(value)!r} is not a valid {name}: {reason}")


def _limits(path, data) -> dict[str, float]:
    table = table_at(path, data, "limits")
    for key in table:
        if key not in LIMITS:
            raise InputError(at_key(path, "limits", key), f"unknown limit (known: {', '.join(LIMITS)})")
    return {key: positive(path, table, "limits", key) for key in table}
