"""What a worker does for a closed-loop sweep: run a batch of samples, each on one of the
spec's systems (a plant FMU and a controller FMU stepped together), and return their rows.

The master is the harness's (flexlink.harness.loop_master), made lean for many runs: the
two FMUs of a system are instantiated once per batch and reset between its runs, and each
communication step is six raw FMI calls through fmpy's ctypes functions (read the plant's
measurements, hand them to the controller, read the controller's outputs, hand the control
to the plant, step both). Jacobi: both FMUs step from the values of the same instant, which
the controllers' lack of direct feedthrough makes equal to a plant-first Gauss-Seidel.

Run numbers: system s runs sample i as run s * samples + i; its nominal run (every varied
parameter at the system's own value) is run -(s + 1).
"""
from __future__ import annotations

import ctypes
import hashlib
import math
from dataclasses import dataclass

import numpy as np

from .batch import STATUS_NAMES, RunFailed, discard, start_run, sweep_callbacks, unpacked
from .rows import Rows

METRIC_FIELDS = ("overshoot", "settling_time", "steady_state_error", "peak_deflection", "peak_effort",
                 "rms_effort", "iae")
SIGNALS = ("theta", "alpha", "control", "reference")   # recorded per joint
SHOWN_METRICS = ("overshoot", "peak_deflection")   # shown on the page and the screen even without limits


def metric_columns_of(table, metrics=METRIC_FIELDS) -> list[str]:
    """A table's "<joint>.<metric>" columns of `metrics` (the varied parameters' columns,
    "plant.<name>" and "controller.<name>", hold dots too and are left out)."""
    return [c for c in table.columns if "." in c and c.rpartition(".")[2] in metrics
            and not c.startswith(("plant.", "controller."))]


@dataclass(frozen=True)
class PartPlan:
    """One FMU of a system, as a worker sets it up for a run."""

    fmu: int                                     # index into LoopPlan.fmu_bytes
    identifier: str
    guid: str
    tolerance: float | None
    fixed: tuple[tuple[int, float, bool], ...]   # (value reference, value, is Integer)


@dataclass(frozen=True)
class JointPlan:
    """How one joint's move is described, for its metrics: the controller parameters of its
    set-point (a sample may vary them) and their values in the system."""

    name: str                                    # the hub angle, e.g. "theta1"
    setpoint: tuple[tuple[str, float], ...]      # (controller parameter, value): initial, final, time


@dataclass(frozen=True)
class SystemPlan:
    name: str
    plant: PartPlan
    controller: PartPlan
    measurements: tuple[tuple[int, int], ...]    # (plant output vr, controller input vr)
    controls: tuple[tuple[int, int], ...]        # (controller output vr, plant input vr)
    recorded_plant: tuple[int, ...]              # plant vrs of theta, alpha per joint
    recorded_controller: tuple[int, ...]         # controller vrs of control, reference per joint
    columns: tuple[tuple[str, int, bool], ...]   # per sample column: (part, vr, is Integer)
    joints: tuple[JointPlan, ...]
    settling_band: float


@dataclass(frozen=True)
class LoopPlan:
    fmu_bytes: tuple[bytes, ...]
    systems: tuple[SystemPlan, ...]
    samples_per_system: int
    start: float
    step: float
    steps: int
    output_names: tuple[str, ...]                # the recorded signals (trajectories), per joint
    metric_names: tuple[str, ...]                # "<joint>.<metric>"
    parameter_names: tuple[str, ...]             # "<part>.<name>": the sample's columns
    trajectory_every: int
    kept_runs: frozenset = frozenset()
    reference: None = None                       # closed-loop metrics need no reference trajectory
    runner: None = None                          # no compiled fast path for closed loops

    @property
    def digest(self) -> str:
        digest = hashlib.sha256()
        for blob in self.fmu_bytes:
            digest.update(hashlib.sha256(blob).digest())
        return digest.hexdigest()

    def times(self) -> np.ndarray:
        return self.start + np.arange(self.steps + 1) * self.step

    def system_of(self, run: int) -> int:
        return -run - 1 if run < 0 else run // self.samples_per_system


