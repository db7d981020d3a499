"""What the validation and the sweep reports share: a self-contained HTML page, its tables,
and how plots show SI units."""
from __future__ import annotations

import html
import math

# SI unit -> (plot unit, factor): angles are shown in degrees, everything else in SI
PLOT_UNITS = {"rad": ("deg", 180.0 / math.pi), "rad/s": ("deg/s", 180.0 / math.pi)}

STYLE = """
body { font-family: sans-serif; margin: 2em; max-width: 1300px; }
table { border-collapse: collapse; margin: 0.5em 0 1em; }
td, th { border: 1px solid #ccc; padding: 3px 8px; vertical-align: top; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.pass, .ok { color: #060; font-weight: bold; } .fail, .error, .failed { color: #b00; font-weight: bold; }
img { max-width: 100%; } pre { white-space: pre-wrap; font-size: small; }
.plots { display: flex; flex-wrap: wrap; gap: 1em; align-items: flex-start; }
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


def load_pyplot():
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib import pyplot
    return pyplot
