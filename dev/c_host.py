"""The C test host (dev/host/host.c) and the fuzz driver (dev/host/fuzz_driver.c): the
tests and the benchmarks drive FMUs through them. A development tool, not part of the
package: the wheel does not ship dev/.
"""
from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import fmpy

from flexlink.build.native import FMI_HEADERS, fmi3_binary, platform_binary
from flexlink.build.toolchain import compile_native

HOST_DIR = Path(__file__).resolve().parent / "host"
HOST_SOURCES = sorted(HOST_DIR.glob("host*.c"))  # host.c and its parts (host.h says which does what)
FUZZ_DRIVER_SOURCE = HOST_DIR / "fuzz_driver.c"


def compile_host(binary: Path, target: str = "x86_64-linux") -> Path:
    """The C host for `target`, with the same warnings-as-errors flags as the FMUs."""
    return compile_native(target, HOST_SOURCES, binary, [FMI_HEADERS], shared=False,
                          libraries=("dl", "m"))


def unpack(fmu: Path, folder: Path, platform: str | None = None) -> tuple[Path, str, str]:
    """Extract an FMU; returns (that platform's binary, GUID or instantiation token, model
    identifier). `platform` is an FMI 2.0 folder (default linux64) or, for an FMI 3.0 FMU,
    a platform tuple (default x86_64-linux)."""
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    description = fmpy.read_model_description(str(folder))
    identifier = description.coSimulation.modelIdentifier
    if description.fmiVersion.startswith("3"):
        binary = fmi3_binary(platform or "x86_64-linux", identifier)
        return folder / binary, description.instantiationToken, identifier
    return folder / platform_binary(platform or "linux64", identifier), description.guid, identifier


@dataclass
class HostScenario:
    """What the host does with one FMU, written as its scenario file (see host.c).

    `events` are (step index, value reference, value): the input holds that value from that
    communication point on."""

    library: Path
    guid: str
    step: float
    steps: int
    inputs: list[int]
    outputs: list[int]
    events: list[tuple[int, int, float]] = field(default_factory=list)
    parameters: dict[int, float] = field(default_factory=dict)
    integer_parameters: dict[int, int] = field(default_factory=dict)
    tolerance: float | None = None
    resources: str | None = None
    invalid: list[tuple[int, float]] = field(default_factory=list)
    fixed: list[int] = field(default_factory=list)
    foreign: tuple[Path, str] | None = None
    states: int | None = None  # Model Exchange: the length of the state vector

    def text(self) -> str:
        lines = [f"library {self.library}", f"guid {self.guid}", f"step {self.step!r}",
                 f"steps {self.steps}"]
        lines += [f"tolerance {self.tolerance!r}"] if self.tolerance else []
        lines += [f"resources {self.resources}"] if self.resources else []
        lines += [f"states {self.states}"] if self.states else []
        lines += [f"foreign {self.foreign[0]} {self.foreign[1]}"] if self.foreign else []
        lines += [f"param {vr} {value!r}" for vr, value in self.parameters.items()]
        lines += [f"iparam {vr} {int(value)}" for vr, value in self.integer_parameters.items()]
        lines += [f"input {vr}" for vr in self.inputs] + [f"output {vr}" for vr in self.outputs]
        lines += [f"at {k} {vr} {value!r}" for k, vr, value in self.events]
        lines += [f"invalid {vr} {value!r}" for vr, value in self.invalid]
        lines += [f"fixed {vr}" for vr in self.fixed]
        return "\n".join(lines) + "\n"

    def write(self, path: Path) -> Path:
        path.write_text(self.text())
        return path
