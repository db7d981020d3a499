"""A closed-loop system read from an SSP 1.0 package, for a sweep: `systems = ["x.ssp"]`.

The package must hold one plant and one controller of this project (the closed-loop metrics
need the controller's set-point and joints), connected name to name as `flexlink build`
writes them (dist/ssp/); the values of their .ssv parameter bindings are the system's values.
SSP 1.0 carries no communication step: the plant's DefaultExperiment step is used (1 ms for
every plant here, the step the controllers' default gains were designed for). The archive is
checked like an FMU from outside before pyssp-standard reads it, and every value is checked
against the models' parameter rules.
"""
from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path

from ..inputs.errors import InputError
from ..inputs.fmu_archive import check_archive
from ..inputs.signals import Grid
from .loop_system import LoopSystem

_FOLDERS: list[str] = []   # the FMUs taken out of each package, removed when the process ends


def _folder() -> Path:
    if not _FOLDERS:
        atexit.register(lambda: [shutil.rmtree(f, ignore_errors=True) for f in _FOLDERS])
    _FOLDERS.append(tempfile.mkdtemp(prefix="flexlink_sweep_ssp_"))
    return Path(_FOLDERS[-1])


def read_ssp_system(path: Path, where: str) -> LoopSystem:
    path = Path(path)
    if not path.is_file():
        raise InputError(where, f"{str(path)!r} is not a file")
    check_archive(path, f"{where} ({path})", kind="SSP package")
    from pyssp_standard import SSP
    target = _folder()
    try:
        with SSP(path, mode="r") as ssp:
            root = Path(ssp.unpacked_path)
            with ssp.system_structure as ssd:
                system, experiment = ssd.system, ssd.default_experiment
                parts = {e.name: (_inside(root, e.source, where),
                                  [_inside(root, b.source, where) for b in (e.parameter_bindings or [])])
                         for e in system.elements}
                connections = [(c.start_element, c.start_connector, c.end_element, c.end_connector)
                               for c in system.connections]
            fmus = {name: Path(shutil.copy2(fmu, target / f"{name}-{fmu.name}")) for name, (fmu, _) in parts.items()}
            values = {name: _ssv_values(bindings, where) for name, (_, bindings) in parts.items()}
    except InputError:
        raise
    except Exception as error:  # pyssp-standard raises many kinds on a malformed package
        raise InputError(where, f"{path}: cannot read the SSP package: {type(error).__name__}: {error}") from None
    return _system(path, where, fmus, values, connections, experiment)


def _inside(root: Path, source: str | None, where: str) -> Path:
    """A component's or binding's file, which must lie inside the package."""
    candidate = (root / (source or "")).resolve()
    if root.resolve() not in candidate.parents or not candidate.is_file():
        raise InputError(where, f"the package names {source!r}, which is not a file inside it")
    return candidate


def _ssv_values(bindings: list[Path], where: str) -> dict[str, float]:
    from pyssp_standard import SSV
    values = {}
    for binding in bindings:
        with SSV(binding, mode="r") as ssv:
            for parameter in ssv.parameters:
                text = parameter["type_value"].parameter.get("value")
                try:
                    values[parameter["name"]] = float(text)
                except (TypeError, ValueError):
                    raise InputError(where, f"{binding.name}: {parameter['name']} = {text!r} is not a number") from None
    return values


def _identify(fmus: dict[str, Path], where: str) -> tuple[str, str, str, str]:
    """(plant component, plant model, controller component, controller identifier)."""
    from fmpy import read_model_description
    from ..catalog import CONTROLLERS, identifier_matches, our_model
    plants, controllers = [], []
    for name, fmu in fmus.items():
        check_archive(fmu, f"{where} ({name})")
        description = read_model_description(str(fmu))
        identifier = description.coSimulation.modelIdentifier if description.coSimulation else ""
        model = our_model(identifier, description.generationTool)
        controller = next((c for c in CONTROLLERS if identifier_matches(identifier, c)), None)
        if model:
            plants.append((name, model))
        elif controller and (description.generationTool or "").startswith("flexlink-fmu"):
            controllers.append((name, controller))
    if len(fmus) != 2 or len(plants) != 1 or len(controllers) != 1:
        raise InputError(where, "a closed-loop sweep needs a package of two components, one plant and "
                         "one controller of flexlink-fmu (the metrics need the controller's set-point); "
                         f"found {', '.join(fmus) or 'none'}")
    return (*plants[0], *controllers[0])


def _check_connections(connections, plant: str, controller: str, plant_model: str, law, where: str) -> None:
    from ..catalog import MODELS
    wanted = {(plant, n, controller, n) for n in law.measurements}
    wanted |= {(controller, v.name, plant, v.name) for v in MODELS[plant_model].interface.inputs}
    missing = wanted - set(connections)
    if missing:
        a, x, b, y = sorted(missing)[0]
        raise InputError(where, f"the package does not connect {a}.{x} to {b}.{y}; a closed-loop sweep "
                         "connects the plant and the controller name to name, as flexlink build does")


def _checked(values: dict[str, float], interface, where: str, part: str) -> dict[str, float]:
    for name, value in values.items():
        if name not in interface or interface[name].causality != "parameter":
            raise InputError(where, f"the {part}'s parameter set names {name!r}, which is not a parameter "
                             f"of {interface.model_identifier}")
        problem = interface[name].problem(value)
        if problem:
            raise InputError(where, f"the {part}'s {name} = {value!r} {problem}")
    return values


def _system(path, where, fmus, values, connections, experiment) -> LoopSystem:
    from ..catalog import CONTROLLERS, MODELS
    from ..closed_loop import DEFAULT_SETTLING_BAND, law_of
    plant, plant_model, controller, controller_id = _identify(fmus, where)
    _check_connections(connections, plant, controller, plant_model, law_of(controller_id), where)
    interface = MODELS[plant_model].interface
    start = float(experiment.start_time) if experiment and experiment.start_time is not None else 0.0
    stop = float(experiment.stop_time) if experiment and experiment.stop_time is not None else interface.default_stop_time
    step = interface.default_step_size
    if not (stop > start and round((stop - start) / step) >= 1):
        raise InputError(where, f"{path}: the default experiment [{start!r}, {stop!r}] holds no step of {step} s")
    controls = CONTROLLERS[controller_id].interface
    return LoopSystem(path.name, path, plant_model, controller_id,
                      _checked(values[plant], interface, where, "plant"),
                      {**controls.defaults(), **_checked(values[controller], controls, where, "controller")},
                      Grid(start, stop, step), DEFAULT_SETTLING_BAND, fmus[plant], fmus[controller])
