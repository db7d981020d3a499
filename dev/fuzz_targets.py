"""The FMUs under fuzz: one `Target` per model and variant, sharing one driver process per
variant, and `run` to fuzz a target with given hypothesis settings (the CI test and the
long campaign, dev/fuzz_campaign.py, both call it)."""
from __future__ import annotations

import hashlib
import inspect
from dataclasses import dataclass, field
from pathlib import Path

import fmpy
from hypothesis import HealthCheck, settings
from hypothesis.stateful import run_state_machine_as_test

from flexlink.catalog import MODELS
from flexlink.runtime.interface import ModelInterface
from flexlink.runtime.model import LinearModel
from fuzz_machine import F, FOREIGN_STATE, FmiSequences, Recorded, Snapshot, hexf
from fuzz_oracle import OK, Phase, PythonRules, Rules
from fuzz_process import SANITIZE, Driver, Library, compile_driver, compile_sanitized_fmu, fmpy_driver, native_driver
from fuzz_values import crc_position

# Another valid parameter set per model, for the blob "from an instance with other
# parameters" (for the AMM also another number of modes, so its layout of modes differs).
DONOR_PARAMETERS = {
    "flexlink_slfm": {"link_stiffness": 1.2, "gear_ratio": 60.0},
    "flexlink_tlfm_decoupled": {"shoulder_hub_acc_per_hub_rate": -70.0},
    "flexlink_tlfm_amm": {"modes_link1": 1, "payload_mass": 0.2},
}


@dataclass
class Target:
    name: str
    model: str
    driver: Driver
    library: int
    rules: Rules
    foreign_blobs: list = field(default_factory=list)
    sequences: int = 0
    accepted_mutations: int = 0
    _crc: dict = field(default_factory=dict)

    @property
    def interface(self) -> ModelInterface:
        return MODELS[self.model].interface

    @property
    def model_class(self):
        return MODELS[self.model]

    @property
    def linear(self) -> bool:
        return issubclass(self.model_class, LinearModel)

    @property
    def donor_parameters(self) -> dict:
        return DONOR_PARAMETERS[self.model]

    def crc_position(self, blob: bytes):
        if len(blob) not in self._crc:
            self._crc[len(blob)] = crc_position(blob)
        return self._crc[len(blob)]


def native_targets(fmus: dict[str, Path], folder: Path, timeout: float = 60.0, cache=None) -> dict[str, Target]:
    """Every native FMU rebuilt from its sources with the sanitizers, in one driver. With a
    test cache (tests/fmu_cache.py) the sanitized builds are kept there, under the
    compile commands (the cache's digest covers the FMUs' sources and the driver's)."""
    models = sorted(fmus)
    if cache is None:
        libraries = [Library(*compile_sanitized_fmu(fmus[m], folder / m)) for m in models]
        driver_binary = compile_driver(folder / "fuzz_driver")
    else:
        commands = inspect.getsource(compile_sanitized_fmu) + inspect.getsource(compile_driver) + " ".join(SANITIZE)
        flags = hashlib.sha256(commands.encode()).hexdigest()[:12]
        libraries = [Library(cache.get(f"sanitized-{m}-{flags}", lambda out, m=m: compile_sanitized_fmu(fmus[m], out)[0]),
                             fmpy.read_model_description(str(fmus[m])).guid) for m in models]
        driver_binary = cache.get(f"fuzz-driver-{flags}", lambda out: compile_driver(out / "fuzz_driver"))
    driver = native_driver(driver_binary, libraries, timeout)
    targets = {m: Target(f"{m} (native, sanitized)", m, driver, i, Rules()) for i, m in enumerate(models)}
    attach_foreign_blobs(targets)
    return targets


def python_targets(fmus: dict[str, Path], timeout: float = 120.0) -> dict[str, Target]:
    """Every pythonfmu FMU, through fmpy, in one driver process."""
    import fmpy
    models = sorted(fmus)
    libraries = [Library(fmus[m], fmpy.read_model_description(str(fmus[m])).guid) for m in models]
    driver = fmpy_driver(libraries, timeout)
    targets = {m: Target(f"{m} (pythonfmu, fmpy)", m, driver, i, PythonRules()) for i, m in enumerate(models)}
    attach_foreign_blobs(targets)
    return targets


def attach_foreign_blobs(targets: dict[str, Target]):
    """A serialised stepping state of every model, offered to the others."""
    blobs = {}
    for model, target in targets.items():
        driver = target.driver
        driver.begin()
        driver.call(f"inst {F} {target.library} foreign 0")
        for line in (f"setup {F} 0 0 0x0p+0 0 0", f"enter {F}", f"exit {F}", f"dostep {F} 0x0p+0 {hexf(0.01)} 0",
                     f"getstate {F} {FOREIGN_STATE}"):
            if driver.call(line).status != OK:
                raise RuntimeError(f"{model}: {line} failed while making a foreign state")
        size = int(driver.call(f"sersize {F} {FOREIGN_STATE}").fields[0])
        blobs[model] = bytes.fromhex(driver.call(f"serialize {F} {FOREIGN_STATE} {size}").fields[0])
        driver.call(f"freestate {F} {FOREIGN_STATE}")
        driver.call(f"free {F}")
    for model, target in targets.items():
        empty = Snapshot([], [], None)
        target.foreign_blobs = [(blob, Recorded(empty, Phase.STEPPING, 0.01, False, {}, origin="foreign"))
                                for other, blob in blobs.items() if other != model]


def machine_for(target: Target):
    return type(f"Fuzz_{target.model}", (FmiSequences,), {"target": target})


def run(target: Target, max_examples: int, steps: int, derandomize: bool):
    """Fuzzes `target`; raises the first finding (shrunk, with its driver commands).
    `derandomize` makes the examples a fixed function of the code (the CI run)."""
    config = settings(max_examples=max_examples, stateful_step_count=steps, deadline=None, database=None,
                      derandomize=derandomize, print_blob=False, report_multiple_bugs=False, suppress_health_check=list(HealthCheck))
    run_state_machine_as_test(machine_for(target), settings=config)
