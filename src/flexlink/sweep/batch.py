"""What a worker does: run a batch of samples on one FMU instance, and return its rows.

A native FMU of ours takes the fast path (flexlink.sweep.fast: the batch stepped in C);
any other FMU the general path here. Both make the same FMI calls and give the same rows.

The FMU is unpacked once per worker process (cached by the hash of its bytes) and one
instance is reused across the runs of a batch through fmi2Reset, so loading and unzipping do
not dominate. The master loop is fmpy's lower-level FMU2Slave API: set the inputs where they
change, fmi2DoStep, read the outputs at every communication point. A run that fails (an error
status, a non-finite output) becomes a row with its error; the instance is then replaced, so
a failed run cannot leak into the next one.
"""
from __future__ import annotations

import ctypes
import hashlib
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..fmilog import point_proxy_at
from ..inputs.fmu_archive import extract_fmu
from .rows import Rows, batch_rows, concatenated

STATUS_NAMES = {1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
FMI2_WARNING = 1  # a status above it fails the call (fmpy's rule)
LOG_KEEP = 20  # FMU messages kept per failed run


@dataclass(frozen=True)
class RunPlan:
    """Everything a worker needs for any run of a sweep: small, picklable, and the same for
    every batch."""

    fmu_bytes: bytes
    identifier: str
    guid: str
    tolerance: float | None
    start: float
    step: float
    steps: int
    input_refs: tuple[int, ...]
    input_changes: tuple[tuple[int, tuple[float, ...]], ...]  # (step index, every input's value)
    fixed: tuple[tuple[int, float, bool], ...]                 # (value reference, value, is Integer)
    parameter_refs: tuple[int, ...]                            # columns of a sample, in order
    parameter_integer: tuple[bool, ...]                        # which columns are Integer variables
    output_names: tuple[str, ...]
    output_refs: tuple[int, ...]
    settling_bands: tuple[float, ...]
    reference: dict | None                                     # output -> (time, values)
    trajectory_every: int
    kept_runs: frozenset = frozenset()                         # runs whose trajectories are kept
    runner: bytes | None = None                                # the fast path's runner (fast.py)

    @property
    def digest(self) -> str:
        return hashlib.sha256(self.fmu_bytes).hexdigest()

    def times(self) -> np.ndarray:
        # the same expression as the harness's Grid.time: start + k * step
        return self.start + np.arange(self.steps + 1) * self.step


class RunFailed(Exception):
    def __init__(self, message: str, time: float):
        super().__init__(message)
        self.time = time


_UNPACKED: dict[str, Path] = {}  # per worker process: FMU digest -> unzip folder


def unpacked(plan: RunPlan) -> Path:
    digest = plan.digest
    if digest not in _UNPACKED:
        folder = Path(tempfile.mkdtemp(prefix=f"flexlink_sweep_{digest[:12]}_"))
        archive = folder / "model.fmu"
        archive.write_bytes(plan.fmu_bytes)
        _UNPACKED[digest] = extract_fmu(archive, folder / "unzipped")
    return _UNPACKED[digest]


_messages: list[str] = []  # the FMU's messages during the current run
_callbacks = None


def _collect(environment, instance, status, category, message) -> None:
    _messages.append(message.decode(errors="replace") if isinstance(message, bytes) else str(message))
    del _messages[:-LOG_KEEP]


def sweep_callbacks():
    """(callbacks, logger) of the sweep, made once per process (see flexlink.fmilog)."""
    global _callbacks
    if _callbacks is None:
        from ..fmilog import callbacks_for
        _callbacks = callbacks_for(_collect)
    return _callbacks


def start_run(slave, reset: bool, tolerance: float | None, start: float, settings) -> None:
    """A run's start on an instance: reset (after its first run), the experiment, every
    (value reference, value, is Integer) of `settings`, and initialisation."""
    if reset:
        slave.reset()
    slave.setupExperiment(tolerance=tolerance, startTime=start)
    reals = [(r, float(v)) for r, v, integer in settings if not integer]
    integers = [(r, int(v)) for r, v, integer in settings if integer]
    if reals:
        slave.setReal(*zip(*reals))
    if integers:
        slave.setInteger(*zip(*integers))
    slave.enterInitializationMode()
    slave.exitInitializationMode()


def _bound(library) -> tuple:
    """fmi2DoStep and fmi2GetReal of the FMU's library, called directly: the two calls of
    every step, where fmpy's wrapper (its call logger, its status check) was a third of a
    native FMU's run. The caller checks the status as fmpy does: above fmi2Warning fails.
    Indexing the library makes new function objects (attribute access would share fmpy's)."""
    do_step, get_real = library["fmi2DoStep"], library["fmi2GetReal"]
    do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    get_real.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t,
                         ctypes.POINTER(ctypes.c_double)]
    do_step.restype = get_real.restype = ctypes.c_int
    return do_step, get_real


def _failed(function: str, status: int):
    """The exception fmpy's wrapper raises for the same status."""
    from fmpy.fmi1 import FMICallException
    return FMICallException(function=function, status=status)


