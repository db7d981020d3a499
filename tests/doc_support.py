"""Reading the pages a user reads, for the tests that check them against the code."""
from __future__ import annotations

import re

from flexlink.paths import CHECKOUT

DOCS = CHECKOUT / "docs"
NUMBER_WORDS = {3: "Three", 5: "Five", 6: "Six", 9: "Nine", 10: "Ten", 12: "Twelve"}


def page(name: str) -> str:
    """A page of the checkout (README.md, docs/...) with its line breaks and runs of spaces
    as single spaces, so a quoted sentence is found wherever it wraps."""
    return " ".join((CHECKOUT / name).read_text().split())


def table_rows(text: str, first_cell: str) -> list[list[str]]:
    """The cells of every Markdown table row whose first cell matches `first_cell`."""
    return [[cell.strip() for cell in line.strip().strip("|").split("|")] for line in text.splitlines()
            if re.match(rf"\|\s*{first_cell}\s*\|", line)]
