"""Reports for people: per-case CSV and PNG (written by the worker), index.html, and the
terminal tables."""
from __future__ import annotations

import html
import textwrap
from pathlib import Path

import numpy as np

from ..catalog import MODELS
from .csvio import write_csv

PLOT_FILE = "plot.png"
RESULT_FILE = "result.csv"
LOG_FILE = "fmu.log"
# SI unit -> (plot unit, factor): angles are shown in degrees, everything else in SI
PLOT_UNITS = {"rad": ("deg", 180.0 / np.pi), "rad/s": ("deg/s", 180.0 / np.pi)}


def unit_of(case, name: str) -> str:
    interface = MODELS[case.model].interface
    return interface[name].unit if name in interface else ""


def write_case_files(case, result: np.ndarray, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    write_csv(folder / RESULT_FILE, result)
    plot_case(case, result, folder / PLOT_FILE)


def plot_case(case, result: np.ndarray, path: Path) -> None:
    """For every checked output: FMU and reference (top), error (beneath), in the spirit of
    the seed's Figures 2.11 and 2.13."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib import pyplot
    from .metrics import reference_at
    names = list(case.scenario.tolerances)
    columns = 2 if len(names) > 1 else 1
    rows = -(-len(names) // columns)
    figure, axes = pyplot.subplots(2 * rows, columns, figsize=(6.5 * columns, 3.6 * rows), squeeze=False,
                                   sharex=True, gridspec_kw={"height_ratios": [2, 1] * rows})
    ref = case.reference.data
    t = np.asarray(result["time"], dtype=float)
    for i, name in enumerate(names):
        top, bottom = axes[2 * (i // columns), i % columns], axes[2 * (i // columns) + 1, i % columns]
        unit, factor = PLOT_UNITS.get(unit_of(case, name), (unit_of(case, name), 1.0))
        y = np.asarray(result[name], dtype=float)
        top.plot(ref["time"], factor * ref[name], color="0.6", linewidth=3, label="reference")
        top.plot(t, factor * y, color="C0", linewidth=1, label=case.fmu.label)
        top.set_ylabel(f"{name} [{unit}]")
        top.grid(True, alpha=0.3)
        bottom.plot(t, factor * (y - reference_at(t, ref["time"], ref[name])), color="C3", linewidth=1)
        bottom.set_ylabel(f"error [{unit}]")
        bottom.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    for j in range(len(names), rows * columns):  # an odd number of outputs leaves one slot
        axes[2 * (j // columns), j % columns].set_visible(False)
        axes[2 * (j // columns) + 1, j % columns].set_visible(False)
    # wrapped to the figure's width (about 13 characters per inch at this size)
    title = textwrap.wrap(f"{case.id}: {case.scenario.description}", int(13 * figure.get_figwidth()))
    figure.suptitle("\n".join(title), fontsize="medium", y=1 - 0.1 / figure.get_figheight())
    # one legend for all panels, under the title: a legend inside a panel hides its data
    figure.legend(*axes[0, 0].get_legend_handles_labels(), loc="upper center", ncol=2, fontsize="small",
                  frameon=False, bbox_to_anchor=(0.5, 1 - (0.15 + 0.2 * len(title)) / figure.get_figheight()))
    # fixed margins (tight_layout would draw the whole figure once more); inches from the top
    # for the title lines and the legend
    height = figure.get_figheight()
    figure.subplots_adjust(left=0.1, right=0.98, bottom=0.55 / height,
                           top=1 - (0.55 + 0.2 * len(title)) / height, wspace=0.3, hspace=0.3)
    figure.savefig(path, dpi=80)
    pyplot.close(figure)


def worst_text(result) -> str:
    worst = result.worst()
    if worst is None:
        return "-"
    return f"{worst.max_abs:.3g} {unit_of(result.case, worst.name)} ({worst.name})"


def summary_table(results) -> str:
    rows = [("case", "result", "worst error (output)", "wall time")]
    rows += [(r.case.id, r.status.upper(), worst_text(r), f"{r.wall_time:.2f} s") for r in results]
    return _format(rows)


def failure_details(results) -> str:
    parts = []
    for r in results:
        if not r.passed:
            part = f"{r.case.id}: {r.status.upper()}: {r.message}"
            if r.log and r.status == "error":
                part += "\n  FMU log (last lines):\n" + "\n".join("    " + line for line in r.log.splitlines())
            parts.append(part)
    return "\n".join(parts)


def side_by_side(results) -> str:
    """The seed's Table 2.3: for every reference file that several FMUs ran against, one row
    per FMU and the L1 norm of the error per output."""
    groups: dict[Path, list] = {}
    for r in results:
        if r.outputs and r.case.reference is not None:
            groups.setdefault(r.case.reference.path, []).append(r)
    tables = []
    for path, members in groups.items():
        if len({r.case.fmu.path for r in members}) < 2:
            continue
        names = [m.name for m in members[0].outputs]
        rows = [("FMU (model)",) + tuple(f"||e_{n}||_1" for n in names)]
        for r in members:
            l1 = {m.name: m.l1 for m in r.outputs}
            rows.append((f"{r.case.fmu.label} ({r.case.model})",) + tuple(
                f"{l1[n]:.4g}" if n in l1 else "-" for n in names))
        tables.append(f"against {path}:\n{_format(rows)}")
    return "\n\n".join(tables)


def _format(rows) -> str:
    widths = [max(len(str(row[i])) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(row, widths)).rstrip() for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def write_index(results, report: Path, title: str = "flexlink validation") -> Path:
    """index.html with relative links only, so a browser shows it from the file system."""
    rows = "\n".join(_index_row(r, report) for r in results)
    passed = sum(r.passed for r in results)
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font-family: sans-serif; margin: 2em; }}
table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #ccc; padding: 4px 8px; vertical-align: top; }}
.pass {{ color: #060; font-weight: bold; }} .fail, .error {{ color: #b00; font-weight: bold; }}
img {{ max-width: 100%; }} pre {{ white-space: pre-wrap; font-size: small; }}
</style></head><body>
<h1>{html.escape(title)}</h1>
<p>{passed} of {len(results)} cases passed. Errors are FMU minus reference, in SI units;
plots show angles in degrees.</p>
<table>
<tr><th>case</th><th>result</th><th>worst error (output)</th><th>wall time</th><th>outputs</th><th>files</th></tr>
{rows}
</table>
{_plots(results, report)}
</body></html>
"""
    path = report / "index.html"
    path.write_text(page)
    return path


def _relative(result, report: Path, name: str) -> str | None:
    if result.folder is None or not (result.folder / name).exists():
        return None
    return (result.folder / name).relative_to(report).as_posix()


def _index_row(r, report) -> str:
    outputs = "<br>".join(
        f"{html.escape(m.name)}: max {m.max_abs:.3g}, rel {m.max_rel_range:.2g}, rms {m.rms:.3g}, "
        f"L1 {m.l1:.3g}, tube {m.tube_fraction:.1%}{'' if m.passed else ' <b>FAIL</b>'}" for m in r.outputs)
    if not r.passed:
        outputs += f"<pre>{html.escape(r.message)}\n{html.escape(r.log)}</pre>"
    links = [f'<a href="{link}">{label}</a>' for label, name in (("plot", PLOT_FILE), ("csv", RESULT_FILE),
             ("log", LOG_FILE)) if (link := _relative(r, report, name))]
    anchor = html.escape(r.case.slug)
    return (f'<tr><td><a href="#{anchor}">{html.escape(r.case.id)}</a></td><td class="{r.status}">'
            f"{r.status.upper()}</td><td>{html.escape(worst_text(r))}</td><td>{r.wall_time:.2f} s</td>"
            f"<td>{outputs}</td><td>{' '.join(links)}</td></tr>")


def _plots(results, report) -> str:
    sections = []
    for r in results:
        link = _relative(r, report, PLOT_FILE)
        if link:
            sections.append(f'<h2 id="{html.escape(r.case.slug)}">{html.escape(r.case.id)}</h2>\n'
                            f'<img src="{link}" alt="{html.escape(r.case.id)}: FMU against reference">')
    return "\n".join(sections)


# ---- shared by the validation and the sweep report ----------------------------------------

STYLE = """
body { font-family: sans-serif; margin: 2em; max-width: 1300px; }
table { border-collapse: collapse; margin: 0.5em 0 1em; }
td, th { border: 1px solid #ccc; padding: 3px 8px; vertical-align: top; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.pass, .ok { color: #060; font-weight: bold; } .fail, .error, .failed { color: #b00; font-weight: bold; }
img { max-width: 100%; } pre { white-space: pre-wrap; font-size: small; }
.bar { display: inline-block; height: 0.7em; background: #4a4; vertical-align: middle; }
.bar.over { background: #c33; } .track { display: inline-block; width: 60px; background: #eee; }
dl.legend dt { font-weight: bold; } dl.legend dd { margin: 0 0 0.4em 1.5em; }
"""


def html_page(title: str, body: str) -> str:
    """A self-contained page: inline style, relative links, so it opens from the file system."""
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}'
            f"</title>\n<style>{STYLE}</style></head><body>\n<h1>{html.escape(title)}</h1>\n{body}\n</body></html>\n")


