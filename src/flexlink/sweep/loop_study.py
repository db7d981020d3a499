"""Running a closed-loop sweep: build the systems' FMUs, run every sample on every system (in
this process or on Dask, streamed to samples.parts/ like an open-loop sweep), and write the
results folder with its one-page answer (flexlink.sweep.loop_report)."""
from __future__ import annotations

import json
import math
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from . import stream
from .cluster import Progress, check_options, run_samples
from .loop_batch import (METRIC_FIELDS, SHOWN_METRICS, JointPlan, LoopPlan, PartPlan, SystemPlan,
                         metric_columns_of)
from .loop_spec import LoopSweepSpec
from .loop_system import LoopSystem
from .rows import joined, kept_runs


@dataclass
class LoopSweepResult:
    spec: LoopSweepSpec
    table: object                 # pandas DataFrame: run, system, parameters, status, error, metrics, passed
    nominal: object               # DataFrame: one row per system, every varied parameter at its own value
    times: np.ndarray
    trajectories: np.ndarray      # kept runs x points x signals
    trajectory_runs: np.ndarray
    nominal_trajectories: np.ndarray   # systems x points x signals
    signals: tuple[str, ...]
    wall_time: float
    workers: int


@contextmanager
def fmus_built(spec: LoopSweepSpec):
    """The spec with every system's plant and controller FMU file: an .ssp's own, or the
    native FMUs of dist/ when current, else built for this machine into a temporary folder."""
    if all(s.plant_fmu is not None for s in spec.systems):
        yield spec
        return
    from ..build import sweep_fmu
    with tempfile.TemporaryDirectory(prefix="flexlink_loop_sweep_") as folder:
        built: dict[tuple[str, str], Path] = {}

        def fmu(model: str, variant: str = "native") -> Path:
            if (model, variant) not in built:
                built[model, variant] = sweep_fmu(model, variant, Path(folder))
            return built[model, variant]
        systems = tuple(s if s.plant_fmu is not None else
                        replace(s, plant_fmu=fmu(s.plant, spec.plant_variant), controller_fmu=fmu(s.controller))
                        for s in spec.systems)
        yield replace(spec, systems=systems)


def _description(fmu: Path):
    from fmpy import read_model_description
    return read_model_description(str(fmu))


def _part_plan(index: int, fmu: Path, values: dict[str, float]) -> tuple[PartPlan, dict]:
    description = _description(fmu)
    variables = {v.name: v for v in description.modelVariables}
    fixed = tuple((variables[n].valueReference, float(v), variables[n].type == "Integer")
                  for n, v in values.items())
    experiment = description.defaultExperiment
    tolerance = float(experiment.tolerance) if experiment and experiment.tolerance else None
    return PartPlan(index, description.coSimulation.modelIdentifier, description.guid, tolerance, fixed), variables


def _system_plan(system: LoopSystem, indices: dict[Path, int], parameters) -> tuple[SystemPlan, tuple[str, ...]]:
    from ..closed_loop import law_of
    law = law_of(system.controller)
    plant, plant_vars = _part_plan(indices[system.plant_fmu], system.plant_fmu, system.plant_values)
    controller, controller_vars = _part_plan(indices[system.controller_fmu], system.controller_fmu,
                                             system.controller_values)
    inputs = lambda variables: [v for v in variables.values() if v.causality == "input"]
    measurements = tuple((plant_vars[v.name].valueReference, v.valueReference) for v in inputs(controller_vars))
    controls = tuple((controller_vars[v.name].valueReference, v.valueReference) for v in inputs(plant_vars))
    thetas = [j.measurement("theta") for j in law.joints]
    alphas = [j.measurement("alpha") for j in law.joints]
    signals = (*thetas, *alphas, *(j.control for j in law.joints), *(j.reference_output for j in law.joints))
    columns = []
    for p in parameters:
        part, _, name = p.name.partition(".")
        variable = (plant_vars if part == "plant" else controller_vars)[name]
        columns.append((part, variable.valueReference, variable.type == "Integer"))
    joints = tuple(JointPlan(j.measurement("theta"), tuple(
        (j.parameter(n), system.controller_values[j.parameter(n)])
        for n in ("setpoint_initial", "setpoint_final", "setpoint_time"))) for j in law.joints)
    plan = SystemPlan(system.name, plant, controller, measurements, controls,
                      tuple(plant_vars[n].valueReference for n in (*thetas, *alphas)),
                      tuple(controller_vars[n].valueReference for n in signals[2 * len(law.joints):]),
                      tuple(columns), joints, system.settling_band)
    return plan, signals


