"""The sweep's report for people: per output an envelope of the trajectories, a tornado of
parameter influence and scatter plots of the metrics, and index.html."""
from __future__ import annotations

import html
import io
import os
import threading
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import BinaryIO

import numpy as np

from ..pages import html_page, html_table, load_pyplot, plot_unit

ENVELOPE_BANDS = ((5, 95), (25, 75))
ENVELOPE_QUANTILES = (5, 25, 50, 75, 95)
_kept = threading.local()  # per thread (matplotlib's figures are not thread-safe): kind -> (shape, figure, axes)


def _blank_figure(kind: str, rows: int, columns: int, **options):
    """A figure of `kind` with rows x columns axes and nothing drawn on them: the one this
    thread drew the last `kind` on, its data artists and legends taken off, when it has the
    same shape and options (a sweep's outputs all do), else a new one. Making the axes and
    their ticks is 40 % of a figure's cost; what a kept figure draws is a new figure's
    bytes (tests/test_sweep.py)."""
    pyplot = load_pyplot()
    shape = (rows, columns, tuple(sorted(options.items())))
    kept = getattr(_kept, "figures", None)
    if kept is None:
        kept = _kept.figures = {}
    if kind in kept and kept[kind][0] == shape:
        _, figure, axes = kept[kind]
        for axis in axes.flat:
            for artist in [*axis.lines, *axis.patches, *axis.collections, *axis.texts]:
                artist.remove()
            axis.containers.clear()
            if axis.get_legend() is not None:
                axis.get_legend().remove()
        return figure, axes
    if kind in kept:
        pyplot.close(kept[kind][1])
    figure, axes = pyplot.subplots(rows, columns, squeeze=False, **options)
    kept[kind] = (shape, figure, axes)
    return figure, axes


def _save(figure, axes, file: BinaryIO, dpi: int) -> None:
    """The data limits of what is drawn now (a kept figure's still span what it drew
    before), then the PNG."""
    for axis in axes.flat:
        axis.relim()
        axis.autoscale_view()
    figure.savefig(file, dpi=dpi, format="png")


def envelope_percentiles(trajectories) -> tuple[int, np.ndarray | None]:
    """How many runs finished (no NaN in the output's trajectory) and their percentiles
    ENVELOPE_QUANTILES at every time (rows in that order; None when none finished): what an
    envelope plot draws, a few kB where the trajectories are megabytes."""
    finished = trajectories[np.all(np.isfinite(trajectories), axis=1)]
    if not len(finished):
        return 0, None
    # each time's values sorted and contiguous first: np.percentile's partitions of sorted rows
    # cost little, and the sort of every row at once is 40 % cheaper than partitioning the
    # strided columns of the runs (the same numbers)
    ordered = np.sort(finished.T, axis=1)
    return len(finished), np.percentile(ordered, ENVELOPE_QUANTILES, axis=1)


def plot_envelope(times, envelope: tuple[int, np.ndarray | None], nominal, name: str, unit: str, file: BinaryIO,
                  title: str = "") -> None:
    """Percentile envelopes (5-95 %, 25-75 %, median; envelope_percentiles's) of one output
    over the finished runs, with the nominal run on top."""
    shown, factor = plot_unit(unit)
    finished, percentiles = envelope
    figure, axes = _blank_figure("envelope", 1, 1, figsize=(7, 3.6))
    axis = axes[0, 0]
    if percentiles is not None:
        p = dict(zip(ENVELOPE_QUANTILES, factor * percentiles))
        for (low, high), alpha in zip(ENVELOPE_BANDS, (0.25, 0.45)):
            axis.fill_between(times, p[low], p[high], color="C0", alpha=alpha, linewidth=0,
                              label=f"{low}-{high} % of runs")
        axis.plot(times, p[50], color="C0", linewidth=1, label="median")
    if np.all(np.isfinite(nominal)):
        axis.plot(times, factor * nominal, color="k", linewidth=1.2, linestyle="--", label="nominal")
    axis.set_xlabel("time [s]")
    axis.set_ylabel(f"{name} [{shown}]")
    axis.grid(True, alpha=0.3)
    axis.set_title(title or f"{name}: {finished} runs", fontsize="medium")
    axis.legend(fontsize="small", loc="best", frameon=False)
    _margins(figure, left=0.85, bottom=0.5, top=0.35)
    _save(figure, axes, file, dpi=90)


