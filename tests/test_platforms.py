"""The native FMUs on platforms this Linux x86-64 machine is not.

- win64: the C test host, compiled for Windows too, runs under Wine on each FMU's DLL through
  the harness's pulse scenario;
- Linux aarch64: the host and the FMU's binary, both compiled for aarch64, run under QEMU user
  emulation (this proves the C portable: endianness, `long` size, alignment; FMI 2.0 has no
  aarch64 platform folder, so this binary is not shipped in the FMI 2.0 FMUs);
- darwin64: no Mac is available, so the universal dylib is inspected, not run: both slices,
  exactly the fmi2 exports, nothing imported from outside libSystem.

Each run's outputs are compared with the harness reference (scipy, no FMU code) within the
harness bounds, and the host's rollback, deserialisation and reset replays must hold there too.
"""
from __future__ import annotations

import os
import re
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from pulse_cases import assert_matches_reference, pulse_scenario

from flexlink.catalog import MODELS
from flexlink.build.native import FMI_HEADERS, native_identifier, stage_sources
from c_host import compile_host, unpack
from flexlink.paths import CHECKOUT
from flexlink.build.toolchain import TARGETS, compile_native

REPLAYS = ["# rollback to the saved state replays bit for bit",
           "# the deserialised state replays bit for bit",
           "# a reset replays bit for bit"]
AARCH64_SYSROOT = "/usr/aarch64-linux-gnu"  # Debian's libc6-arm64-cross
# The Mach-O linker (zig's) defines these two in every dylib and exports them; they are the
# image's own header and DSO handle, not code, and it ignores -exported_symbols_list.
MACHO_LINKER_SYMBOLS = {"__mh_dylib_header", "___dso_handle"}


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


def table(stdout: str, model: str):
    """The host's CSV (time, then every output) as times and outputs by name."""
    lines = stdout.splitlines()
    assert [line for line in lines if line.startswith("#")] == REPLAYS
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]
                     if not line.startswith("#")])
    return rows[:, 0], {v.name: rows[:, 1 + k] for k, v in enumerate(MODELS[model].interface.outputs)}


def run(command, **kwargs) -> str:
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, **kwargs)
    assert result.returncode == 0, result.stderr[-3000:]
    return result.stdout


# --- win64 under Wine -----------------------------------------------------------------------

@pytest.fixture(scope="session")
def wine():
    """The environment of one Wine prefix, kept in build/ across sessions: creating it takes
    10-25 s, using it a second. The wineserver is stopped at the end."""
    env = {**os.environ, "WINEPREFIX": str(CHECKOUT / "build" / "wine-prefix"), "WINEDEBUG": "-all",
           "WINEDLLOVERRIDES": "mscoree,mshtml="}  # no Mono or Gecko installer on first start
    (CHECKOUT / "build").mkdir(exist_ok=True)  # a fresh clone has none; wine makes only the last level
    run(["wineboot", "--init"], env=env)
    yield env
    subprocess.run(["wineserver", "-k"], env=env, capture_output=True)


@pytest.fixture(scope="session")
def windows_host(tmp_path_factory):
    return compile_host(tmp_path_factory.mktemp("host-win64") / "host.exe", "x86_64-windows")


@pytest.fixture(scope="session")
def aarch64_host(tmp_path_factory):
    return compile_host(tmp_path_factory.mktemp("host-aarch64") / "host", "aarch64-linux")


def windows_path(path) -> str:
    return "Z:" + str(path).replace("/", "\\")  # Wine maps drive Z: to /


@pytest.mark.parametrize("model", sorted(MODELS))
def test_win64_dll_in_the_windows_host_under_wine(model, native_fmus, wine, windows_host, tmp_path):
    host = windows_host
    dll, guid, _ = unpack(native_fmus[model], tmp_path / "fmu", "win64")
    scenario = pulse_scenario(model, windows_path(dll), guid).write(tmp_path / "run.txt")
    times, outputs = table(run(["wine", str(host), windows_path(scenario), "run"], env=wine), model)
    assert_matches_reference(model, times, outputs)


# --- Linux aarch64 under QEMU ---------------------------------------------------------------

@pytest.mark.parametrize("model", sorted(MODELS))
def test_aarch64_linux_binary_in_the_aarch64_host_under_qemu(model, aarch64_host, tmp_path):
    host = aarch64_host
    sources = tmp_path / "sources"
    guid, c_files = stage_sources(model, sources)
    library = compile_native("aarch64-linux", [sources / c for c in c_files],
                             tmp_path / f"{native_identifier(model)}.so", [sources, FMI_HEADERS])
    assert run(["file", "-b", str(library)]).startswith("ELF 64-bit LSB shared object, ARM aarch64")
    scenario = pulse_scenario(model, library, guid).write(tmp_path / "run.txt")
    times, outputs = table(run(["qemu-aarch64", "-L", AARCH64_SYSROOT, str(host), str(scenario), "run"]),
                           model)
    assert_matches_reference(model, times, outputs)


