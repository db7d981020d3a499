"""Build the pythonfmu FMUs (FMI 2.0 co-simulation) into dist/python/.

Each FMU gets the runtime package copied into its resources under a name of its own
(`<model_identifier>_rt`), so two flexlink FMUs never share a module in one process, and
the installed `flexlink` package is never needed at run time. The modelDescription is
replaced by ours (units, InitialUnknowns, deterministic GUID).
"""
from __future__ import annotations

import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

from pythonfmu import FmuBuilder

from ..catalog import MODELS
from ..runtime.slave import LOG_CATEGORIES
from .model_description import deterministic_guid, model_description

RUNTIME = Path(__file__).resolve().parents[1] / "runtime"
# the slave script of every pythonfmu FMU, filled in per model (see its docstring)
SLAVE_TEMPLATE = Path(__file__).resolve().with_name("slave.py.in")
REQUIREMENTS = "numpy\n"


def runtime_package_name(model_identifier: str) -> str:
    return f"{model_identifier}_rt"


def _stage_runtime(model_identifier: str, staging: Path, extra_modules=()) -> Path:
    package = staging / runtime_package_name(model_identifier)
    shutil.copytree(RUNTIME, package, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for module in extra_modules:
        shutil.copy2(module, package)
    return package


def _replace_model_description(fmu: Path, model_identifier: str, interface) -> None:
    with zipfile.ZipFile(fmu) as archive:
        entries = {name: archive.read(name) for name in sorted(archive.namelist())
                   if name != "modelDescription.xml"}
    sources = [entries[name] for name in entries if name.startswith("resources/")
               and name.endswith((".py", ".txt"))]
    xml = model_description(interface, "2.0", token=deterministic_guid(*sources),
                            model_identifier=model_identifier,
                            generation_tool="flexlink-fmu (pythonfmu 0.7.0 backend)",
                            needs_execution_tool=True, log_categories=LOG_CATEGORIES)
    temporary = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(temporary, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("modelDescription.xml", xml)
        for name, content in entries.items():
            archive.writestr(name, content)
    temporary.replace(fmu)


def _write_slave_script(model_identifier: str, model, staging: Path) -> Path:
    script = staging / "script" / f"{model_identifier}.py"
    script.parent.mkdir()
    script.write_text(SLAVE_TEMPLATE.read_text().format(
        model_identifier=model_identifier, runtime_package=runtime_package_name(model_identifier),
        model_module=model.__module__.rsplit(".", 1)[-1], model_class=model.__name__))
    return script


def build_python_fmu(model_identifier: str, out_dir: Path, model=None,
                     extra_runtime_modules=()) -> Path:
    """Build one pythonfmu FMU; returns its path.

    `model` defaults to the catalog's model of that identifier; a variant (the benchmark's
    empty model) passes its class and the module file(s) that define it, which are staged
    into the runtime package beside the shipped models.
    """
    model = model or MODELS[model_identifier]
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="flexlink_build_") as tmp:
        staging = Path(tmp)
        package = _stage_runtime(model_identifier, staging, extra_runtime_modules)
        script = _write_slave_script(model_identifier, model, staging)
        requirements = staging / "requirements.txt"
        requirements.write_text(REQUIREMENTS)
        sys.path.insert(0, str(staging))
        try:
            fmu = FmuBuilder.build_FMU(script, dest=out_dir / f"{model_identifier}.fmu",
                                       project_files=[package, requirements])
        finally:
            sys.path.remove(str(staging))
            for name in [n for n in sys.modules if n.split(".")[0] in
                         (package.name, script.stem)]:
                del sys.modules[name]
    _replace_model_description(Path(fmu), model_identifier, model.interface)
    return Path(fmu)