def plot_tornado(correlations, output: str, file: BinaryIO, metrics=("max", "min", "final", "settling_time")) -> None:
    """Spearman rank correlation of each parameter with the output's metrics, parameters sorted
    by their largest |rho|: the most influential on top."""
    pyplot = load_pyplot()
    rows = [f"{output}.{m}" for m in metrics if f"{output}.{m}" in correlations.index]
    data = correlations.loc[rows].fillna(0.0)
    order = data.abs().max(axis=0).sort_values().index.tolist()
    # fixed margins in inches, the left one as wide as the longest parameter name (one
    # measurement of the text, not bbox_inches="tight"'s second drawing of the figure)
    plot_height = 0.45 * len(order) * max(1, len(rows)) ** 0.5
    top, bottom, right = 0.3, 0.8, 0.3
    figure, axes = _blank_figure("tornado", 1, 1)
    axis = axes[0, 0]
    left = _text_width(figure, order, pyplot.rcParams["ytick.labelsize"]) + 0.25
    figure.set_size_inches(left + 7 - 1.2, plot_height + top + bottom)  # the axes as wide whatever the names
    height = 0.8 / max(1, len(rows))
    for i, metric in enumerate(rows):
        axis.barh(np.arange(len(order)) + (i - (len(rows) - 1) / 2) * height, data.loc[metric, order],
                  height=height, label=metric.split(".", 1)[1], color=f"C{i}")
    axis.set_yticks(np.arange(len(order)), order)
    axis.set_xlim(-1, 1)
    axis.axvline(0, color="k", linewidth=0.8)
    axis.set_xlabel("Spearman rank correlation with the parameter")
    axis.set_title(f"{output}: influence of each parameter", fontsize="medium")
    # under the axes and their label: inside, the legend would cover the bars
    axis.legend(fontsize="small", frameon=False, loc="lower center", bbox_to_anchor=(0.5, 0.0),
                bbox_transform=figure.transFigure, ncol=len(rows))
    axis.grid(True, axis="x", alpha=0.3)
    _margins(figure, left=left, bottom=bottom, top=top, right=right)
    _save(figure, axes, file, dpi=90)


def _text_width(figure, texts, size) -> float:
    """The width in inches of the widest of `texts` at font size `size`, as the figure's
    renderer lays it out."""
    from matplotlib.font_manager import FontProperties
    renderer = figure.canvas.get_renderer()
    font = FontProperties(size=size)
    widths = [renderer.get_text_width_height_descent(str(t), font, ismath=False)[0] for t in texts]
    return max(widths, default=0.0) / figure.dpi


SCATTER_METRICS = ("max", "final", "settling_time")


def plot_scatter(ok, output: str, unit: str, parameters: list[str], file: BinaryIO,
                 metrics=SCATTER_METRICS) -> None:
    """Each metric of one output against each parameter; `ok`: the finished runs' columns
    by name (each parameter and `<output>.<metric>`), a DataFrame or a dict of arrays."""
    shown, factor = plot_unit(unit)
    # a column's plots share their parameter axis and a row's its metric axis: their tick
    # labels once, under the column and left of the row
    figure, axes = _blank_figure("scatter", len(metrics), len(parameters), sharex="col", sharey="row",
                                 figsize=(2.6 * len(parameters) + 0.8, 2.0 * len(metrics) + 0.4))
    for i, metric in enumerate(metrics):
        scale, label = (1.0, "s") if metric.endswith("time") else (factor, shown)
        for j, parameter in enumerate(parameters):
            axis = axes[i, j]
            axis.plot(ok[parameter], scale * ok[f"{output}.{metric}"], ".", markersize=3, color="C0")
            axis.grid(True, alpha=0.3)
            if i == len(metrics) - 1:
                axis.set_xlabel(parameter, fontsize="small")
            if j == 0:
                axis.set_ylabel(f"{metric} [{label}]", fontsize="small")
            axis.tick_params(labelsize="x-small")
    figure.suptitle(f"{output}: metrics against parameters", fontsize="medium")
    _margins(figure, left=0.75, bottom=0.45, top=0.4, wspace=0.45, hspace=0.3)
    _save(figure, axes, file, dpi=80)


def _margins(figure, left: float, bottom: float, top: float, right: float = 0.15, **space) -> None:
    """Fixed margins in inches: tight_layout would lay every text out once more, a third of
    a figure's cost."""
    width, height = figure.get_size_inches()
    figure.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height,
                           top=1 - top / height, **space)


