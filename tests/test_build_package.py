"""The build package's structure and the sweep's FMU: the import graph of src/flexlink has no
circle, the sweep reads of the harness only its case and reference loaders, no module imports
another's private name; loading a sweep spec compiles nothing; a sweep reuses an FMU of
dist/ built from the same sources and builds this machine's binary alone when the sources
changed."""
from __future__ import annotations

import ast
import shutil
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

import flexlink.build.native
import flexlink.build.toolchain
from flexlink.build import sweep_fmu
from flexlink.paths import CHECKOUT
from flexlink.sweep.spec import load_spec

PACKAGE = CHECKOUT / "src" / "flexlink"
MODEL = "flexlink_slfm"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path, modules: set[str]) -> set[str]:
    """The flexlink modules one file imports, at module level or inside a function."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package.rsplit(".", node.level - 1)[0] if node.level else ""
            stem = ".".join(filter(None, [base, node.module]))
            # `from . import x` imports the module x; `from .m import x` the module m (or m.x)
            targets = ([stem] if node.module else []) + [f"{stem}.{alias.name}" for alias in node.names]
        else:
            continue
        found |= {t for t in targets if t in modules}
    return found - {name}


def test_the_flexlink_package_has_no_import_circle():
    files = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {name: imported_modules(path, set(files)) for name, path in files.items()}
    assert len(graph) > 30 and graph["flexlink.build.native"] >= {"flexlink.catalog", "flexlink.build.toolchain"}
    assert graph["flexlink.closed_loop"] == set()  # read by the harness and the sweep, it reads neither

    def circle_from(start, path):
        for nxt in sorted(graph[path[-1]]):
            if nxt == start:
                return path + [nxt]
            if nxt not in path and nxt > start:  # each circle found once, from its smallest module
                found = circle_from(start, path + [nxt])
                if found:
                    return found
        return None

    circles = [c for c in (circle_from(name, [name]) for name in sorted(graph)) if c]
    assert not circles, " -> ".join(circles[0])


def test_the_sweep_imports_only_the_case_and_reference_loaders_of_the_harness():
    files = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    sweep = {name: imported_modules(path, set(files)) for name, path in files.items()
             if name.startswith("flexlink.sweep")}
    of_harness = {name: {m for m in imports if m.startswith("flexlink.harness")} for name, imports in sweep.items()}
    assert len(sweep) > 10 and of_harness["flexlink.sweep.spec"] == {"flexlink.harness.scenario", "flexlink.harness.refdata"}
    beyond = {name: sorted(m) for name, m in of_harness.items()
              if m - {"flexlink.harness.scenario", "flexlink.harness.refdata"}}
    assert not beyond


def test_no_module_imports_a_private_name_of_another():
    """`from m import _name` anywhere in the code, the tests, the benchmarks and dev/."""
    private = []
    for folder in ("src/flexlink", "tests", "bench", "dev"):
        for path in sorted((CHECKOUT / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom):
                    private += [f"{path.relative_to(CHECKOUT)}:{node.lineno} {alias.name}" for alias in node.names
                                if alias.name.startswith("_") and not alias.name.startswith("__")]
    assert not private


@pytest.fixture
def no_compiler(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("compiled")
    monkeypatch.setattr(flexlink.build.native, "compile_native", refuse)
    monkeypatch.setattr(flexlink.build.native, "compile_universal", refuse)


def test_loading_a_spec_builds_nothing(no_compiler, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = load_spec(CHECKOUT / "examples" / "sweeps" / "slfm_stiffness_damping.toml")
    assert spec.fmu.model == MODEL and spec.fmu.path is None
    assert not list(tmp_path.iterdir())


def test_a_sweep_reuses_the_dist_fmu_of_the_same_sources(native_fmus, no_compiler, tmp_path):
    dist = tmp_path / "dist"
    (dist / "native").mkdir(parents=True)
    shutil.copy(native_fmus[MODEL], dist / "native")
    assert sweep_fmu(MODEL, "native", tmp_path / "scratch", dist) == dist / "native" / native_fmus[MODEL].name


@pytest.mark.slow  # compiles
def test_a_changed_source_rebuilds_for_this_machine_only(native_fmus, tmp_path, monkeypatch):
    dist = tmp_path / "dist"
    (dist / "native").mkdir(parents=True)
    shutil.copy(native_fmus[MODEL], dist / "native")
    models = tmp_path / "models"
    shutil.copytree(flexlink.build.native.MODELS_DIR, models)
    (models / "slfm.c").write_text((models / "slfm.c").read_text() + "\n/* a changed source */\n")
    monkeypatch.setattr(flexlink.build.native, "MODELS_DIR", models)
    fmu = sweep_fmu(MODEL, "native", tmp_path / "scratch", dist)
    assert fmu.parent == tmp_path / "scratch"
    assert read_model_description(str(fmu)).guid != read_model_description(str(native_fmus[MODEL])).guid
    binaries = [n for n in zipfile.ZipFile(fmu).namelist() if n.startswith("binaries/")]
    assert binaries == [f"binaries/linux64/{fmu.stem}.so"]
    assert flexlink.build.toolchain.host_target() == "x86_64-linux"  # this machine, as the test assumes