class Instance:
    """One FMU instance; `simulate` resets it for each run after the first."""

    def __init__(self, plan: RunPlan):
        from fmpy.fmi2 import FMU2Slave
        self.plan = plan
        self.slave = FMU2Slave(guid=plan.guid, unzipDirectory=str(unpacked(plan)),
                               modelIdentifier=plan.identifier, instanceName="sweep")
        callbacks, logger = sweep_callbacks()
        point_proxy_at(logger)
        self.slave.instantiate(callbacks=callbacks, loggingOn=False)
        self.fresh = True
        n_in, n_out = len(plan.input_refs), len(plan.output_refs)
        self._in_refs = (ctypes.c_uint * n_in)(*plan.input_refs)
        self._in_values = (ctypes.c_double * n_in)()
        self._out_refs = (ctypes.c_uint * n_out)(*plan.output_refs)
        self._out_values = (ctypes.c_double * n_out)()
        self._out_view = np.ctypeslib.as_array(self._out_values)
        self._do_step, self._get_real = _bound(self.slave.dll)

    def close(self) -> None:
        # the library stays loaded for the next instance: unloading a pythonfmu binary from
        # a process that keeps running Python is not safe
        self.slave.fmi2FreeInstance(self.slave.component)

    def simulate(self, values: np.ndarray) -> np.ndarray:
        """Outputs at every communication point, shape (steps + 1, outputs); RunFailed on an
        error status."""
        from fmpy.fmi1 import FMICallException
        point_proxy_at(sweep_callbacks()[1])
        _messages.clear()
        self.k = -1  # the step being taken; -1 during set-up
        try:
            return self._simulate(values)
        except FMICallException as error:
            status = STATUS_NAMES.get(error.status, str(error.status))
            time = self.plan.start + max(self.k, 0) * self.plan.step
            raise RunFailed(f"{error.function} returned {status} at t = {time:.6g} s"
                            f"{self._last_message()}", time) from None

    def _simulate(self, values: np.ndarray) -> np.ndarray:
        plan, slave = self.plan, self.slave
        start_run(slave, not self.fresh, plan.tolerance, plan.start,
                  list(plan.fixed) + list(zip(plan.parameter_refs, values, plan.parameter_integer)))
        self.fresh = False
        y = np.empty((plan.steps + 1, len(plan.output_refs)))
        changes = dict(plan.input_changes)
        component, h, do_step, get_real = slave.component, plan.step, self._do_step, self._get_real
        # every general-path run spends its time in this loop: its names are bound here and
        # the reads are inline (15 % of a run); k = -1 reads the initial outputs
        out_refs, out_count, out_values, out_view = self._out_refs, len(self._out_refs), self._out_values, self._out_view
        for k in range(-1, plan.steps):
            if k >= 0:
                self.k = k
                if k in changes:
                    self._in_values[:] = changes[k]
                    slave.fmi2SetReal(component, self._in_refs, len(self._in_refs), self._in_values)
                status = do_step(component, plan.start + k * h, h, 1)
                if status > FMI2_WARNING:
                    raise _failed("fmi2DoStep", status)
            status = get_real(component, out_refs, out_count, out_values)
            if status > FMI2_WARNING:
                raise _failed("fmi2GetReal", status)
            y[k + 1] = out_view
        return y

    def _last_message(self) -> str:
        return f": {_messages[-1].strip()}" if _messages else ""


MAX_CHUNK_BYTES = 64 * 2**20  # a chunk's outputs (runs x outputs x points), held at once


def chunk_runs(plan: RunPlan) -> int:
    """The runs of a chunk: as many as have outputs of at most MAX_CHUNK_BYTES."""
    return max(1, MAX_CHUNK_BYTES // (8 * len(plan.output_refs) * (plan.steps + 1)))


def run_batch(plan: RunPlan, samples: list[tuple[int, tuple[float, ...]]]) -> Rows:
    """One row per sample, in the order given, computed a chunk (chunk_runs) at a time, so
    that a batch of any size holds one chunk's outputs. Never raises for a run's own failure."""
    chunk = chunk_runs(plan)
    if len(samples) > chunk:
        return concatenated([run_batch(plan, samples[i:i + chunk]) for i in range(0, len(samples), chunk)])
    if plan.runner is not None:
        from .fast import runner_for
        runner = runner_for(plan, unpacked(plan))
        if runner is not None:
            return _fast_batch(plan, runner, samples)
    return _general_batch(plan, samples)


def _fast_batch(plan: RunPlan, runner, samples) -> Rows:
    y, outcomes = runner.run(np.array([values for _, values in samples], dtype=float).reshape(len(samples), -1))
    failures = {i: failure_message(plan, outcome) for i, outcome in enumerate(outcomes) if outcome.call}
    return batch_rows(plan, [run for run, _ in samples], y, failures)


def failure_message(plan, outcome) -> tuple[str, float]:
    """The general path's error text and time for a run the runner ended (Instance)."""
    from .fast import CALLS
    function = CALLS[outcome.call]
    if function == "fmi2Instantiate":
        return "Exception: Failed to instantiate model", plan.start
    status = STATUS_NAMES.get(outcome.status, str(outcome.status))
    time = plan.start + max(outcome.step, 0) * plan.step
    last = f": {outcome.message.decode(errors='replace').strip()}" if outcome.logged else ""
    return f"{function} returned {status} at t = {time:.6g} s{last}", time


def _general_batch(plan: RunPlan, samples) -> Rows:
    y = np.full((len(samples), len(plan.output_refs), plan.steps + 1), math.nan)
    failures = {}
    instance = None
    for i, (_, values) in enumerate(samples):
        try:
            instance = instance or Instance(plan)
            y[i] = instance.simulate(np.asarray(values, dtype=float)).T
        except RunFailed as failure:
            failures[i] = (str(failure), failure.time)
        except Exception as error:
            failures[i] = (f"{type(error).__name__}: {error}", plan.start)
        if i in failures and instance is not None:
            discard(instance)
            instance = None
    if instance is not None:
        instance.close()
    return batch_rows(plan, [run for run, _ in samples], y, failures)


def discard(instance: Instance) -> None:
    try:
        instance.close()
    except Exception:  # an instance in the error state may refuse to be freed; drop it
        pass
