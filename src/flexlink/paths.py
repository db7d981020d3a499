"""Where the package finds its data: the C sources and the scenarios.

In a checkout they are the top-level folders `native/` and `harness/`. A wheel or
sdist carries the same files as package data under `flexlink/data/` (setuptools maps the
folders there at build time, see pyproject.toml), so an installed `flexlink` needs no
checkout. The installed copy wins when it exists; an editable install has none and reads
the checkout.
"""
from __future__ import annotations

from pathlib import Path

INSTALLED = Path(__file__).resolve().parent / "data"
CHECKOUT = Path(__file__).resolve().parents[2]


def _data(name: str) -> Path:
    installed = INSTALLED / name
    return installed if installed.is_dir() else CHECKOUT / name


NATIVE = _data("native")
HARNESS = _data("harness")


def is_installed_data(path: Path) -> bool:
    """True for a path inside the installed package data (read-only for the user)."""
    return Path(path).resolve().is_relative_to(INSTALLED)
