"""C compilers for every platform a native FMU carries a binary for.

`compile_native(target, sources, out)` builds a shared library (or, with `shared=False`, a
program) for one of TARGETS, with every warning an error. x86_64-linux uses the machine's
gcc, the compiler the rest of the tests (valgrind, `fmpy compile`) already use. Every other
target uses `zig cc` from the `ziglang` wheel on PyPI: one pip-installed clang that carries
the C libraries and linkers of Windows (MinGW-w64), macOS (libSystem stubs, no SDK needed)
and Linux on ARM, so `pip install` alone gives a machine every cross compiler.

Windows is the exception when Debian's mingw-w64 gcc (`x86_64-w64-mingw32-gcc`, package
gcc-mingw-w64-x86-64) is installed: zig compiles its MinGW-w64 C runtime from source on a
cold cache, about 100 s of CPU, the largest part of a first build (docs/benchmarks.md);
Debian's comes prebuilt. zig runs with its working directory outside the checkout: with
its own library folder under the working directory (a venv in the checkout), zig missed its
cache on every call and rebuilt that runtime each time.

A macOS binary that loads on Intel and Apple-silicon Macs is a universal ("fat") Mach-O
file: `universal_binary` joins the x86_64 and arm64 slices (what Apple's `lipo` does).
"""
from __future__ import annotations

import platform
import shutil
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
    gcc: str | None = None   # a system cross gcc preferred to zig when it is installed

    @property
    def system(self) -> str:
        return self.name.split("-", 1)[1]


TARGETS = {target.name: target for target in (
    Target("x86_64-linux", None, ".so"),
    Target("aarch64-linux", "aarch64-linux-gnu", ".so"),
    Target("x86_64-windows", "x86_64-windows-gnu", ".dll", gcc="x86_64-w64-mingw32-gcc"),
    # oldest macOS that loads the binary (zig's default is its newest): 10.15 on Intel,
    # 11.0 (the first release) on Apple silicon
    Target("x86_64-darwin", "x86_64-macos.10.15", ".dylib"),
    Target("aarch64-darwin", "aarch64-macos.11.0", ".dylib"),
)}

WARNINGS_AS_ERRORS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
# hidden by default: only what the sources mark for export (the fmi2 functions) is exported
SHARED = ["-shared", "-fPIC", "-fvisibility=hidden"]
ZIG_EXTRA = ["-g0", "-s"]  # no debug information or PDB: they hold build paths and a random id
# mingw-w64's ld: no time stamp and a fixed image base (by default derived from the output
# path), so the same sources give the same DLL; libgcc linked in, so it needs no libgcc DLL
MINGW_EXTRA = ["-s", "-static-libgcc", "-Wl,--no-insert-timestamp,--disable-auto-image-base"]


class CompileError(Exception):
    """A compiler failed; the message carries its command's exit status and its stderr."""

    def __init__(self, target: str, out: Path, returncode: int, stderr: str):
        super().__init__(f"compiling {Path(out).name} for {target} failed (exit {returncode}):\n"
                         f"{stderr.rstrip()}")


def compiler(target: Target) -> list[str]:
    if target.zig_target is None:
        return ["gcc"]
    if target.gcc and shutil.which(target.gcc):
        return [target.gcc, *MINGW_EXTRA]
    return [sys.executable, "-m", "ziglang", "cc", "-target", target.zig_target, *ZIG_EXTRA]


def host_target() -> str:
    """The TARGETS key of this machine (the one binary a sweep on it needs)."""
    machine = {"amd64": "x86_64", "arm64": "aarch64"}.get(platform.machine().lower(), platform.machine().lower())
    name = f"{machine}-{platform.system().lower()}"
    if name not in TARGETS:
        raise ValueError(f"this machine ({name}) is none of the native FMUs' platforms: {', '.join(TARGETS)}")
    return name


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
               + _system_flags(spec, out, shared) + [f"-I{Path(d).resolve()}" for d in include_dirs]
               + ["-o", str(out.resolve())] + [str(Path(s).resolve()) for s in sources]
               + _libraries(spec, libraries))
    try:
        # absolute paths and a working directory outside the checkout: see the module docstring
        result = subprocess.run(command, capture_output=True, text=True, cwd=tempfile.gettempdir())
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

