"""Parameter sweeps: many runs of one FMU with varied parameters, on Dask distributed.

    from flexlink import sweep
    table = sweep.run("examples/sweeps/amm_payload.toml")          # a pandas DataFrame
    table = sweep.run(spec, out="results/sweep", scheduler="tcp://host:8786")

`flexlink sweep SPEC.toml --out DIR` is the same from the command line.
"""
from __future__ import annotations

import math
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import fast, stream
from .batch import RunPlan
from .cluster import Progress, StartingCluster, check_options, run_samples
from .rows import joined, kept_runs, metric_columns
from .spec import SweepSpec, build_fmu, load_spec

NOMINAL = -1  # run number of the run with every parameter at its nominal value
PATHS = ("auto", "fast", "general")  # auto: the fast path for our native FMUs


@dataclass
class RunResult:
    status: str
    error: str
    metrics: dict[str, float]   # "<output>.<metric>" -> value (NaN for a failed run)
    trajectory: np.ndarray      # decimated outputs, shape (points, outputs); NaN where not reached


@dataclass
class SweepResult:
    spec: SweepSpec
    table: object                 # pandas DataFrame, one row per run: parameters, status, error, metrics
    nominal: RunResult
    times: np.ndarray             # decimated communication points of the trajectories
    trajectories: np.ndarray      # kept runs x points x outputs (NaN for failed runs)
    trajectory_runs: np.ndarray   # the run numbers of those (rows.kept_runs)
    wall_time: float
    workers: int                  # 0: run in this process without Dask


def uses_fast_path(spec: SweepSpec, path: str = "auto") -> bool:
    """The fast path runs native FMUs of ours (their binary needs nothing but the C library);
    pythonfmu FMUs and foreign ones take the general path."""
    if path not in PATHS:
        raise ValueError(f"path {path!r} must be one of {', '.join(PATHS)}")
    if path == "auto":
        from ..build.native import native_identifier
        return spec.fmu.model is not None and spec.fmu.identifier == native_identifier(spec.fmu.model)
    return path == "fast"


def plan_of(spec: SweepSpec, path: str = "auto") -> RunPlan:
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
        reference=spec.reference, trajectory_every=every,
        kept_runs=kept_runs(spec.runs) | {NOMINAL},
        runner=fast.runner_binary() if uses_fast_path(spec, path) else None)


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
            batch_size: int | None = None, in_process: bool = False, progress=None,
            path: str = "auto", out: Path | None = None, resume: bool = False, cluster=None) -> SweepResult:
    """Run every sample and the nominal run. `in_process`: no Dask (the reference the Dask
    runs are checked against, and the benchmark's bare loop). An FMU the spec names by model
    is built first, into a temporary folder that goes when the runs are done. `path`: "fast"
    or "general" forces one (the rows are the same; the tests compare them). With `out`,
    every finished batch goes to out/samples.parts/ at once (flexlink.sweep.stream), and
    `resume` keeps the rows a stopped run of the same sweep left there. `cluster`: a
    StartingCluster to run on (left open) instead of one of `scheduler` and `workers`."""
    import pandas
    if spec.fmu.path is None:
        with fmu_built(spec) as built:
            return execute(built, scheduler, workers, batch_size, in_process, progress, path, out, resume, cluster)
    plan = plan_of(spec, path)
    values = spec.samples
    samples = [(NOMINAL, nominal_values(spec))] + [(run, tuple(row)) for run, row in enumerate(values.tolist())]
    parts, wall, used = run_samples(plan, samples, values, scheduler, workers, batch_size, in_process,
                                    progress, out, resume, cluster)
    rows = joined(parts)
    del parts, samples  # the joined rows hold everything now
    columns = metric_columns(plan)
    nominal = RunResult(rows.status[0], rows.error[0], dict(zip(columns, rows.metrics[0].tolist())),
                        rows.trajectories[NOMINAL])
    table = pandas.DataFrame(values, columns=[p.name for p in spec.parameters])
    table.insert(0, "run", rows.run[1:])
    table["status"] = rows.status[1:]
    table["error"] = rows.error[1:]
    table["stopped_at"] = rows.stopped_at[1:]
    table = pandas.concat([table, pandas.DataFrame(rows.metrics[1:], columns=columns)], axis=1)
    times = plan.times()[::plan.trajectory_every]
    kept = np.array(sorted(plan.kept_runs - {NOMINAL}), dtype=np.int64)
    shape = (len(times), len(plan.output_names))
    trajectories = np.stack([rows.trajectories[run] for run in kept]) if len(kept) else np.empty((0, *shape))
    return SweepResult(spec, table, nominal, times, trajectories, kept, wall, used)


def sweep_to(spec: SweepSpec, out: str | Path | None = None, scheduler: str | None = None,
             workers: int | None = None, batch_size: int | None = None, progress: bool = False,
             resume: bool = False) -> SweepResult:
    """Run a loaded spec and, with `out` (checked before anything runs), write the results
    folder there; `resume` continues a sweep stopped before it wrote them. The CLI and `run`
    both come through here."""
    from .output import check_out_folder, write_results
    from .loop_spec import LoopSweepSpec
    if isinstance(spec, LoopSweepSpec):
        from .loop_study import sweep_loop_to
        return sweep_loop_to(spec, out, scheduler, workers, batch_size, progress, resume)
    check_options(scheduler, workers)
    if out is not None:
        check_out_folder(Path(out), spec)
    # the cluster starts while the FMU is built, and draws the report's figures at the end
    with StartingCluster(scheduler, workers, plots=out is not None) as cluster, fmu_built(spec) as built:
        bar = Progress(built.runs + 1) if progress else None  # and the nominal run
        result = execute(built, scheduler, workers, batch_size, progress=bar,
                         out=None if out is None else Path(out), resume=resume, cluster=cluster)
        if out is not None:
            write_results(result, Path(out), cluster.get().client)
            stream.remove_parts(Path(out))
    return result


def run(spec, out: str | Path | None = None, scheduler: str | None = None, workers: int | None = None,
        batch_size: int | None = None, progress: bool = False):
    """Run a sweep (a SweepSpec or the path of its TOML file); returns the table of runs as a
    pandas DataFrame and, with `out`, writes the full results folder there."""
    spec = spec if isinstance(spec, SweepSpec) else load_spec(Path(spec))
    return sweep_to(spec, out, scheduler, workers, batch_size, progress).table


def closing_text(result, out: Path | None = None) -> str:
    """The closing screen of an open- or closed-loop sweep."""
    from .loop_study import LoopSweepResult, loop_summary_text
    from .output import summary_text
    return loop_summary_text(result, out) if isinstance(result, LoopSweepResult) else summary_text(result, out)
