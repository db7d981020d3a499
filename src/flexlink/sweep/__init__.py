"""Parameter sweeps: many runs of one FMU with varied parameters, on Dask distributed.

    from flexlink import sweep
    table = sweep.run("examples/sweeps/amm_payload.toml")          # a pandas DataFrame
    table = sweep.run(spec, out="results/sweep", scheduler="tcp://host:8786")

`flexlink sweep SPEC.toml --out DIR` is the same from the command line.
"""
from __future__ import annotations

import math
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .batch import RunPlan, RunResult, metric_columns
from .cluster import Cluster, Progress, check_options, default_batch_size, run_in_process, run_on_dask
from .spec import SweepSpec, build_fmu, load_spec

NOMINAL = -1  # run number of the run with every parameter at its nominal value


@dataclass
class SweepResult:
    spec: SweepSpec
    table: object                 # pandas DataFrame, one row per run: parameters, status, error, metrics
    nominal: RunResult
    times: np.ndarray             # decimated communication points of the trajectories
    trajectories: np.ndarray      # runs x points x outputs (NaN for failed runs)
    wall_time: float
    workers: int                  # 0: run in this process without Dask


def plan_of(spec: SweepSpec) -> RunPlan:
    variables, grid = spec.fmu.variables, spec.grid
    steps = grid.count
    changes = sorted({0, *(k for s in spec.inputs for k in s.edges if k < steps)})
    every = max(1, math.ceil(steps / (spec.trajectory_points - 1)))
    return RunPlan(
        fmu_bytes=spec.fmu.path.read_bytes(), identifier=spec.fmu.identifier, guid=spec.fmu.guid,
        tolerance=spec.fmu.tolerance, start=grid.start, step=grid.step, steps=steps,
        input_refs=tuple(variables[s.name].value_reference for s in spec.inputs),
        input_changes=tuple((k, tuple(s.value_at_index(k) for s in spec.inputs)) for k in changes),
        fixed=tuple((variables[n].value_reference, v, variables[n].type == "Integer")
                    for n, v in spec.start_values.items()),
        parameter_refs=tuple(variables[p.name].value_reference for p in spec.parameters),
        parameter_integer=tuple(variables[p.name].type == "Integer" for p in spec.parameters),
        output_names=tuple(o.name for o in spec.outputs),
        output_refs=tuple(variables[o.name].value_reference for o in spec.outputs),
        settling_bands=tuple(o.settling_band for o in spec.outputs),
        reference=spec.reference, trajectory_every=every)


def nominal_values(spec: SweepSpec) -> tuple[float, ...]:
    return tuple(spec.start_values.get(p.name, spec.fmu.variables[p.name].start) for p in spec.parameters)


@contextmanager
def fmu_built(spec: SweepSpec):
    """The spec with the FMU it names by model built, into a temporary folder that goes at
    the end of the block (a spec that names a file, as it is)."""
    if spec.fmu.path is not None:
        yield spec
        return
    with tempfile.TemporaryDirectory(prefix="flexlink_sweep_") as folder:
        yield build_fmu(spec, Path(folder))


def execute(spec: SweepSpec, scheduler: str | None = None, workers: int | None = None,
            batch_size: int | None = None, in_process: bool = False, progress=None) -> SweepResult:
    """Run every sample and the nominal run. `in_process`: no Dask (the reference the Dask
    runs are checked against, and the benchmark's bare loop). An FMU the spec names by model
    is built first, into a temporary folder that goes when the runs are done."""
    import pandas
    if spec.fmu.path is None:
        with fmu_built(spec) as built:
            return execute(built, scheduler, workers, batch_size, in_process, progress)
    plan = plan_of(spec)
    values = spec.samples
    samples = [(run, tuple(row)) for run, row in enumerate(values.tolist())]
    samples.append((NOMINAL, nominal_values(spec)))
    started = time.perf_counter()
    if in_process:
        size = batch_size or default_batch_size(len(samples), 1)
        results, used = run_in_process(plan, samples, size, progress), 0
    else:
        with Cluster(scheduler, workers) as cluster:
            used = cluster.workers
            size = batch_size or default_batch_size(len(samples), used)
            results = run_on_dask(cluster.client, plan, samples, size, progress)
    wall = time.perf_counter() - started
    nominal = results.pop()
    table = pandas.DataFrame(values, columns=[p.name for p in spec.parameters])
    table.insert(0, "run", np.arange(len(results)))
    table["status"] = [r.status for r in results]
    table["error"] = [r.error for r in results]
    table["stopped_at"] = [r.stopped_at for r in results]
    for column in metric_columns(plan):
        table[column] = [r.metrics[column] for r in results]
    times = plan.times()[::plan.trajectory_every]
    trajectories = np.stack([r.trajectory for r in results])
    return SweepResult(spec, table, nominal, times, trajectories, wall, used)


def sweep_to(spec: SweepSpec, out: str | Path | None = None, scheduler: str | None = None,
             workers: int | None = None, batch_size: int | None = None, progress: bool = False) -> SweepResult:
    """Run a loaded spec and, with `out` (checked before anything runs), write the results
    folder there. The CLI and `run` both come through here."""
    from .output import check_out_folder, write_results
    check_options(scheduler, workers)
    if out is not None:
        check_out_folder(Path(out), spec)
    with fmu_built(spec) as built:  # before the progress line starts its clock
        bar = Progress(built.runs + 1) if progress else None  # and the nominal run
        result = execute(built, scheduler, workers, batch_size, progress=bar)
    if out is not None:
        write_results(result, Path(out))
    return result


def run(spec, out: str | Path | None = None, scheduler: str | None = None, workers: int | None = None,
        batch_size: int | None = None, progress: bool = False):
    """Run a sweep (a SweepSpec or the path of its TOML file); returns the table of runs as a
    pandas DataFrame and, with `out`, writes the full results folder there."""
    spec = spec if isinstance(spec, SweepSpec) else load_spec(Path(spec))
    return sweep_to(spec, out, scheduler, workers, batch_size, progress).table

