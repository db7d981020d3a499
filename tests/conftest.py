"""Shared fixtures: the FMUs are built once per test session into a temporary folder, so the
tests never depend on (or overwrite) dist/."""
from __future__ import annotations

from pathlib import Path

import pytest

from flexlink.build import build_python_fmu
from flexlink.catalog import MODELS
from flexlink.native import build_native_fmu


@pytest.fixture(scope="session")
def python_fmus(tmp_path_factory) -> dict[str, Path]:
    """model identifier -> path of a freshly built pythonfmu FMU."""
    out = tmp_path_factory.mktemp("dist") / "python"
    return {model: build_python_fmu(model, out) for model in MODELS}


@pytest.fixture(scope="session")
def native_fmus(tmp_path_factory) -> dict[str, Path]:
    """model identifier -> path of a freshly built native (C) FMU."""
    out = tmp_path_factory.mktemp("dist") / "native"
    return {model: build_native_fmu(model, out) for model in MODELS}