# --- darwin64: built and inspected --------------------------------------------------------

def llvm(tool: str, *args) -> str:
    return run([f"llvm-{tool}", *args])


def mach_header(dylib, arch: str) -> list[str]:
    """cputype, filetype and flags of one slice's Mach header."""
    lines = llvm("objdump", "--macho", "--private-header", f"--arch={arch}", str(dylib)).splitlines()
    fields = lines[lines.index(next(l for l in lines if l.strip().startswith("magic"))) + 1].split()
    return [fields[1], fields[4], *fields[7:]]


@pytest.mark.parametrize("model", sorted(MODELS))
def test_darwin64_dylib_is_universal_and_exports_only_fmi2(model, native_fmus, tmp_path):
    dylib = unpack(native_fmus[model], tmp_path, "darwin64")[0]
    assert run(["file", "-b", str(dylib)]).startswith("Mach-O universal binary with 2 architectures")
    for arch, cputype in (("x86_64", "X86_64"), ("arm64", "ARM64")):
        cpu, filetype, *flags = mach_header(dylib, arch)
        assert (cpu, filetype) == (cputype, "DYLIB") and "TWOLEVEL" in flags
        trie = llvm("objdump", "--macho", "--exports-trie", f"--arch={arch}", str(dylib))
        exported = {line.split()[-1] for line in trie.splitlines() if line.startswith("0x")}
        assert {name.removeprefix("_") for name in exported - MACHO_LINKER_SYMBOLS} \
            == expected_exports(native_fmus[model])
        # two-level namespace: every undefined symbol is bound to one library, libSystem
        used = llvm("objdump", "--macho", "--dylibs-used", f"--arch={arch}", str(dylib)).splitlines()
        assert [line.split()[0] for line in used[1:]] == [dylib.name, "/usr/lib/libSystem.B.dylib"]
        undefined = llvm("nm", "-m", "--undefined-only", f"--arch={arch}", str(dylib)).splitlines()
        assert undefined and all(line.endswith("(from libSystem)") for line in undefined), undefined
        # loads on macOS from 10.15 (Intel) and 11.0 (Apple silicon), not only the newest
        build = llvm("objdump", "--macho", "--private-headers", f"--arch={arch}", str(dylib))
        assert re.search(r"minos (\S+)", build).group(1) == {"x86_64": "10.15", "arm64": "11.0"}[arch]
    # Apple silicon runs only signed code: the arm64 slice needs (at least) an ad-hoc signature
    commands = llvm("objdump", "--macho", "--private-headers", "--arch=arm64", str(dylib))
    assert "LC_CODE_SIGNATURE" in commands


# --- every platform: exports and warnings --------------------------------------------------

def exports(binary, platform: str) -> set[str]:
    if platform == "linux64":
        symbols = llvm("nm", "--dynamic", "--defined-only", "--extern-only", str(binary))
        return {line.split()[-1] for line in symbols.splitlines() if line.strip()}
    table = llvm("objdump", "-p", str(binary)).split("Export Table:", 1)[1].split("\n\n", 1)[0]
    return set(re.findall(r"^\s+\d+\s+0x[0-9a-f]+\s+(\w+)$", table, re.M))


@pytest.mark.parametrize("platform", ["linux64", "win64"])
def test_linux64_and_win64_export_exactly_the_fmi2_functions(platform, native_fmus, tmp_path):
    for model, fmu in native_fmus.items():
        binary = unpack(fmu, tmp_path / model, platform)[0]
        assert exports(binary, platform) == expected_exports(fmu), (model, platform)


def test_every_fmu_carries_all_three_desktop_platforms(native_fmus):
    for model, fmu in native_fmus.items():
        identifier = native_identifier(model)
        with zipfile.ZipFile(fmu) as archive:
            binaries = {n for n in archive.namelist() if n.startswith("binaries/")}
        assert binaries == {f"binaries/linux64/{identifier}.so", f"binaries/win64/{identifier}.dll",
                            f"binaries/darwin64/{identifier}.dylib"}


def test_a_warning_fails_the_build_on_every_target(tmp_path):
    """-Werror everywhere: an unused variable stops every compiler, with its message."""
    from flexlink.build.toolchain import CompileError
    source = tmp_path / "warns.c"
    source.write_text("int f(void) { int unused; return 0; }\n")
    for target in TARGETS:
        with pytest.raises(CompileError, match="unused"):
            compile_native(target, [source], tmp_path / target / f"warns{TARGETS[target].library_suffix}")
