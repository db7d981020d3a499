"""C compilers for every platform a native FMU carries a binary for.

`compile_native(target, sources, out)` builds a shared library (or, with `shared=False`, a
program) for one of TARGETS, with every warning an error. x86_64-linux uses the machine's
gcc, the compiler the rest of the tests (valgrind, `fmpy compile`) already use. Every other
target uses `zig cc` from the `ziglang` wheel on PyPI: one pip-installed clang that carries
the C libraries and linkers of Windows (MinGW-w64 against the UCRT), macOS (libSystem stubs,
no SDK needed) and Linux on ARM, so `pip install` alone gives a machine every cross
compiler; Debian's mingw-w64 and gcc-aarch64-linux-gnu have no macOS counterpart.

A macOS binary that loads on Intel and Apple-silicon Macs is a universal ("fat") Mach-O
file: `universal_binary` joins the x86_64 and arm64 slices (what Apple's `lipo` does).
"""
from __future__ import annotations

import struct
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Target:
    name: str                # <architecture>-<system>, as the FMI 3.0 platform tuples
    zig_target: str | None   # `zig cc -target ...`; None: the machine's gcc
    library_suffix: str

    @property
    def system(self) -> str:
        return self.name.split("-", 1)[1]


TARGETS = {target.name: target for target in (
    Target("x86_64-linux", None, ".so"),
    Target("aarch64-linux", "aarch64-linux-gnu", ".so"),
    Target("x86_64-windows", "x86_64-windows-gnu", ".dll"),
    # oldest macOS that loads the binary (zig's default is its newest): 10.15 on Intel,
    # 11.0 (the first release) on Apple silicon
    Target("x86_64-darwin", "x86_64-macos.10.15", ".dylib"),
    Target("aarch64-darwin", "aarch64-macos.11.0", ".dylib"),
)}

WARNINGS_AS_ERRORS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
# hidden by default: only what the sources mark for export (the fmi2 functions) is exported
SHARED = ["-shared", "-fPIC", "-fvisibility=hidden"]
ZIG_EXTRA = ["-g0", "-s"]  # no debug information or PDB: they hold build paths and a random id


class CompileError(Exception):
    """A compiler failed; the message carries its command's exit status and its stderr."""

    def __init__(self, target: str, out: Path, returncode: int, stderr: str):
        super().__init__(f"compiling {Path(out).name} for {target} failed (exit {returncode}):\n"
                         f"{stderr.rstrip()}")


def compiler(target: Target) -> list[str]:
    if target.zig_target is None:
        return ["gcc"]
    return [sys.executable, "-m", "ziglang", "cc", "-target", target.zig_target, *ZIG_EXTRA]


def _system_flags(target: Target, out: Path, shared: bool) -> list[str]:
    if target.system == "darwin" and shared:
        # the install name is recorded in the binary; the default would be the build path
        return [f"-Wl,-install_name,{out.name}"]
    return []


def _libraries(target: Target, libraries) -> list[str]:
    # libm and libdl are part of libSystem on macOS and of the UCRT/kernel32 on Windows
    if target.system in ("windows", "darwin"):
        return []
    return [f"-l{name}" for name in libraries]


def compile_native(target: str, sources, out: Path, include_dirs=(), shared: bool = True,
                   libraries=("m",)) -> Path:
    """Compile C `sources` for `target` (a key of TARGETS) into `out`; raises CompileError
    with the compiler's stderr. Warnings are errors on every target."""
    spec = TARGETS[target]
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    command = (compiler(spec) + WARNINGS_AS_ERRORS + (SHARED if shared else [])
               + _system_flags(spec, out, shared) + [f"-I{d}" for d in include_dirs]
               + ["-o", str(out)] + [str(s) for s in sources] + _libraries(spec, libraries))
    try:
        result = subprocess.run(command, capture_output=True, text=True)
    except FileNotFoundError as error:  # no gcc on PATH
        raise CompileError(target, out, 127, f"{command[0]}: {error.strerror}") from None
    if result.returncode != 0:
        raise CompileError(target, out, result.returncode, result.stderr or result.stdout)
    if result.stderr.strip():  # -Werror makes warnings fail; anything else is still noise
        raise CompileError(target, out, 0, result.stderr)
    return out


# --- universal Mach-O (fat) binaries -------------------------------------------------------

FAT_MAGIC = 0xCAFEBABE
MACHO_MAGIC_64 = 0xFEEDFACF
SLICE_ALIGNMENT = 14  # 2**14 = 16 KiB, the page size of Apple silicon (lipo uses it for arm64)


def _cpu(slice_bytes: bytes) -> tuple[int, int]:
    magic, cputype, cpusubtype = struct.unpack_from("<Iii", slice_bytes)
    if magic != MACHO_MAGIC_64:
        raise ValueError("not a 64-bit little-endian Mach-O file")
    return cputype, cpusubtype


def universal_binary(slices: list[Path], out: Path) -> Path:
    """Join thin Mach-O files into one fat file: the header, one fat_arch record per slice
    (big-endian), then each slice at an offset aligned to 2**SLICE_ALIGNMENT."""
    contents = [Path(s).read_bytes() for s in slices]
    align = 1 << SLICE_ALIGNMENT
    offset = align  # the header and records fit well within the first alignment unit
    header = struct.pack(">II", FAT_MAGIC, len(contents))
    body = b""
    for content in contents:
        cputype, cpusubtype = _cpu(content)
        header += struct.pack(">iiIII", cputype, cpusubtype, offset, len(content), SLICE_ALIGNMENT)
        padded = content + b"\0" * (-len(content) % align)
        body += padded
        offset += len(padded)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(header + b"\0" * (align - len(header)) + body)
    return out


def compile_universal(targets, sources, out: Path, include_dirs=()) -> Path:
    """One shared library with a slice per Mach-O target (macOS: x86_64 and arm64)."""
    with tempfile.TemporaryDirectory(prefix="flexlink_universal_") as tmp:
        slices = [compile_native(name, sources, Path(tmp) / name / Path(out).name, include_dirs)
                  for name in targets]
        return universal_binary(slices, out)

