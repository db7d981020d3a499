"""A sweep's results folder: the table (parquet and CSV), summary statistics, decimated
trajectories, plots and index.html; and the one-screen summary for the terminal."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..inputs.errors import InputError
from ..inputs.files import check_creatable

TABLE = "samples.parquet"
TABLE_CSV = "samples.csv"
SUMMARY = "summary.csv"
TRAJECTORIES = "trajectories.npz"
SPEC_COPY = "spec.toml"
PROVENANCE = "provenance.json"
PERCENTILES = (5, 25, 50, 75, 95)


def check_out_folder(out: Path, spec) -> None:
    """Before anything runs: the folder must be creatable and must not hold the spec or FMU."""
    check_creatable_out(out, [spec.path, spec.fmu.path])


def check_creatable_out(out: Path, inputs) -> None:
    """The results folder must be creatable and hold none of the sweep's input files."""
    out = Path(out)
    check_creatable(out, "--out")
    for path in (p for p in inputs if p is not None):
        if Path(path).resolve().parent == out.resolve():
            raise InputError("--out", f"{out} holds {path}; choose a folder of its own for the results")


def metric_columns(table) -> list[str]:
    """The `<output>.<metric>` columns; an output or parameter name may hold dots itself
    (Modelica names such as body.mass), so the metric is what follows the last one."""
    from .metrics import L1, NAMES
    return [c for c in table.columns if c.rpartition(".")[2] in (*NAMES, L1)]


def summary(table, columns=None):
    """Per metric (`columns`, default every metric column): count of finished runs, mean,
    standard deviation, min, percentiles, max."""
    import pandas
    ok = table[table["status"] == "ok"]
    rows = []
    for column in metric_columns(table) if columns is None else columns:
        values = ok[column].to_numpy(dtype=float)
        values = values[np.isfinite(values)]   # a settling time is NaN in a run that did not settle
        stats = {"metric": column, "runs": len(values)}
        if len(values):
            # the percentiles in one call: one partition for all of them, the same numbers
            stats.update(mean=np.mean(values), std=np.std(values), min=np.min(values),
                         **{f"p{q}": v for q, v in zip(PERCENTILES, np.percentile(values, PERCENTILES))},
                         max=np.max(values))
        rows.append(stats)
    return pandas.DataFrame(rows)


def spearman(table, parameters: list[str]):
    """Spearman's rank correlation of every metric with every parameter over the finished
    runs (NaN for a constant column): the Pearson correlation of the ranks, ties given their
    mean rank (pandas' rank and numpy's corrcoef: scipy.stats's import would cost a second)."""
    import pandas
    ok = table[table["status"] == "ok"]
    result = pandas.DataFrame(index=metric_columns(table), columns=parameters, dtype=float)
    for metric in result.index:
        for parameter in parameters:
            x, y = ok[parameter].to_numpy(float), ok[metric].to_numpy(float)
            x, y = x[np.isfinite(y)], y[np.isfinite(y)]
            if len(x) > 2 and np.ptp(x) > 0 and np.ptp(y) > 0:
                ranks = pandas.DataFrame({"x": x, "y": y}).rank().to_numpy()
                result.loc[metric, parameter] = np.corrcoef(ranks[:, 0], ranks[:, 1])[0, 1]
    return result


def write_results(result, out: Path, client=None) -> Path:
    """The results folder; the report's figures are drawn on the Dask workers of `client`,
    if given, while the tables are written here."""
    from .report import start_figures, write_sweep_report
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = result.table
    figures = start_figures(result, spearman(table, [p.name for p in result.spec.parameters]), client)
    table.to_parquet(out / TABLE, index=False)
    write_table_csv(table, out / TABLE_CSV)
    stats = summary(table)
    stats.to_csv(out / SUMMARY, index=False, float_format="%.17g")
    names = [o.name for o in result.spec.outputs]
    # not savez_compressed: trajectories of floats shrink by a tenth only, for 4 s of CPU
    # in a 2000-run AMM sweep
    np.savez(out / TRAJECTORIES, time=result.times, runs=result.trajectory_runs,
             nominal=result.nominal.trajectory, **{name: result.trajectories[:, :, j] for j, name in enumerate(names)})
    made = write_provenance(result.spec, out)
    return write_sweep_report(result, stats, out, made, figures())


def write_table_csv(table, path: Path) -> None:
    """Arrow's writer, ten times faster than pandas' for a 10^5-run table: floats in the
    shortest form that reads back to the same number, NaN as an empty cell, text quoted."""
    import pyarrow
    import pyarrow.csv
    pyarrow.csv.write_csv(pyarrow.Table.from_pandas(table, preserve_index=False), path)


def provenance(spec) -> dict:
    """How the results were made: enough to run the same sweep again and to know which FMU
    gave them."""
    from .. import __version__
    fmu = spec.fmu
    return {
        "flexlink_version": __version__,
        "spec": str(spec.path), "spec_copy": SPEC_COPY,
        "scenario": spec.scenario_name,
        "fmu": {"model_identifier": fmu.identifier, "guid": fmu.guid, "sha256": fmu.sha256,
                # an FMU built for the sweep lived in a temporary folder: say what it was built from
                **({"built_from": {"model": fmu.model, "variant": fmu.variant}} if fmu.variant
                   else {"file": str(fmu.path)})},
        "grid": {"start": spec.grid.start, "stop": spec.grid.stop, "step": spec.grid.step},
        "sampling": {"method": spec.method, "count": spec.count, "seed": spec.seed},
        "runs": spec.runs,
        "start_values": spec.start_values,
    }


def write_provenance(spec, out: Path) -> dict:
    """A copy of the spec and provenance.json beside the results."""
    (out / SPEC_COPY).write_bytes(Path(spec.path).read_bytes())
    made = provenance(spec)
    (out / PROVENANCE).write_text(json.dumps(made, indent=2) + "\n")
    return made


def summary_text(result, out: Path | None = None) -> str:
    """The closing screen: runs, failures, time, and the spread of the main metrics."""
    table = result.table
    failed = table[table["status"] != "ok"]
    where = "in this process" if result.workers == 0 else f"on {result.workers} Dask worker(s)"
    lines = [f"{len(table)} runs ({len(table) - len(failed)} ok, {len(failed)} failed) "
             f"in {result.wall_time:.1f} s {where}: {len(table) / result.wall_time:.1f} runs/s"]
    stats = summary(table).set_index("metric")
    rows = [("metric", "p5", "p50", "p95", "nominal")]
    for output in result.spec.outputs:
        for metric in ("max", "min", "final", "settling_time"):
            column = f"{output.name}.{metric}"
            if column in stats.index and stats.loc[column, "runs"]:
                s = stats.loc[column]
                unit = "s" if metric.endswith("time") else output.unit
                rows.append((f"{column} [{unit}]", f"{s['p5']:.4g}", f"{s['p50']:.4g}", f"{s['p95']:.4g}",
                             f"{result.nominal.metrics.get(column, float('nan')):.4g}"))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    for _, row in failed.head(5).iterrows():
        lines.append(f"run {row['run']} failed: {row['error']}")
    if len(failed) > 5:
        lines.append(f"... {len(failed) - 5} more failed runs in the table")
    if out is not None:
        lines.append(f"results: {Path(out) / 'index.html'}")
    return "\n".join(lines)
