"""The harness's open-loop master for an FMI 2.0 co-simulation FMU: what fmpy's
`simulate_fmu` does for such a case, call for call, without its per-step overhead.

fmpy 0.3.32 (`simulation.simulateCS`) spends about 40-70 us a communication step around the
FMU's own work: it interpolates the input table, looks for input events, builds fresh ctypes
arrays for every get and set and appends each sample as a tuple. This master makes the same
FMI calls with the same arguments, in the same order, on arrays it allocates once:

- instantiate (fmpy's `instantiate_fmu`, debug logging and the case's logger), then
  fmi2SetupExperiment(no tolerance, start, stop), the start values settable when instantiated,
  fmi2EnterInitializationMode, those settable in initialisation mode, the inputs at the start
  time, fmi2ExitInitializationMode, a sample at the start;
- at each communication point t_k = start + k step: the inputs as fmpy samples them after an
  event (`signals.sampled_inputs`, fmpy's own interpolation), fmi2DoStep(t_k, t_k+1 - t_k),
  a sample at t_k+1; a doStep that returns fmi2Discard ends the run at the FMU's last
  successful time if the FMU says it terminated, as in fmpy; fmi2Terminate at the end.

It applies when the inputs are continuous Reals and every recorded variable a Real (what
our scenarios use); otherwise `applies` says no and the runner keeps fmpy's simulate_fmu.
Both give the same samples bit for bit (tests/test_cs_master.py).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..inputs.signals import Grid, sampled_inputs


def _inputs(description, table) -> list:
    """The FMU's input variables that the table drives (fmpy sets only those)."""
    names = set(table.dtype.names[1:]) if table is not None else set()
    return [v for v in description.modelVariables if v.causality == "input" and v.name in names]


def _recorded(description, outputs) -> list:
    """The recorded variables in the model description's order, as fmpy's Recorder."""
    return [v for v in description.modelVariables if v.name != "time" and v.name in set(outputs)]


def applies(description, table, grid: Grid, outputs) -> bool:
    """Whether this master runs the case exactly as fmpy would: FMI 2.0 co-simulation, inputs
    continuous scalar Reals whose events (repeated times) lie on communication points (fmpy
    then never shortens a step), recorded variables scalar Reals."""
    if description.fmiVersion != "2.0" or description.coSimulation is None:
        return False
    inputs, recorded = _inputs(description, table), _recorded(description, outputs)
    if not all(v.type == "Real" and v.variability == "continuous" and not v.shape for v in inputs):
        return False
    if not all(v.type == "Real" and not v.shape for v in recorded):
        return False
    if inputs:
        from fmpy.simulation import Input
        events = [t for t in Input.findEvents(table, description) if math.isfinite(t)]
        if any(grid.index(t) is None or not math.isclose(t, grid.time(grid.index(t))) for t in events):
            return False
    return True


def run_cs(unzipped: Path, description, grid: Grid, table, start_values: dict, outputs, logger) -> np.ndarray:
    """The case's samples as fmpy's simulate_fmu returns them: time, then the recorded
    variables in the model description's order. `description` is fmpy's (read with
    validation, as simulate_fmu reads it)."""
    from fmpy.fmi2 import (fmi2Discard, fmi2LastSuccessfulTime, fmi2Real, fmi2Terminated,
                           fmi2True, fmi2ValueReference)
    from fmpy.simulation import (FMICallException, Input, apply_start_values, instantiate_fmu,
                                 settable_in_initialization_mode, settable_in_instantiated)
    inputs, recorded = _inputs(description, table), _recorded(description, outputs)
    n_in, n_out = len(inputs), len(recorded)
    experiment = description.defaultExperiment
    tolerance = (float(experiment.tolerance) if experiment is not None and experiment.tolerance is not None
                 else None)
    if n_in:
        t = np.asarray(table["time"], dtype=float)
        values = np.stack([np.asarray(table[v.name], dtype=float) for v in inputs])
        first = Input.interpolate(grid.start, t, values)[0]  # fmpy's input.apply(start)
        per_step = sampled_inputs(table[["time"] + [v.name for v in inputs]], grid)
    # the same arguments as simulate_fmu's call (visible False, no call logger, no library
    # path, no early return, no event mode, no intermediate update, validate)
    fmu = instantiate_fmu(str(unzipped), description, "CoSimulation", False, True, logger, None, None,
                          False, False, None, True)
    component = fmu.component
    in_vr = (fmi2ValueReference * n_in)(*[v.valueReference for v in inputs])
    in_values = (fmi2Real * n_in)()
    out_vr = (fmi2ValueReference * n_out)(*[v.valueReference for v in recorded])
    out_values = (fmi2Real * n_out)()
    in_view = np.frombuffer(in_values, dtype=np.float64) if n_in else None
    out_view = np.frombuffer(out_values, dtype=np.float64) if n_out else np.zeros(0)
    set_real, get_real, do_step = fmu.fmi2SetReal, fmu.fmi2GetReal, fmu.fmi2DoStep

    def apply(row) -> None:
        in_view[:] = row
        set_real(component, in_vr, n_in, in_values)

    fmu.setupExperiment(tolerance=tolerance, startTime=grid.start, stopTime=grid.stop)
    remaining = apply_start_values(fmu, description, dict(start_values), settable=settable_in_instantiated)
    fmu.enterInitializationMode()
    remaining = apply_start_values(fmu, description, remaining, settable=settable_in_initialization_mode)
    if n_in:
        apply(first)
    fmu.exitInitializationMode()
    if remaining:
        raise Exception("The start values for the following variables could not be set: "
                        + ", ".join(remaining.keys()))

    samples = np.empty((grid.count + 1, n_out))
    times = np.empty(grid.count + 1)
    count = 0  # samples taken

    def sample(time: float) -> None:
        nonlocal samples, times, count
        if count == len(times):  # a step fmpy repeats (a discarded one) samples again
            samples, times = np.concatenate([samples, samples]), np.concatenate([times, times])
        if n_out:
            get_real(component, out_vr, n_out, out_values)
        samples[count] = out_view
        times[count] = time
        count += 1

    sample(grid.start)
    time, steps, stop = grid.start, 0, grid.stop
    while not (time > stop or math.isclose(time, stop)):
        following = grid.start + (steps + 1) * grid.step  # fmpy's next regular point
        if following > stop and not math.isclose(following, stop):
            following = stop if description.coSimulation.canHandleVariableCommunicationStepSize else None
            if following is None:
                break
        if n_in:
            apply(per_step[steps])
        try:
            do_step(component, time, following - time, fmi2True)
            time = following
        except FMICallException as exception:
            if exception.status != fmi2Discard:
                raise
            if fmu.getBooleanStatus(fmi2Terminated):
                time = fmu.getRealStatus(fmi2LastSuccessfulTime)
                sample(time)
                break
        sample(time)
        if math.isclose(time, grid.start + (steps + 1) * grid.step):
            steps += 1
    fmu.terminate()
    fmu.freeInstance()
    result = np.empty(count, dtype=[("time", np.float64)] + [(v.name, np.float64) for v in recorded])
    result["time"] = times[:count]
    for j, v in enumerate(recorded):
        result[v.name] = samples[:count, j]
    return result
