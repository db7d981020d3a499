"""Shared fixtures: the FMUs are built once per test session into a temporary folder, so the
tests never depend on (or overwrite) dist/."""
from __future__ import annotations

from pathlib import Path

import pytest

from flexlink.build.python_fmu import build_python_fmu
from flexlink.catalog import MODELS
from flexlink.build.native import build_native_fmu, build_native_fmu_fmi3
from c_host import compile_host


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


CROSS_COMPILED = "flexlink_tlfm_amm"


@pytest.fixture(scope="session")
def fmi3_fmus(tmp_path_factory) -> dict[str, Path]:
    """model identifier -> path of a freshly built FMI 3.0 native FMU. Only the AMM's carries
    every platform tuple (test_fmi3.py runs it on each); the others only x86_64-linux, which
    saves the test session about 50 s of cross-compiling."""
    out = tmp_path_factory.mktemp("dist") / "fmi3"
    return {model: build_native_fmu_fmi3(model, out, None if model == CROSS_COMPILED else ("x86_64-linux",))
            for model in MODELS}


@pytest.fixture(scope="session")
def host(tmp_path_factory) -> Path:
    """The C test host (dev/host/host.c) for this machine."""
    return compile_host(tmp_path_factory.mktemp("host") / "host")


@pytest.fixture
def open_fmu(python_fmus):
    """open_fmu(model, name) -> an FmuSession on that pythonfmu FMU; all closed after the test."""
    from fmi_session import FmuSession
    opened = []

    def open_(model: str, name: str = "instance") -> FmuSession:
        session = FmuSession(python_fmus[model], name)
        opened.append(session)
        return session

    yield open_
    for session in opened:
        session.close()
