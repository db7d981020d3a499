"""The test cache (tests/fmu_cache.py) holds what a build of the current sources gives: one
FMU of each kind and the C host, built for real, equal the cached ones (the native FMUs, FMI
2.0 and 3.0: test_wheel.py's builds by the installed package). This also proves the
builds reproducible (same sources, same bytes), and that the cache's digest covers what the
builders read. Also: the test modules share fixtures and helpers only through conftest.py and
support modules."""
from __future__ import annotations

import ast
import inspect
import subprocess
import zipfile
from pathlib import Path

import pytest

from fmu_cache import builder_files

from flexlink.build.python_fmu import build_python_fmu
from flexlink.catalog import MODELS
from flexlink.sweep.fast import RUNNER_SOURCE
from flexlink.build.native import build_native_fmu
from c_host import compile_host
from flexlink.paths import CHECKOUT

MODEL = "flexlink_slfm"


def members(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def test_a_fresh_pythonfmu_build_has_the_cached_contents(python_fmus, tmp_path):
    """pythonfmu stamps its zip entries with the build time: the entries are compared (the
    modelDescription's GUID among them: it is a hash of the sources)."""
    assert members(build_python_fmu(MODEL, tmp_path)) == members(python_fmus[MODEL])


@pytest.mark.slow  # compiles the host
def test_a_fresh_host_is_the_cached_host(host, tmp_path):
    assert compile_host(tmp_path / "host").read_bytes() == host.read_bytes()


def test_the_digest_covers_the_builders_sources_and_templates():
    covered = set(builder_files())
    builders = {Path(inspect.getsourcefile(f)) for f in (build_python_fmu, build_native_fmu)}
    models = {Path(inspect.getsourcefile(MODELS[m])) for m in MODELS}
    # the C sources of the FMUs and the host, and the slave template, wherever they live
    tracked = subprocess.run(["git", "ls-files", "--", "src", "native", "fmus", "dev"], cwd=CHECKOUT,
                             capture_output=True, text=True, check=True).stdout.split()
    c_sources_and_templates = {CHECKOUT / name for name in tracked if name.endswith((".c", ".h", ".in"))}
    # the sweep's batch runner is compiled by each sweep process, never cached here
    c_sources_and_templates.discard(RUNNER_SOURCE)
    assert any(p.suffix == ".in" for p in c_sources_and_templates)
    assert builders | models | c_sources_and_templates <= covered


def test_no_test_module_imports_another():
    """Fixtures live in conftest.py and shared helpers in support modules, so each test
    module runs alone (and under any pytest worker)."""
    for path in (CHECKOUT / "tests").glob("*.py"):
        tree = ast.parse(path.read_text())
        imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
        imported |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
        assert not {name for name in imported if name.split(".")[0].startswith(("test_", "conftest"))}, path.name