PLOTS = ("envelope", "tornado", "scatter")  # each output's figures, in the page's order


def _plots_of_one_output(job) -> dict[str, bytes]:
    """One output's figures as PNG bytes, wherever this runs (a Dask worker may be on
    another machine than the results folder)."""
    times, envelope, nominal, name, unit, title, correlations, ok, parameters = job
    images = {kind: io.BytesIO() for kind in PLOTS}
    plot_envelope(times, envelope, nominal, name, unit, images["envelope"], title)
    plot_tornado(correlations, name, images["tornado"])
    plot_scatter(ok, name, unit, parameters, images["scatter"])
    return {kind: image.getvalue() for kind, image in images.items()}


def start_figures(result, correlations, client=None):
    """Start drawing every output's figures: on the Dask workers of `client` (warm, and idle
    once the runs are done) while this process writes the tables, else (when waited for) on
    every core in processes started here (matplotlib draws on one). Returns the function
    that waits for them: per output, kind -> PNG bytes."""
    table, parameters = result.table, [p.name for p in result.spec.parameters]
    finished = (table["status"] == "ok").to_numpy()
    kept = len(result.trajectory_runs)
    jobs, futures = [], []
    for j, output in enumerate(result.spec.outputs):
        title = f"{output.name}: {kept} of {len(table)} runs, evenly spaced" if kept < len(table) else ""
        # only what the figures draw travels: the envelope's percentiles, not the kept
        # trajectories (84 MB for 2000 AMM runs), and the scatter plot's columns, not the
        # table (a 10^6-run table would be copied whole for every output)
        columns = dict.fromkeys([*parameters, *(f"{output.name}.{m}" for m in SCATTER_METRICS)])
        ok = {c: table[c].to_numpy(dtype=float)[finished] for c in columns}
        job = (result.times, envelope_percentiles(result.trajectories[:, :, j]), result.nominal.trajectory[:, j],
               output.name, output.unit, title, correlations, ok, parameters)
        if client is not None:  # each output's figures start while the next one's percentiles are computed
            futures.append(_submit_large(client, job))
        else:
            jobs.append(job)
    if client is not None:
        return lambda: client.gather(futures)
    return lambda: _render_here(jobs)


def _submit_large(client, job):
    import dask
    # a 10^6-run sweep's scatter columns are some 30 MB a job, meant to travel once: not
    # worth Dask's warning of a large graph on the user's terminal (scattering them first
    # would keep this process waiting for the transfer)
    with dask.config.set({"distributed.admin.large-graph-warning-threshold": "4GB"}):
        return client.submit(_plots_of_one_output, job, pure=False)


def _render_here(jobs) -> list[dict[str, bytes]]:
    workers = min(len(jobs), os.cpu_count() or 1)
    if workers < 2:
        return [_plots_of_one_output(job) for job in jobs]
    import multiprocessing
    # spawn: this process may hold threads (Dask's client) that a fork would copy mid-work
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        return list(pool.map(_plots_of_one_output, jobs))


