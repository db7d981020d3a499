"""Helpers for the tests that run the C test host or inspect built binaries: running the host
(under valgrind, Wine or QEMU), reading its output table, and reading a binary's exports
with the LLVM tools."""
from __future__ import annotations

import re
import subprocess
import tempfile

import numpy as np
from fmpy import read_model_description

from flexlink.catalog import MODELS
from flexlink.build.native import FMI_HEADERS
from c_host import HostScenario

VALGRIND = ["valgrind", "--quiet", "--error-exitcode=1", "--leak-check=full",
            "--errors-for-leak-kinds=definite,indirect"]
FMI_OK, FMI_ERROR = 0, 3
REPLAYS = ["# rollback to the saved state replays bit for bit",
           "# the deserialised state replays bit for bit",
           "# a reset replays bit for bit"]
AARCH64_SYSROOT = "/usr/aarch64-linux-gnu"  # Debian's libc6-arm64-cross
# The Mach-O linker (zig's) defines these two in every dylib and exports them; they are the
# image's own header and DSO handle, not code, and it ignores -exported_symbols_list.
MACHO_LINKER_SYMBOLS = {"__mh_dylib_header", "___dso_handle"}


def run(command, timeout=300, **kwargs) -> str:
    """The command's stdout; its stderr in the message if it fails.

    Both go to files, not pipes: a Wine program's wineserver and services inherit its
    streams and keep them open until the server exits, seconds after the last Wine process,
    and a reader of a pipe would wait for that (2 s of every Wine run)."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        result = subprocess.run(command, stdout=out, stderr=err, text=True, timeout=timeout, **kwargs)
        out.seek(0)
        err.seek(0)
        assert result.returncode == 0, err.read()[-3000:]
        return out.read()


def run_host(host, scenario: HostScenario, mode: str, folder) -> str:
    """The host's stdout for one scenario and mode, run under valgrind memcheck."""
    path = scenario.write(folder / f"{mode}.txt")
    return run(VALGRIND + [str(host), str(path), mode], timeout=600)


def table(stdout: str, model: str):
    """The host's CSV (time, then every output) as times and outputs by name."""
    lines = stdout.splitlines()
    assert [line for line in lines if line.startswith("#")] == REPLAYS
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]
                     if not line.startswith("#")])
    return rows[:, 0], {v.name: rows[:, 1 + k] for k, v in enumerate(MODELS[model].interface.outputs)}


def windows_path(path) -> str:
    return "Z:" + str(path).replace("/", "\\")  # Wine maps drive Z: to /


def header_functions(section: str) -> set[str]:
    """The fmi2 functions fmi2Functions.h declares in one section ("Common", "Model
    Exchange", "Co-Simulation"): the standard's list, read from the header fmpy ships."""
    text = (FMI_HEADERS / "fmi2Functions.h").read_text()
    declarations = text[text.index("FMI2_Export fmi2"):]  # the #defines above repeat the titles
    common, rest = declarations.split("Functions for FMI2 for Model Exchange", 1)
    model_exchange, co_simulation = rest.split("Functions for FMI2 for Co-Simulation", 1)
    body = {"Common": common, "Model Exchange": model_exchange, "Co-Simulation": co_simulation}[section]
    return set(re.findall(r"FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+);", body))


def expected_exports(fmu) -> set[str]:
    description = read_model_description(str(fmu))
    names = header_functions("Common")
    names |= header_functions("Co-Simulation") if description.coSimulation else set()
    names |= header_functions("Model Exchange") if description.modelExchange else set()
    return names


def llvm(tool: str, *args) -> str:
    return run([f"llvm-{tool}", *args])


def mach_header(dylib, arch: str) -> list[str]:
    """cputype, filetype and flags of one slice's Mach header."""
    lines = llvm("objdump", "--macho", "--private-header", f"--arch={arch}", str(dylib)).splitlines()
    fields = lines[lines.index(next(l for l in lines if l.strip().startswith("magic"))) + 1].split()
    return [fields[1], fields[4], *fields[7:]]


def exports(binary, platform: str) -> set[str]:
    """The functions an ELF (platform "linux64") or PE binary exports."""
    if platform == "linux64":
        symbols = llvm("nm", "--dynamic", "--defined-only", "--extern-only", str(binary))
        return {line.split()[-1] for line in symbols.splitlines() if line.strip()}
    table_text = llvm("objdump", "-p", str(binary)).split("Export Table:", 1)[1].split("\n\n", 1)[0]
    return set(re.findall(r"^\s+\d+\s+0x[0-9a-f]+\s+(\w+)$", table_text, re.M))
