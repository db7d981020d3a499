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
