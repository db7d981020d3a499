"""The harness's closed-loop master: a plant FMU and a controller FMU (both FMI 2.0
co-simulation) stepped together by fmpy at a fixed communication step.

Jacobi: at each communication point the master reads both FMUs' outputs, hands each the
other's (name to name: the controller's measurement inputs carry the plant outputs' names,
its control outputs the plant inputs' names), then steps both over [t_k, t_k+1]. The
controllers have no direct feedthrough, so a plant-first Gauss-Seidel master gives the same
result (docs/closed_loop.md).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..inputs.signals import Grid


@dataclass
class _Instance:
    fmu: object
    inputs: dict[str, int]     # name -> value reference
    outputs: dict[str, int]


def _instantiate(unzipped: Path, start_values: dict[str, float], grid: Grid, logger, instances) -> _Instance:
    """The FMU instantiated (appended to `instances`, for freeing), given its start values and
    initialised."""
    from fmpy import read_model_description
    from fmpy.simulation import apply_start_values, instantiate_fmu
    description = read_model_description(str(unzipped))
    fmu = instantiate_fmu(str(unzipped), description, "CoSimulation", debug_logging=True, logger=logger)
    instances.append(fmu)
    fmu.setupExperiment(startTime=grid.start, stopTime=grid.stop)
    unknown = apply_start_values(fmu, description, dict(start_values))
    if unknown:
        raise ValueError(f"{unzipped.name}: no variables {', '.join(sorted(unknown))}")
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    by = lambda causality: {v.name: v.valueReference for v in description.modelVariables
                            if v.causality == causality and v.type == "Real"}
    return _Instance(fmu, by("input"), by("output"))


def _wiring(source: _Instance, sink: _Instance, what: str) -> list[tuple[int, int]]:
    """(source output vr, sink input vr) for every sink input, matched by name."""
    missing = [name for name in sink.inputs if name not in source.outputs]
    if missing:
        raise ValueError(f"{what}: no output for input {', '.join(missing)}")
    return [(source.outputs[name], vr) for name, vr in sink.inputs.items()]


class _Reals:
    """fmi2GetReal or fmi2SetReal of fixed value references on ctypes arrays allocated once
    (fmpy's getReal and setReal build new ones at every call)."""

    def __init__(self, instance: _Instance, references: list[int]):
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference
        self.fmu, self.count = instance.fmu, len(references)
        self.references = (fmi2ValueReference * self.count)(*references)
        self.values = (fmi2Real * self.count)()
        self.view = np.frombuffer(self.values, dtype=np.float64) if self.count else np.zeros(0)

    def get(self) -> np.ndarray:
        """The values (a view of the array the next get overwrites)."""
        if self.count:
            self.fmu.fmi2GetReal(self.fmu.component, self.references, self.count, self.values)
        return self.view

    def set(self, values) -> None:
        if self.count:
            self.view[:] = values
            self.fmu.fmi2SetReal(self.fmu.component, self.references, self.count, self.values)


def _transfer(source: _Reals, sink: _Reals) -> None:
    sink.set(source.get())


def run_loop(plant_dir: Path, plant_values: dict[str, float], controller_dir: Path,
             controller_values: dict[str, float], grid: Grid, names: list[str], logger) -> np.ndarray:
    """The run as a structured array: time and `names` (outputs of either FMU) at every
    communication point."""
    instances = []
    try:
        plant = _instantiate(plant_dir, plant_values, grid, logger, instances)
        controller = _instantiate(controller_dir, controller_values, grid, logger, instances)
        to_controller = _wiring(plant, controller, "the plant")
        to_plant = _wiring(controller, plant, "the controller")
        unknown = [n for n in names if n not in plant.outputs and n not in controller.outputs]
        if unknown:
            raise ValueError(f"neither FMU has an output {', '.join(unknown)}")
        # one getReal per FMU and step: the plant's recorded outputs, then the controller's
        from_plant = [plant.outputs[n] for n in names if n in plant.outputs]
        from_controller = [controller.outputs[n] for n in names if n not in plant.outputs]
        order = [n for n in names if n in plant.outputs] + [n for n in names if n not in plant.outputs]
        values = np.empty((grid.count + 1, len(names)))
        record_plant, record_controller = _Reals(plant, from_plant), _Reals(controller, from_controller)
        plant_out, controller_in = (_Reals(plant, [vr for vr, _ in to_controller]),
                                    _Reals(controller, [vr for _, vr in to_controller]))
        controller_out, plant_in = (_Reals(controller, [vr for vr, _ in to_plant]),
                                    _Reals(plant, [vr for _, vr in to_plant]))
        split = len(from_plant)
        step_plant, step_controller = plant.fmu.fmi2DoStep, controller.fmu.fmi2DoStep
        from fmpy.fmi2 import fmi2True
        for k in range(grid.count + 1):
            t = grid.time(k)
            row = values[k]
            row[:split] = record_plant.get()
            row[split:] = record_controller.get()
            if k == grid.count:
                break
            # Jacobi: both read the other's outputs at t_k before either steps
            _transfer(plant_out, controller_in)
            _transfer(controller_out, plant_in)
            step_plant(plant.fmu.component, t, grid.step, fmi2True)
            step_controller(controller.fmu.component, t, grid.step, fmi2True)
        table = np.empty(grid.count + 1, dtype=[("time", float)] + [(n, float) for n in names])
        table["time"] = grid.times()
        for j, name in enumerate(order):
            table[name] = values[:, j]
        return table
    finally:
        for fmu in instances:
            _free(fmu)


def _free(fmu) -> None:
    try:
        fmu.terminate()
    except Exception:  # after a failed step terminate may fail too; the step's error is the news
        pass
    fmu.freeInstance()
