"""A small FMI 2.0 co-simulation driver over fmpy's raw calls, for tests.

It captures the FMU's log messages and maps names to value references from the FMU's own
modelDescription, so tests address variables as a user's tool would.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from flexlink.fmilog import callbacks_for, point_proxy_at

STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]

# One extraction per FMU file and process: loading a second copy of the same pythonfmu
# binary from another folder crashes the process (its embedded-Python state is per copy).
_EXTRACTED: dict[str, str] = {}


# fmpy's logger proxy keeps only the most recently installed Python logger, so one logger
# serves every session and routes messages by instance name.
_SESSIONS: dict[str, "FmuSession"] = {}


def _route_log(component, instance, status, category, message):
    session = _SESSIONS.get(instance.decode("utf-8", "replace"))
    if session is not None:
        session.log.append((STATUS[status], message.decode("utf-8", "replace")))


CALLBACKS, _LOGGER = callbacks_for(_route_log)


def extracted(fmu: Path) -> str:
    key = str(Path(fmu).resolve())
    if key not in _EXTRACTED:
        _EXTRACTED[key] = extract(key)
    return _EXTRACTED[key]


class FmuSession:
    """One instance of a co-simulation FMU; `log` holds (status, message) pairs."""

    def __init__(self, fmu: Path, instance_name: str = "instance", unzip_dir: str | None = None):
        self.description = read_model_description(str(fmu))
        self._unzip_dir = unzip_dir or extracted(fmu)
        self.refs = {v.name: v.valueReference for v in self.description.modelVariables}
        self.log: list[tuple[str, str]] = []
        instance_name = f"{instance_name}#{len(_SESSIONS)}"
        _SESSIONS[instance_name] = self
        self.slave = FMU2Slave(guid=self.description.guid, unzipDirectory=self._unzip_dir,
                               modelIdentifier=self.description.coSimulation.modelIdentifier,
                               instanceName=instance_name)
        point_proxy_at(_LOGGER)  # other code in this process (a sweep) may have pointed it elsewhere
        self.slave.instantiate(callbacks=CALLBACKS, loggingOn=True)
        self.time = 0.0

    def initialize(self, parameters: dict[str, float] | None = None, start_time: float = 0.0):
        self.slave.setupExperiment(startTime=start_time)
        self.slave.enterInitializationMode()
        for name, value in (parameters or {}).items():
            self.set(name, value)
        self.slave.exitInitializationMode()
        self.time = start_time

    def set(self, name: str, value: float):
        self.slave.setReal([self.refs[name]], [float(value)])

    def get(self, *names: str) -> np.ndarray:
        return np.array(self.slave.getReal([self.refs[n] for n in names]))

    def step(self, h: float, inputs: dict[str, float] | None = None):
        for name, value in (inputs or {}).items():
            self.set(name, value)
        self.slave.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def step_status(self, h: float, current_time: float | None = None) -> str:
        """doStep, returning the status name instead of raising."""
        try:
            self.slave.doStep(currentCommunicationPoint=self.time if current_time is None
                              else current_time, communicationStepSize=h)
        except FMICallException as error:
            return STATUS[error.status]
        self.time += h
        return "ok"

    def run(self, steps: np.ndarray, input_at, outputs: list[str]) -> np.ndarray:
        """Step through `steps` (sizes), setting inputs from input_at(t) -> dict at each
        communication point; returns outputs at every point, initial point included."""
        rows = [self.get(*outputs)]
        for h in steps:
            self.step(h, input_at(self.time))
            rows.append(self.get(*outputs))
        return np.array(rows)

    def errors(self) -> list[str]:
        return [message for status, message in self.log if status in ("error", "fatal", "discard")]

    def close(self):
        try:
            self.slave.terminate()
        except FMICallException:
            pass
        self.slave.fmi2FreeInstance(self.slave.component)