def plan_of(spec: LoopSweepSpec) -> LoopPlan:
    files = list(dict.fromkeys(f for s in spec.systems for f in (s.plant_fmu, s.controller_fmu)))
    indices = {f: i for i, f in enumerate(files)}
    planned = [_system_plan(s, indices, spec.parameters) for s in spec.systems]
    signals = planned[0][1]
    joints = planned[0][0].joints
    grid = spec.grid
    every = max(1, math.ceil(grid.count / (spec.trajectory_points - 1)))
    return LoopPlan(tuple(f.read_bytes() for f in files), tuple(p for p, _ in planned), len(spec.samples),
                    grid.start, grid.step, grid.count, signals,
                    tuple(f"{j.name}.{m}" for j in joints for m in METRIC_FIELDS),
                    tuple(p.name for p in spec.parameters), every,
                    kept_runs(spec.runs) | {-(s + 1) for s in range(len(spec.systems))})


def nominal_values(spec: LoopSweepSpec, system: LoopSystem) -> tuple[float, ...]:
    from .loop_system import part_interface
    values = []
    for p in spec.parameters:
        part, _, name = p.name.partition(".")
        own = system.plant_values if part == "plant" else system.controller_values
        values.append(float(own.get(name, part_interface(system, part)[name].start)))
    return tuple(values)


def all_samples(spec: LoopSweepSpec) -> list[tuple[int, tuple[float, ...]]]:
    n = len(spec.samples)
    rows = spec.samples.tolist()
    nominal = [(-(s + 1), nominal_values(spec, system)) for s, system in enumerate(spec.systems)]
    return nominal + [(s * n + i, tuple(row)) for s in range(len(spec.systems)) for i, row in enumerate(rows)]


def execute(spec: LoopSweepSpec, scheduler=None, workers=None, batch_size=None, in_process=False,
            progress=None, out: Path | None = None, resume: bool = False) -> LoopSweepResult:
    """Every sample on every system, and each system's nominal run (see flexlink.sweep.execute
    for the options; the spec's FMUs must be built: fmus_built)."""
    plan = plan_of(spec)
    samples = all_samples(spec)
    key_values = np.array([values for _, values in samples], dtype=float).reshape(len(samples), -1)
    parts, wall, used = run_samples(plan, samples, key_values, scheduler, workers, batch_size, in_process,
                                    progress, out, resume)
    return _result(spec, plan, joined(parts), wall, used)


def _result(spec, plan: LoopPlan, rows, wall: float, workers: int) -> LoopSweepResult:
    import pandas
    systems = len(spec.systems)
    names = [s.name for s in spec.systems]
    frame = pandas.DataFrame({"run": rows.run, "status": rows.status, "error": rows.error,
                              "stopped_at": rows.stopped_at})
    metrics = pandas.DataFrame(rows.metrics, columns=list(plan.metric_names))
    values = {run: v for run, v in all_samples(spec)}
    parameters = pandas.DataFrame([values[r] for r in rows.run.tolist()], columns=list(plan.parameter_names))
    frame.insert(1, "system", [names[plan.system_of(r)] for r in rows.run.tolist()])
    frame = pandas.concat([frame.iloc[:, :2], parameters, frame.iloc[:, 2:], metrics], axis=1)
    frame["passed"] = passes(frame, spec.limits)
    nominal = frame[frame["run"] < 0].sort_values("run", ascending=False).reset_index(drop=True)
    table = frame[frame["run"] >= 0].reset_index(drop=True)
    times = plan.times()[::plan.trajectory_every]
    kept = np.array(sorted(r for r in plan.kept_runs if r >= 0), dtype=np.int64)
    shape = (len(times), len(plan.output_names))
    trajectories = np.stack([rows.trajectories[r] for r in kept]) if len(kept) else np.empty((0, *shape))
    nominal_trajectories = np.stack([rows.trajectories[-(s + 1)] for s in range(systems)])
    return LoopSweepResult(spec, table, nominal, times, trajectories, kept, nominal_trajectories,
                           plan.output_names, wall, workers)


def limited_columns(table, limits: dict[str, float]) -> list[tuple[str, str, float]]:
    """(metric column, metric, limit) for every joint's bounded metric."""
    return [(c, c.rpartition(".")[2], limits[c.rpartition(".")[2]]) for c in metric_columns_of(table, limits)]


def passes(table, limits: dict[str, float]) -> np.ndarray:
    """A run passes when it finished and every joint keeps every limit (the steady-state
    error in magnitude; a run that never settles has an infinite settling time)."""
    ok = (table["status"] == "ok").to_numpy().copy()
    for column, metric, limit in limited_columns(table, limits):
        values = table[column].to_numpy(dtype=float)
        ok &= np.abs(values) <= limit if metric == "steady_state_error" else values <= limit
    return ok