def html_table(header, rows, numeric=()) -> str:
    """Cells are escaped text; columns whose index is in `numeric` are right-aligned."""
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "\n".join("<tr>" + "".join(
        f'<td{" class=num" if i in numeric else ""}>{html.escape(str(c))}</td>' for i, c in enumerate(row))
        + "</tr>" for row in rows)
    return f"<table>\n<tr>{head}</tr>\n{body}\n</table>"


def plot_unit(unit: str) -> tuple[str, float]:
    """How an SI unit is shown in plots: angles in degrees, everything else as it is."""
    return PLOT_UNITS.get(unit, (unit, 1.0))


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib import pyplot
    return pyplot


# ---- the sweep report -----------------------------------------------------------------------

ENVELOPE_BANDS = ((5, 95), (25, 75))


def plot_envelope(times, trajectories, nominal, name: str, unit: str, path: Path, title: str = "") -> None:
    """Percentile envelopes (5-95 %, 25-75 %, median) of one output over the finished runs,
    with the nominal run on top."""
    pyplot = _pyplot()
    shown, factor = plot_unit(unit)
    finished = trajectories[np.all(np.isfinite(trajectories), axis=1)]
    figure, axis = pyplot.subplots(figsize=(7, 3.6))
    if len(finished):
        p = {q: factor * np.percentile(finished, q, axis=0) for q in (5, 25, 50, 75, 95)}
        for (low, high), alpha in zip(ENVELOPE_BANDS, (0.25, 0.45)):
            axis.fill_between(times, p[low], p[high], color="C0", alpha=alpha, linewidth=0,
                              label=f"{low}-{high} % of runs")
        axis.plot(times, p[50], color="C0", linewidth=1, label="median")
    if np.all(np.isfinite(nominal)):
        axis.plot(times, factor * nominal, color="k", linewidth=1.2, linestyle="--", label="nominal")
    axis.set_xlabel("time [s]")
    axis.set_ylabel(f"{name} [{shown}]")
    axis.grid(True, alpha=0.3)
    axis.set_title(title or f"{name}: {len(finished)} runs", fontsize="medium")
    axis.legend(fontsize="small", loc="best", frameon=False)
    figure.tight_layout()
    figure.savefig(path, dpi=90)
    pyplot.close(figure)


