"""Reports for people: per-case CSV and PNG (written by the worker), index.html, and the
terminal tables."""
from __future__ import annotations

import html
import textwrap
from pathlib import Path

import numpy as np

from ..catalog import MODELS
from . import figure_cache
from ..inputs.csvio import write_csv
from ..inputs.signals import input_table, reference_at
from ..pages import html_page, load_pyplot, plot_unit

PLOT_FILE = figure_cache.PLOT_FILE
RESULT_FILE = "result.csv"
LOG_FILE = "fmu.log"


def unit_of(case, name: str) -> str:
    interface = MODELS[case.model].interface
    if name in interface:
        return interface[name].unit
    return _controller_unit(case, name)


def _controller_unit(case, name: str) -> str:
    """A closed-loop case's controller output: set-points and surfaces in rad and rad/s, the
    control in the plant input's unit."""
    if case.scenario.loop is None:
        return ""
    if name.startswith("theta") and name.endswith("_ref"):
        return "rad"
    if name.startswith("surface"):
        return "rad/s"
    interface = MODELS[case.model].interface
    return interface[name].unit if name in interface else ""


def write_case_files(case, result: np.ndarray, folder: Path) -> None:
    """The result and its plot; a file an earlier run wrote from the same data and code, and
    unchanged since, is kept, or copied from the figure store (figure_cache.py)."""
    folder.mkdir(parents=True, exist_ok=True)
    key = figure_cache.files_key(case, result)
    for name, write in ((RESULT_FILE, lambda path: write_csv(path, result)),
                        (PLOT_FILE, lambda path: plot_case(case, result, path))):
        path = folder / name
        if not figure_cache.is_current(path, key):
            figure_cache.forget(path)  # no key beside a half-written file
            if not figure_cache.fetch(path, key):
                write(path)
                figure_cache.store(path, key)
            figure_cache.remember(path, key)


def discard_case_files(folder: Path) -> None:
    """A case that produced no result keeps no result or plot of an earlier run."""
    for name in (RESULT_FILE, PLOT_FILE):
        figure_cache.forget(folder / name)


def allowed_error(tolerance, reference_range: float) -> float:
    """The largest |error| a bound set lets through, in the output's unit (inf: unchecked)."""
    limits = [tolerance.max_abs] if tolerance.max_abs is not None else []
    if tolerance.max_rel_range is not None:
        limits.append(tolerance.max_rel_range * reference_range)
    return min(limits, default=float("inf"))