def write_sweep_report(result, stats, out: Path, made: dict, figures: list[dict[str, bytes]]) -> Path:
    """The figures (start_figures's, per output) and index.html of a finished sweep."""
    spec, table = result.spec, result.table
    parameters = [p.name for p in spec.parameters]
    sections = []
    for output, images in zip(spec.outputs, figures):
        for kind, image in images.items():
            (out / f"{kind}_{output.name}.png").write_bytes(image)
        tags = "".join(f'<img src="{kind}_{output.name}.png" alt="{output.name}: {kind}">' for kind in PLOTS)
        sections.append(f'<h3>{html.escape(output.name)} [{html.escape(output.unit)}]</h3>\n<div class="plots">{tags}</div>')
    failed = table[table["status"] != "ok"]
    failures = html_table(["run", *parameters, "error"],
                          [[r["run"], *(f"{r[p]:.6g}" for p in parameters), r["error"]] for _, r in failed.iterrows()],
                          numeric=range(len(parameters) + 1)) if len(failed) else "<p>No run failed.</p>"
    units = {o.name: o.unit for o in spec.outputs}
    stat_columns = ["metric", "unit", "runs", "mean", "std", "min", "p5", "p50", "p95", "max"]
    stat_rows = [[r["metric"], metric_unit(r["metric"], units), r["runs"],
                  *(f"{r[c]:.5g}" if c in r and r[c] == r[c] else "-" for c in stat_columns[3:])]
                 for _, r in stats.iterrows()]
    source = f"scenario {spec.scenario_name}" if spec.scenario_name else "inputs given in the spec"
    body = f"""<p>{html.escape(spec.description)}</p>
<p>FMU {html.escape(spec.fmu.identifier)}; {html.escape(source)}; {spec.grid.start:g} to {spec.grid.stop:g} s
at {spec.grid.step:g} s. {len(table)} runs ({len(table) - len(failed)} ok, {len(failed)} failed) in
{result.wall_time:.1f} s. Metrics are in SI units; plots show angles in degrees.
Tables: <a href="samples.parquet">samples.parquet</a>, <a href="samples.csv">samples.csv</a>,
<a href="summary.csv">summary.csv</a>; trajectories: <a href="trajectories.npz">trajectories.npz</a>.</p>
<h2>How this was made</h2>
{_made_table(made)}
<h2>Parameters</h2>
{html_table(["parameter", "how it varies"], [[p.name, _varies(p)] for p in spec.parameters])}
{_sweep_legend()}
<h2>Summary of the finished runs</h2>
{html_table(stat_columns, stat_rows, numeric=range(2, len(stat_columns)))}
<h2>Failed runs</h2>
{failures}
<h2>Outputs</h2>
{"".join(sections)}"""
    path = out / "index.html"
    path.write_text(html_page(f"flexlink sweep: {spec.path.stem}", body))
    return path


def _made_table(made: dict) -> str:
    fmu, sampling = made["fmu"], made["sampling"]
    built = fmu.get("built_from")
    rows = [["package", f"flexlink-fmu {made['flexlink_version']}"],
            ["spec", f"{made['spec']} (copy: {made['spec_copy']})"],
            ["FMU", f"{fmu['model_identifier']}, GUID {fmu['guid']}, sha256 {fmu['sha256']}"
                    + (f"; built for this sweep from {built['model']} ({built['variant']})" if built else
                       f"; {fmu['file']}")],
            ["inputs and time grid", f"scenario {made['scenario']}" if made["scenario"] else "given in the spec"],
            ["sampling", "grid only" if sampling["method"] == "grid" else
             f"{sampling['method']}, {sampling['count']} draws, seed {sampling['seed']}"],
            ["fixed start values", ", ".join(f"{k} = {v:g}" for k, v in made["start_values"].items()) or "none"]]
    return html_table(["", "how"], rows) + '\n<p>All of it in <a href="provenance.json">provenance.json</a>.</p>'


def metric_unit(column: str, units: dict[str, str]) -> str:
    """Times are in s; the L1 error, a sum over the samples, in the output's unit times
    samples; every other metric in its output's unit."""
    output, _, metric = column.rpartition(".")
    if metric.endswith("_time"):
        return "s"
    unit = units.get(output, "")
    return f"{unit}·samples" if metric == "l1_error" and unit else unit


def _varies(parameter) -> str:
    if not parameter.is_random:
        return "grid: " + ", ".join(f"{v:g}" for v in parameter.values)
    a, b = parameter.arguments
    names = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("median", "sigma")}[parameter.distribution]
    return (f"{parameter.distribution} ({names[0]} {a:g}, {names[1]} {b:g}) truncated to "
            f"[{parameter.low:g}, {parameter.high:g}]")


def _sweep_legend() -> str:
    items = (("max, min, final", "largest, smallest and last value of the output over the run"),
             ("rms", "square root of the mean of y^2 over the communication points"),
             ("peak_time", "time of the largest |y| (the first, if repeated)"),
             ("settling_time", "first time from which y stays within the band (a fraction of the run's own "
              "max - min) around its final value; not settled (NaN, left out of the statistics) when "
              "that leaves less than the last 10 % of the run"),
             ("l1_error", "sum over the communication points of |y - y_ref|, the norm of the thesis's Table 2.3: "
              "in the output's unit times samples (divide by the number of points for the mean error)"),
             ("envelopes", "shaded: 5-95 % and 25-75 % of the finished runs at each time; line: median; dashed: nominal run"),
             ("tornado", "Spearman rank correlation of a metric with each parameter (+1: rises with it)"))
    entries = "".join(f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>" for k, v in items)
    return f'<h2>Metrics</h2>\n<dl class="legend">{entries}</dl>'
