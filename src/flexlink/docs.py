"""The interface tables of docs/models.md, generated from the model interfaces.

`flexlink docs` rewrites the block between the markers below; a test fails when the page
and the interfaces disagree, so the tables never drift from what the FMUs expose.
"""
from __future__ import annotations

from pathlib import Path

from .catalog import MODELS
from .runtime.interface import ModelInterface, Variable

BEGIN = "<!-- begin generated: interface tables (flexlink docs) -->"
END = "<!-- end generated: interface tables -->"
CAUSALITY_ORDER = ("input", "output", "local", "parameter")


def _value(variable: Variable) -> str:
    if variable.start is None:
        return ""
    if variable.type == "Integer":
        return str(int(variable.start))
    return f"{variable.start:.6g}"


def _row(variable: Variable, scope: str = "") -> str:
    unit = variable.unit + (f" ({variable.display_unit})" if variable.display_unit else "")
    note = variable.description + scope + (f"; *{variable.provenance}*" if variable.provenance else "")
    return (f"| `{variable.name}` | {variable.value_reference} | {variable.causality} | {unit} "
            f"| {_value(variable)} | {note} |")


def interface_table(interface: ModelInterface) -> str:
    ordered = sorted(interface.variables,
                     key=lambda v: (CAUSALITY_ORDER.index(v.causality), v.value_reference))
    lines = [f"## `{interface.model_identifier}`: {interface.model_name}", "",
             interface.description, "",
             "| variable | value ref. | causality | unit (display) | default | description; "
             "*provenance* |", "|---|---|---|---|---|---|"]
    lines += [_row(v) for v in ordered]
    lines += [_row(v, "; native FMUs only (Model Exchange)") for v in interface.derivative_variables]
    return "\n".join(lines)


def generated_block() -> str:
    tables = "\n\n".join(interface_table(model.interface) for model in MODELS.values())
    return f"{BEGIN}\n{tables}\n{END}"


def update_page(page: Path) -> bool:
    """Rewrite the generated block; returns True when the file changed."""
    from .inputs.errors import InputError
    if not page.is_file():
        raise InputError(page, "not found: `flexlink docs` rewrites a page of the project's source "
                         "tree; run it in a checkout, or name the page with --page")
    text = page.read_text(encoding="utf-8")
    if BEGIN not in text or END not in text:
        raise InputError(page, f"has no generated block (the lines {BEGIN} and {END})")
    start, end = text.index(BEGIN), text.index(END) + len(END)
    updated = text[:start] + generated_block() + text[end:]
    if updated != text:
        page.write_text(updated)
    return updated != text