def plot_case(case, result: np.ndarray, path: Path) -> None:
    """The inputs (top), then for every checked output: FMU and reference, and beneath it the
    error with the bound drawn, in the spirit of the thesis's Figures 2.11 and 2.13."""
    pyplot = load_pyplot()
    names = list(case.scenario.tolerances)
    columns = 2 if len(names) > 1 else 1
    rows = -(-len(names) // columns)
    figure = pyplot.figure(figsize=(6.5 * columns, 3.6 * rows + 1.6))
    grid = figure.add_gridspec(1 + 2 * rows, columns, height_ratios=[1.1] + [2, 1] * rows)
    inputs = figure.add_subplot(grid[0, :])
    if case.scenario.loop is None:
        _plot_inputs(inputs, case)
    else:
        _plot_setpoints(inputs, case, result)
    ref = case.reference.data
    t = np.asarray(result["time"], dtype=float)
    bounds = case.bounds
    for i, name in enumerate(names):
        top = figure.add_subplot(grid[1 + 2 * (i // columns), i % columns], sharex=inputs)
        bottom = figure.add_subplot(grid[2 + 2 * (i // columns), i % columns], sharex=inputs)
        unit, factor = plot_unit(unit_of(case, name))
        y = np.asarray(result[name], dtype=float)
        top.plot(ref["time"], factor * ref[name], color="0.6", linewidth=3, label="reference")
        top.plot(t, factor * y, color="C0", linewidth=1, label=case.fmu.label)
        top.set_ylabel(f"{name} [{unit}]")
        top.grid(True, alpha=0.3)
        top.tick_params(labelbottom=False)  # the error panel beneath shares and labels its time axis
        bottom.plot(t, factor * (y - reference_at(t, ref["time"], ref[name])), color="C3", linewidth=1,
                    label="error (FMU - reference)")
        bound = allowed_error(bounds[name], float(np.ptp(ref[name])))
        if np.isfinite(bound):
            for sign in (1, -1):
                bottom.axhline(sign * factor * bound, color="k", linestyle="--", linewidth=0.8,
                               label=f"bound ({case.profile})" if sign > 0 else None)
        bottom.set_ylabel(f"error [{unit}]")
        bottom.grid(True, alpha=0.3)
        if i >= len(names) - columns:
            bottom.set_xlabel("time [s]")
    handles = [h for ax in (top, bottom) for h in ax.get_legend_handles_labels()[0]]
    labels = [lab for ax in (top, bottom) for lab in ax.get_legend_handles_labels()[1]]
    # wrapped to the figure's width (about 13 characters per inch at this size)
    title = textwrap.wrap(f"{case.id}: {case.scenario.description}", int(13 * figure.get_figwidth()))
    figure.suptitle("\n".join(title), fontsize="medium", y=1 - 0.1 / figure.get_figheight())
    # one legend for all panels, under the title: a legend inside a panel hides its data
    figure.legend(handles, labels, loc="upper center", ncol=4, fontsize="small", frameon=False,
                  bbox_to_anchor=(0.5, 1 - (0.15 + 0.2 * len(title)) / figure.get_figheight()))
    # fixed margins (tight_layout would draw the whole figure once more); inches from the top
    # for the title lines and the legend
    height = figure.get_figheight()
    figure.subplots_adjust(left=0.1, right=0.98, bottom=0.55 / height,
                           top=1 - (0.6 + 0.2 * len(title)) / height, wspace=0.3, hspace=0.35)
    figure.savefig(path, dpi=80)
    pyplot.close(figure)


def _plot_inputs(axis, case) -> None:
    """The input signals as the FMU holds them: piecewise constant from each edge on."""
    signals = case.scenario.inputs_of(case.model)
    table = input_table(signals, case.scenario.grid)
    interface = MODELS[case.model].interface
    for j, signal in enumerate(signals):
        unit = interface[signal.name].unit if signal.name in interface else ""
        # dashed after the first: equal inputs (the AMM's two torques) stay both visible
        axis.plot(table["time"], table[signal.name], color=f"C{j + 2}", linewidth=1.2,
                  linestyle="-" if j == 0 else "--", label=f"input {signal.name} [{unit}]")
    axis.set_ylabel("inputs")
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize="small", frameon=False, loc="upper right")


def _plot_setpoints(axis, case, result: np.ndarray) -> None:
    """A closed loop's top panel: each joint's set-point with the hub angle's response."""
    from ..closed_loop import law_of
    _, factor = plot_unit("rad")
    ref = case.reference.data
    for j, joint in enumerate(law_of(case.scenario.loop.controller).joints):
        theta = joint.measurement("theta")
        color = ("C2", "C4")[j]  # not C0/C3, the FMU's and the error's colours below
        axis.step(ref["time"], factor * ref[joint.reference_output], where="post", color=color,
                  linestyle="--", linewidth=1.2, label=f"set-point {joint.reference_output} [deg]")
        axis.plot(result["time"], factor * np.asarray(result[theta], dtype=float), color=color,
                  linewidth=1.2, label=f"response {theta} [deg]")
    axis.set_ylabel("set-point, response")
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize="small", frameon=False, loc="lower right")


def loop_metrics_table(results) -> str:
    """The closed-loop metrics of every closed-loop case: run and reference, per joint."""
    from ..closed_loop import COLUMNS
    rows = [("case", "joint", "of") + tuple(f"{heading}" + (f" [{unit}]" if unit else "")
                                           for _, heading, unit, _ in COLUMNS)]
    for r in results:
        for run, reference in r.loop_metrics:
            for label, metrics in (("FMU", run), ("reference", reference)):
                rows.append((r.case.id, metrics.joint, label) + tuple(
                    fmt.format(getattr(metrics, field)) for field, _, _, fmt in COLUMNS))
    return _format(rows) if len(rows) > 1 else ""


def worst_text(result) -> str:
    worst = result.worst()
    if worst is None:
        return "-"
    return f"{worst.name}: {result.margins()[worst.name]:.3g}"


def summary_table(results) -> str:
    rows = [("case", "result", "profile", "worst margin (error / bound)", "wall time")]
    rows += [(r.case.id, r.status.upper(), r.case.profile, worst_text(r), f"{r.wall_time:.2f} s")
             for r in results]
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
    """The thesis's Table 2.3: for every reference file that several FMUs ran against, one row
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


# ---- index.html of a validation run --------------------------------------------------------

MARGIN_DECADES = 6  # the margin bar spans 1e-6 .. 1 of the bound on a log scale


def margin_bar(margin: float) -> str:
    """A small bar for error / bound on a log scale (1e-6 empty, 1 full); red past the bound."""
    if not np.isfinite(margin) or margin > 1:
        return '<span class="track"><span class="bar over" style="width:60px"></span></span>'
    fill = 0.0 if margin <= 0 else min(1.0, max(0.0, (np.log10(margin) + MARGIN_DECADES) / MARGIN_DECADES))
    return f'<span class="track"><span class="bar" style="width:{60 * fill:.0f}px"></span></span>'


def _margin_cell(margin: float) -> str:
    return f'<span class="num">{margin:.2g}</span> {margin_bar(margin)}'


def variant_of(case) -> str:
    """The column of the matrix: the dist folder with the FMI version and interface
    ("native FMI 2.0 ME"; the model is the row's), else the FMU's label."""
    folder, slash, rest = case.fmu.label.partition("/")
    if not slash:
        return case.fmu.label
    interface = rest.partition(" ")[2]
    return f"{folder} {interface}" if interface else folder


def _matrix(results) -> str:
    scenarios = list(dict.fromkeys(r.case.scenario.name for r in results))
    variants = list(dict.fromkeys(variant_of(r.case) for r in results))
    cells = {(r.case.scenario.name, variant_of(r.case)): r for r in results}
    head = "".join(f"<th>{html.escape(v)}</th>" for v in variants)
    rows = []
    for scenario in scenarios:
        row = [f"<th>{html.escape(scenario)}</th>"]
        for variant in variants:
            r = cells.get((scenario, variant))
            if r is None:
                row.append("<td>-</td>")
                continue
            worst = r.worst()
            margin = _margin_cell(r.margins()[worst.name]) + f" <small>{html.escape(worst.name)}</small>" if worst else ""
            row.append(f'<td><a class="{r.status}" href="#{html.escape(r.case.slug)}">{r.status.upper()}</a> '
                       f"{margin}</td>")
        rows.append("<tr>" + "".join(row) + "</tr>")
    return (f"<table>\n<tr><th>case \\ variant</th>{head}</tr>\n" + "\n".join(rows) + "\n</table>\n"
            "<p><small>Number: the worst output's margin, its error divided by its bound (below 1 passes). "
            "Bar: the margin on a log scale from 1e-6 (empty) to 1 (full); red: past the bound.</small></p>")


VALIDATION_LEGEND = (
    ("max |error|", "largest |FMU - reference| over the communication points, in the output's unit; "
     "\"at t\" is the time where it occurs"),
    ("rel", "max |error| divided by the reference's range (max - min) over the run"),
    ("L1", "sum over the communication points of |error|, the norm of the thesis's Table 2.3, in the output's unit"),
    ("RMS", "square root of the mean squared error, in the output's unit"),
    ("tube", "fraction of samples outside fmpy's validate_signal tube (a band of 10 % of the signal's range "
     "around the reference, widened in time near steep changes)"),
    ("margin", "error / bound: the largest over the bounds the profile checks (max |error|, rel, tube); "
     "below 1 passes"),
    ("strict / engineering", "the two bound sets of each scenario: strict (our FMUs, exact to rounding) and "
     "engineering (what the thesis's printed data can resolve; any other FMU of the same plant)"),
)


def write_index(results, report: Path, title: str = "flexlink validation") -> Path:
    """index.html with relative links only, so a browser shows it from the file system."""
    passed = sum(r.passed for r in results)
    profiles = ", ".join(sorted({r.case.profile for r in results}))
    legend = "".join(f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>" for k, v in VALIDATION_LEGEND)
    body = (f"<p>{passed} of {len(results)} cases passed; bounds: {html.escape(profiles)} profile. "
            "Errors are FMU minus reference, each in its output's SI unit; plots show angles in degrees.</p>\n"
            f"{_matrix(results)}\n<h2>Metrics</h2>\n<dl class=\"legend\">{legend}</dl>\n"
            + "\n".join(_case_section(r, report) for r in results))
    path = report / "index.html"
    path.write_text(html_page(title, body))
    return path


def _relative(result, report: Path, name: str) -> str | None:
    """The link to a case file; None when it is missing or empty (an empty log links nowhere)."""
    if result.folder is None or not (result.folder / name).exists() or (result.folder / name).stat().st_size == 0:
        return None
    return (result.folder / name).relative_to(report).as_posix()


def _bound_text(tolerance, unit: str) -> str:
    parts = [f"|error| <= {tolerance.max_abs:g} {unit}"] if tolerance.max_abs is not None else []
    if tolerance.max_rel_range is not None:
        parts.append(f"rel <= {tolerance.max_rel_range:g}")
    parts.append(f"tube <= {tolerance.max_tube_fraction:.0%}")
    return ", ".join(parts)


def _case_section(r, report) -> str:
    bounds = r.case.bounds
    margins = r.margins()
    header = ["output", "unit", "bound", "max |error|", "at t [s]", "rel", "L1", "RMS", "tube", "margin", ""]
    rows = []
    for m in r.outputs:
        unit = unit_of(r.case, m.name)
        cells = [m.name, unit, _bound_text(bounds[m.name], unit), f"{m.max_abs:.3g}", f"{m.time_of_max:g}",
                 f"{m.max_rel_range:.2g}", f"{m.l1:.3g}", f"{m.rms:.3g}", f"{m.tube_fraction:.1%}"]
        rows.append("<tr>" + "".join(f'<td{" class=num" if 3 <= i else ""}>{html.escape(c)}</td>'
                                     for i, c in enumerate(cells))
                    + f"<td>{_margin_cell(margins[m.name])}</td>"
                    + f'<td class="{"pass" if m.passed else "fail"}">{"pass" if m.passed else "FAIL"}</td></tr>')
    table = ("<table>\n<tr>" + "".join(f"<th>{h}</th>" for h in header) + "</tr>\n" + "\n".join(rows)
             + "\n</table>") if rows else ""
    links = [f'<a href="{link}">{label}</a>' for label, name in (("plot", PLOT_FILE), ("csv", RESULT_FILE),
             ("FMU log", LOG_FILE)) if (link := _relative(r, report, name))]
    message = f"<pre>{html.escape(r.message)}\n{html.escape(r.log)}</pre>" if not r.passed else ""
    plot = _relative(r, report, PLOT_FILE)
    image = f'<img src="{plot}" alt="{html.escape(r.case.id)}: FMU against reference">' if plot else ""
    reasoning = r.case.scenario.engineering_reasoning if r.case.profile == "engineering" else ""
    why = f"<p><small>Why these bounds: {html.escape(reasoning)}</small></p>" if reasoning else ""
    return (f'<h2 id="{html.escape(r.case.slug)}" class="{r.status}">{html.escape(r.case.id)}: {r.status.upper()}</h2>\n'
            f"<p>{html.escape(r.case.scenario.description)} Profile: {html.escape(r.case.profile)}; "
            f"wall time {r.wall_time:.2f} s. {' '.join(links)}</p>\n{why}{message}{table}\n"
            f"{_loop_section(r)}{image}")


def _loop_section(r) -> str:
    """A closed-loop case: its controller FMU and the closed-loop metrics, run and reference."""
    if not r.loop_metrics:
        return ""
    from ..closed_loop import COLUMNS
    loop = r.case.scenario.loop
    head = "".join(f"<th>{html.escape(h)}" + (f" [{u}]" if u else "") + "</th>" for _, h, u, _ in COLUMNS)
    rows = []
    for run, reference in r.loop_metrics:
        for label, m in (("FMU", run), ("reference", reference)):
            cells = "".join(f"<td class=num>{html.escape(fmt.format(getattr(m, f)))}</td>" for f, _, _, fmt in COLUMNS)
            rows.append(f"<tr><td>{html.escape(m.joint)}</td><td>{label}</td>{cells}</tr>")
    controller = html.escape(r.case.controller.label) if r.case.controller else html.escape(loop.controller)
    return (f"<p>Closed loop: plant {html.escape(r.case.fmu.label)} under controller {controller}; settling "
            f"band {loop.settling_band:.0%} of the move.</p>\n<table>\n<tr><th>joint</th><th>run</th>{head}</tr>\n"
            + "\n".join(rows) + "\n</table>\n")