def plot_tornado(correlations, output: str, path: Path, metrics=("max", "min", "final", "settling_time")) -> None:
    """Spearman rank correlation of each parameter with the output's metrics, parameters sorted
    by their largest |rho|: the most influential on top."""
    pyplot = _pyplot()
    rows = [f"{output}.{m}" for m in metrics if f"{output}.{m}" in correlations.index]
    data = correlations.loc[rows].fillna(0.0)
    order = data.abs().max(axis=0).sort_values().index.tolist()
    figure, axis = pyplot.subplots(figsize=(7, 0.6 + 0.45 * len(order) * max(1, len(rows)) ** 0.5))
    height = 0.8 / max(1, len(rows))
    for i, metric in enumerate(rows):
        axis.barh(np.arange(len(order)) + (i - (len(rows) - 1) / 2) * height, data.loc[metric, order],
                  height=height, label=metric.split(".", 1)[1], color=f"C{i}")
    axis.set_yticks(np.arange(len(order)), order)
    axis.set_xlim(-1, 1)
    axis.axvline(0, color="k", linewidth=0.8)
    axis.set_xlabel("Spearman rank correlation with the parameter")
    axis.set_title(f"{output}: influence of each parameter", fontsize="medium")
    axis.legend(fontsize="small", frameon=False, loc="lower right")
    axis.grid(True, axis="x", alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=90)
    pyplot.close(figure)