class _Part:
    """One FMU instance with ctypes buffers for its exchanged values."""

    def __init__(self, plan: LoopPlan, part: PartPlan, name: str):
        from fmpy.fmi2 import FMU2Slave
        from ..fmilog import point_proxy_at
        self.part = part
        blob = plan.fmu_bytes[part.fmu]
        folder = unpacked(_Blob(blob))
        self.slave = FMU2Slave(guid=part.guid, unzipDirectory=str(folder), modelIdentifier=part.identifier,
                               instanceName=name)
        callbacks, logger = sweep_callbacks()
        point_proxy_at(logger)
        self.slave.instantiate(callbacks=callbacks, loggingOn=False)
        self.fresh = True

    def start(self, plan: LoopPlan, sample: list[tuple[int, float, bool]]) -> None:
        start_run(self.slave, not self.fresh, self.part.tolerance, plan.start, list(self.part.fixed) + sample)
        self.fresh = False

    def close(self) -> None:
        self.slave.fmi2FreeInstance(self.slave.component)


@dataclass(frozen=True)
class _Blob:
    """What batch.unpacked needs of a plan: the FMU's bytes and their digest."""

    fmu_bytes: bytes

    @property
    def digest(self) -> str:
        return hashlib.sha256(self.fmu_bytes).hexdigest()


def _array(kind, values):
    return (kind * len(values))(*values)


class SystemInstance:
    """A system's plant and controller, reused across the runs of a batch."""

    def __init__(self, plan: LoopPlan, system: SystemPlan):
        self.plan, self.system = plan, system
        self.plant = _Part(plan, system.plant, "plant")
        try:
            self.controller = _Part(plan, system.controller, "controller")
        except Exception:
            self.plant.close()
            raise
        measured = [vr for vr, _ in system.measurements]
        # the plant's outputs read once a step: the measurements, then the recorded angles
        self._plant_out = _array(ctypes.c_uint, measured + list(system.recorded_plant))
        self._plant_values = (ctypes.c_double * len(self._plant_out))()
        self._to_controller = _array(ctypes.c_uint, [vr for _, vr in system.measurements])
        self._controller_out = _array(ctypes.c_uint, [vr for vr, _ in system.controls]
                                      + list(system.recorded_controller))
        self._controller_values = (ctypes.c_double * len(self._controller_out))()
        self._to_plant = _array(ctypes.c_uint, [vr for _, vr in system.controls])
        self._plant_view = np.ctypeslib.as_array(self._plant_values)
        self._controller_view = np.ctypeslib.as_array(self._controller_values)

    def close(self) -> None:
        for part in (self.plant, self.controller):
            part.close()

    def simulate(self, values) -> np.ndarray:
        """The recorded signals at every communication point, shape (signals, steps + 1)."""
        from fmpy.fmi1 import FMICallException
        from ..fmilog import point_proxy_at
        point_proxy_at(sweep_callbacks()[1])
        self.k = -1
        try:
            return self._simulate(values)
        except FMICallException as error:
            status = STATUS_NAMES.get(error.status, str(error.status))
            time = self.plan.start + max(self.k, 0) * self.plan.step
            raise RunFailed(f"{error.function} returned {status} at t = {time:.6g} s", time) from None

    def _simulate(self, values) -> np.ndarray:
        plan, system = self.plan, self.system
        for part, instance in (("plant", self.plant), ("controller", self.controller)):
            instance.start(plan, [(vr, v, integer) for (p, vr, integer), v in zip(system.columns, values)
                                  if p == part])
        plant, controller = self.plant.slave, self.controller.slave
        p, c = plant.component, controller.component
        n_measured, n_controls = len(self._to_controller), len(self._to_plant)
        joints = len(system.joints)
        y = np.empty((4 * joints, plan.steps + 1))
        h = plan.step
        for k in range(plan.steps + 1):
            self.k = k
            plant.fmi2GetReal(p, self._plant_out, len(self._plant_out), self._plant_values)
            controller.fmi2GetReal(c, self._controller_out, len(self._controller_out), self._controller_values)
            y[:2 * joints, k] = self._plant_view[n_measured:]
            y[2 * joints:, k] = self._controller_view[n_controls:]
            if k == plan.steps:
                break
            controller.fmi2SetReal(c, self._to_controller, n_measured, self._plant_values)
            plant.fmi2SetReal(p, self._to_plant, n_controls, self._controller_values)
            t = plan.start + k * h
            plant.fmi2DoStep(p, t, h, 1)
            controller.fmi2DoStep(c, t, h, 1)
        return y


