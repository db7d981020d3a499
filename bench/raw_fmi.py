"""Driving FMUs through fmpy's raw FMI calls, for the benchmarks.

Several FMUs are stepped in lockstep so that the load of a shared machine falls on all of
them alike; only the fmi2DoStep call itself (the ctypes function, without fmpy's Python
wrapper) is timed.
"""
from __future__ import annotations

import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


class RawInstance:
    """One initialised instance; every input receives the same signal value."""

    def __init__(self, fmu: Path, integers: dict[str, int] | None = None):
        description = read_model_description(str(fmu))
        refs = {v.name: v.valueReference for v in description.modelVariables}
        self.inputs = [refs[v.name] for v in description.modelVariables if v.causality == "input"]
        self.outputs = [refs[v.name] for v in description.modelVariables if v.causality == "output"]
        self.slave = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(fmu)),
                               modelIdentifier=description.coSimulation.modelIdentifier,
                               instanceName="bench")
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        integers = integers or {}
        self.slave.setInteger([refs[name] for name in integers], list(integers.values()))
        self.slave.exitInitializationMode()
        self._do_step = self.slave.fmi2DoStep

    def step(self, t: float, h: float, value: float) -> float:
        """Seconds spent in fmi2DoStep for one communication step at t."""
        self.slave.setReal(self.inputs, [value] * len(self.inputs))
        start = time.perf_counter()
        status = self._do_step(self.slave.component, t, h, 1)
        cost = time.perf_counter() - start
        if status != 0:
            raise RuntimeError(f"doStep at t = {t} returned status {status}")
        self.slave.getReal(self.outputs)
        return cost

    def close(self):
        self.slave.terminate()
        self.slave.fmi2FreeInstance(self.slave.component)


def lockstep_step_costs(fmus: list[Path], signal, steps: int, h: float,
                        integers: dict[str, int] | None = None) -> list[list[float]]:
    """Per-step fmi2DoStep costs (s) of each FMU, all stepped together on signal(t);
    `integers` are Integer parameters set in every FMU before initialisation."""
    instances = [RawInstance(fmu, integers) for fmu in fmus]
    costs = [[] for _ in fmus]
    for k in range(steps):
        t = k * h
        value = signal(t)
        for instance, samples in zip(instances, costs):
            samples.append(instance.step(t, h, value))
    for instance in instances:
        instance.close()
    return costs
