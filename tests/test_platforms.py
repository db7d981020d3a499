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

import re
import zipfile

import pytest
from host_support import (AARCH64_SYSROOT, MACHO_LINKER_SYMBOLS, expected_exports, exports, llvm, mach_header,
                          run, table, windows_path)
from pulse_cases import assert_matches_reference, pulse_scenario

from flexlink.catalog import MODELS
from flexlink.build.native import FMI_HEADERS, native_identifier, stage_sources
from c_host import unpack
from flexlink.build.toolchain import TARGETS, compile_native


# --- win64 under Wine -----------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("model", sorted(MODELS))
def test_win64_dll_in_the_windows_host_under_wine(model, native_fmus, wine, windows_host, tmp_path):
    host = windows_host
    dll, guid, _ = unpack(native_fmus[model], tmp_path / "fmu", "win64")
    scenario = pulse_scenario(model, windows_path(dll), guid).write(tmp_path / "run.txt")
    times, outputs = table(run(["wine", str(host), windows_path(scenario), "run"], env=wine), model)
    assert_matches_reference(model, times, outputs)


@pytest.mark.slow
def test_fmi3_windows_dll_in_the_windows_host_under_wine(fmi3_fmus, wine, windows_host, tmp_path):
    """The FMI 3.0 AMM, the most numerics, through its fmi3 functions (here with the other
    Wine runs: one pytest worker holds the Wine prefix)."""
    model = "flexlink_tlfm_amm"
    dll, token, _ = unpack(fmi3_fmus[model], tmp_path / "fmu", "x86_64-windows")
    scenario = pulse_scenario(model, windows_path(dll), token).write(tmp_path / "run.txt")
    times, outputs = table(run(["wine", str(windows_host), windows_path(scenario), "fmi3"], env=wine), model)
    assert_matches_reference(model, times, outputs)


# --- Linux aarch64 under QEMU ---------------------------------------------------------------

@pytest.mark.slow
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


@pytest.mark.slow  # compiles for every target
def test_a_warning_fails_the_build_on_every_target(tmp_path):
    """-Werror everywhere: an unused variable stops every compiler, with its message."""
    from flexlink.build.toolchain import CompileError
    source = tmp_path / "warns.c"
    source.write_text("int f(void) { int unused; return 0; }\n")
    for target in TARGETS:
        with pytest.raises(CompileError, match="unused"):
            compile_native(target, [source], tmp_path / target / f"warns{TARGETS[target].library_suffix}")