def run_loop_batch(plan: LoopPlan, samples: list[tuple[int, tuple[float, ...]]]) -> Rows:
    """One row per sample, in the order given. Never raises for a run's own failure."""
    runs = [run for run, _ in samples]
    y = np.full((len(samples), len(plan.output_names), plan.steps + 1), math.nan)
    failures: dict[int, tuple[str, float]] = {}
    instances: dict[int, SystemInstance] = {}
    for i, (run, values) in enumerate(samples):
        s = plan.system_of(run)
        try:
            instances[s] = instances.get(s) or SystemInstance(plan, plan.systems[s])
            y[i] = instances[s].simulate(values)
        except RunFailed as failure:
            failures[i] = (str(failure), failure.time)
        except Exception as error:
            failures[i] = (f"{type(error).__name__}: {error}", plan.start)
        if i in failures and s in instances:
            discard(instances.pop(s))
        elif not np.isfinite(y[i]).all():
            k = int(np.argwhere(~np.isfinite(y[i]))[0][1])
            failures[i] = (f"a non-finite signal at t = {plan.times()[k]:.6g} s", float(plan.times()[k]))
    for instance in instances.values():
        instance.close()
    return loop_rows(plan, runs, [values for _, values in samples], y, failures)


def loop_rows(plan: LoopPlan, runs, values, y: np.ndarray, failures) -> Rows:
    """Rows with every joint's closed-loop metrics (NaN in a failed run)."""
    times = plan.times()
    metrics = np.full((len(runs), len(plan.metric_names)), math.nan)
    for i, run in enumerate(runs):
        if i not in failures:
            metrics[i] = run_metrics(plan, plan.systems[plan.system_of(run)], values[i], times, y[i])
    points = len(range(0, plan.steps + 1, plan.trajectory_every))
    trajectories = {run: (y[i, :, ::plan.trajectory_every].T.copy() if i not in failures
                          else np.full((points, len(plan.output_names)), math.nan))
                    for i, run in enumerate(runs) if run in plan.kept_runs}
    stop = float(times[-1])
    return Rows(np.asarray(runs, dtype=np.int64), ["failed" if i in failures else "ok" for i in range(len(runs))],
                [failures[i][0] if i in failures else "" for i in range(len(runs))],
                np.array([failures[i][1] if i in failures else stop for i in range(len(runs))]),
                metrics, trajectories)


def run_metrics(plan: LoopPlan, system: SystemPlan, values, times, y) -> list[float]:
    """The closed-loop metrics of every joint (flexlink.closed_loop, the harness's
    too), for a run's recorded signals y (signals x points)."""
    from ..closed_loop import joint_metrics
    varied = dict(zip(plan.parameter_names, values))
    joints = len(system.joints)
    row = []
    for j, joint in enumerate(system.joints):
        initial, final, start = (varied.get(f"controller.{name}", value) for name, value in joint.setpoint)
        m = joint_metrics(joint.name, times, y[j], y[joints + j], y[2 * joints + j], y[3 * joints + j],
                          initial, final, start, system.settling_band)
        row += [getattr(m, name) for name in METRIC_FIELDS]
    return row