def plot_scatter(table, output: str, unit: str, parameters: list[str], path: Path,
                 metrics=("max", "final", "settling_time")) -> None:
    """Each metric of one output against each parameter, finished runs only."""
    pyplot = _pyplot()
    ok = table[table["status"] == "ok"]
    shown, factor = plot_unit(unit)
    figure, axes = pyplot.subplots(len(metrics), len(parameters), squeeze=False,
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
    figure.tight_layout()
    figure.savefig(path, dpi=80)
    pyplot.close(figure)


def write_sweep_report(result, stats, correlations, out: Path) -> Path:
    """Plots per output and index.html for a finished sweep."""
    spec, table = result.spec, result.table
    parameters = [p.name for p in spec.parameters]
    sections = []
    for j, output in enumerate(spec.outputs):
        files = {kind: f"{kind}_{output.name}.png" for kind in ("envelope", "tornado", "scatter")}
        plot_envelope(result.times, result.trajectories[:, :, j], result.nominal.trajectory[:, j],
                      output.name, output.unit, out / files["envelope"])
        plot_tornado(correlations, output.name, out / files["tornado"])
        plot_scatter(table, output.name, output.unit, parameters, out / files["scatter"])
        images = "".join(f'<img src="{f}" alt="{output.name}: {k}">' for k, f in files.items())
        sections.append(f"<h3>{html.escape(output.name)} [{html.escape(output.unit)}]</h3>\n{images}")
    failed = table[table["status"] != "ok"]
    failures = html_table(["run", *parameters, "error"],
                          [[r["run"], *(f"{r[p]:.6g}" for p in parameters), r["error"]] for _, r in failed.iterrows()],
                          numeric=range(len(parameters) + 1)) if len(failed) else "<p>No run failed.</p>"
    stat_columns = ["metric", "runs", "mean", "std", "min", "p5", "p50", "p95", "max"]
    stat_rows = [[r["metric"], r["runs"], *(f"{r[c]:.5g}" if c in r and r[c] == r[c] else "-" for c in stat_columns[2:])]
                 for _, r in stats.iterrows()]
    source = f"scenario {spec.scenario_name}" if spec.scenario_name else "inputs given in the spec"
    body = f"""<p>{html.escape(spec.description)}</p>
<p>FMU {html.escape(spec.fmu.identifier)}; {html.escape(source)}; {spec.grid.start:g} to {spec.grid.stop:g} s
at {spec.grid.step:g} s. {len(table)} runs ({len(table) - len(failed)} ok, {len(failed)} failed) in
{result.wall_time:.1f} s. Metrics are in SI units; plots show angles in degrees.
Tables: <a href="samples.parquet">samples.parquet</a>, <a href="samples.csv">samples.csv</a>,
<a href="summary.csv">summary.csv</a>; trajectories: <a href="trajectories.npz">trajectories.npz</a>.</p>
<h2>Parameters</h2>
{html_table(["parameter", "how it varies"], [[p.name, _varies(p)] for p in spec.parameters])}
{_sweep_legend()}
<h2>Summary of the finished runs</h2>
{html_table(stat_columns, stat_rows, numeric=range(1, len(stat_columns)))}
<h2>Failed runs</h2>
{failures}
<h2>Outputs</h2>
{"".join(sections)}"""
    path = out / "index.html"
    path.write_text(html_page(f"flexlink sweep: {spec.path.stem}", body))
    return path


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
              "max - min) around its final value"),
             ("l1_error", "sum over the communication points of |y - y_ref|, the norm of the thesis's Table 2.3"),
             ("envelopes", "shaded: 5-95 % and 25-75 % of the finished runs at each time; line: median; dashed: nominal run"),
             ("tornado", "Spearman rank correlation of a metric with each parameter (+1: rises with it)"))
    entries = "".join(f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>" for k, v in items)
    return f'<h2>Metrics</h2>\n<dl class="legend">{entries}</dl>'