def sweep_loop_to(spec: LoopSweepSpec, out=None, scheduler=None, workers=None, batch_size=None,
                  progress: bool = False, resume: bool = False) -> LoopSweepResult:
    from .output import check_creatable_out
    check_options(scheduler, workers)
    if out is not None:
        check_creatable_out(Path(out), [spec.path] + [s.source for s in spec.systems])
    with fmus_built(spec) as built:
        bar = Progress(built.runs + len(built.systems)) if progress else None
        result = execute(built, scheduler, workers, batch_size, progress=bar,
                         out=None if out is None else Path(out), resume=resume)
        if out is not None:
            write_loop_results(result, Path(out))
            stream.remove_parts(Path(out))
    return result


def provenance(spec: LoopSweepSpec) -> dict:
    import hashlib
    from .. import __version__
    from .output import SPEC_COPY

    def fmu(path: Path) -> dict:
        description = _description(path)
        return {"model_identifier": description.coSimulation.modelIdentifier, "guid": description.guid,
                "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    return {
        "flexlink_version": __version__, "spec": str(spec.path), "spec_copy": SPEC_COPY,
        "systems": [{"name": s.name, "source": str(s.source), "plant": fmu(s.plant_fmu),
                     "controller": fmu(s.controller_fmu), "plant_values": s.plant_values,
                     "controller_values": s.controller_values} for s in spec.systems],
        "grid": {"start": spec.grid.start, "stop": spec.grid.stop, "step": spec.grid.step},
        "sampling": {"method": spec.method, "count": spec.count, "seed": spec.seed},
        "runs": spec.runs, "limits": spec.limits,
    }


def write_loop_results(result: LoopSweepResult, out: Path) -> Path:
    from .loop_report import write_loop_report
    from .output import PROVENANCE, SPEC_COPY, SUMMARY, TABLE, TABLE_CSV, TRAJECTORIES, summary
    out.mkdir(parents=True, exist_ok=True)
    table = result.table
    table.to_parquet(out / TABLE, index=False)
    table.to_csv(out / TABLE_CSV, index=False, float_format="%.17g")
    columns = metric_columns_of(table)
    stats = [summary(table[table["system"] == s.name], columns).assign(system=s.name) for s in result.spec.systems]
    import pandas
    stats = pandas.concat(stats, ignore_index=True)
    stats.to_csv(out / SUMMARY, index=False, float_format="%.17g")
    np.savez_compressed(out / TRAJECTORIES, time=result.times, runs=result.trajectory_runs,
                        systems=np.array([s.name for s in result.spec.systems]),
                        nominal=result.nominal_trajectories,
                        **{name: result.trajectories[:, :, j] for j, name in enumerate(result.signals)})
    (out / SPEC_COPY).write_bytes(Path(result.spec.path).read_bytes())
    made = provenance(result.spec)
    (out / PROVENANCE).write_text(json.dumps(made, indent=2) + "\n")
    return write_loop_report(result, stats, out, made)


def loop_summary_text(result: LoopSweepResult, out: Path | None = None) -> str:
    """The closing screen of a closed-loop sweep: runs, time, and per system the runs that
    keep the limits with the spread of the limited (or main) metrics."""
    table = result.table
    failed = table[table["status"] != "ok"]
    where = "in this process" if result.workers == 0 else f"on {result.workers} Dask worker(s)"
    lines = [f"{len(table)} runs ({len(table) - len(failed)} ok, {len(failed)} failed) "
             f"in {result.wall_time:.1f} s {where}: {len(table) / result.wall_time:.1f} runs/s"]
    from .loop_report import answer_lines, limits_text
    shown = list(result.spec.limits) or SHOWN_METRICS
    if result.spec.limits:
        lines += [f"limits, every joint: {limits_text(result.spec)}", *answer_lines(result)]
    for system in result.spec.systems:
        rows = table[table["system"] == system.name]
        lines.append(f"{system.name}:")
        for column in metric_columns_of(rows, shown):
            values = rows.loc[rows["status"] == "ok", column].to_numpy(dtype=float)
            values = values[np.isfinite(values)]
            if len(values):
                p5, p50, p95 = np.percentile(values, (5, 50, 95))
                lines.append(f"  {column}: p5 {p5:.4g}  p50 {p50:.4g}  p95 {p95:.4g}  max {values.max():.4g}")
    for _, row in failed.head(5).iterrows():
        lines.append(f"run {row['run']} ({row['system']}) failed: {row['error']}")
    if out is not None:
        lines.append(f"results: {Path(out) / 'index.html'}")
    return "\n".join(lines)
