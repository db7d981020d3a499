"""The fuzz suite's FMUs and driver processes.

The native FMUs are compiled again from the sources inside their FMU (`sources/`), with
AddressSanitizer and UndefinedBehaviorSanitizer, together with the C driver
dev/host/fuzz_driver.c. The pythonfmu FMUs run in dev/fuzz_fmpy_driver.py through
fmpy. Either driver is a long-lived subprocess speaking the same line protocol (see the
C file's comment), so a crash inside an FMU ends the driver, not the test run: `Driver`
reports it as a `DriverCrash` carrying the commands that led to it, and starts a fresh
driver for the next sequence.
"""
from __future__ import annotations

import itertools
import os
import select
import subprocess
import sys
import tempfile
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import fmpy

from c_host import FUZZ_DRIVER_SOURCE as DRIVER_SOURCE

FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"
FMPY_DRIVER = Path(__file__).with_name("fuzz_fmpy_driver.py")
# float-cast-overflow is not part of -fsanitize=undefined in gcc; a double-to-int conversion
# out of range is exactly the kind of bug the fuzzer hunts (fmi2GetInteger of a corrupt value).
SANITIZE = ["-fsanitize=address,undefined", "-fsanitize=float-cast-overflow",
            "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-g", "-O1"]
SANITIZER_ENV = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0:allocator_may_return_null=1",
                 "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1"}
# Reproducing sequences of findings are written here (one file each).
FINDINGS = Path(os.environ.get("FUZZ_FINDINGS", Path(tempfile.gettempdir()) / "flexlink-fuzz-findings"))
_numbers = itertools.count()
STATUS_NAMES = ("ok", "warning", "discard", "error", "fatal", "pending")


def compile_sanitized_fmu(fmu: Path, folder: Path) -> tuple[Path, str]:
    """The FMU's own sources/ built into a sanitized shared library; returns (.so, GUID)."""
    folder.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    description = fmpy.read_model_description(str(folder))
    sources = folder / "sources"
    binary = folder / f"{description.coSimulation.modelIdentifier}_sanitized.so"
    command = (["gcc", "-std=c99", "-fPIC", "-shared", *SANITIZE, f"-I{sources}", f"-I{FMI_HEADERS}",
                "-o", str(binary)] + sorted(str(p) for p in sources.glob("*.c")) + ["-lm"])
    subprocess.run(command, check=True, capture_output=True, text=True)
    return binary, description.guid


def compile_driver(binary: Path) -> Path:
    binary.parent.mkdir(parents=True, exist_ok=True)
    command = ["gcc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", *SANITIZE,
               f"-I{FMI_HEADERS}", "-o", str(binary), str(DRIVER_SOURCE), "-ldl", "-lm"]
    subprocess.run(command, check=True, capture_output=True, text=True)
    return binary


class DriverCrash(AssertionError):
    """The driver process died or hung: a crash, a sanitizer report or a call that never
    returned. The message holds the reproducing commands and the process's stderr."""


@dataclass
class Reply:
    status: int | None  # None for the driver's own answers (load, inst, free)
    fields: list[str]
    log: list[tuple[int, str, str]] = field(default_factory=list)  # (status, category, message)

    @property
    def name(self) -> str:
        return STATUS_NAMES[self.status] if self.status is not None else "-"


@dataclass
class Library:
    """What a driver's `load` needs: for the C driver a .so, for the fmpy driver the FMU."""

    path: Path
    guid: str


class Driver:
    """One driver subprocess. `call` sends one command and parses its answer.

    `transcript` holds the commands of the current sequence (since `begin`): they are the
    reproducer, replayable with `driver < file` after the `load` lines."""

    def __init__(self, command: list[str], libraries: list[Library], timeout: float = 60.0):
        self.command = command
        self.libraries = libraries
        self.timeout = timeout
        self.process: subprocess.Popen | None = None
        self.transcript: list[str] = []
        self.calls = 0
        self.dirty = False
        self.previous: list[str] = []  # the sequence before, in the same process

    def _start(self):
        env = dict(os.environ, **SANITIZER_ENV, OPENBLAS_NUM_THREADS="1")
        self.process = subprocess.Popen(self.command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        stderr=self._stderr_file(), env=env, bufsize=0)
        self._pending = b""
        self._loads = [f"load {i} {library.path} {library.guid}" for i, library in enumerate(self.libraries)]
        for line in self._loads:
            reply = self._exchange(line)
            if reply.fields[:1] == ["bad"]:
                raise RuntimeError(f"driver cannot {line}: {reply.fields}")

    def _stderr_file(self):
        """stderr goes to a file: a pipe nobody reads would block a chatty driver."""
        self.stderr = tempfile.TemporaryFile()
        return self.stderr

    def _stderr_text(self) -> str:
        self.process.wait()
        self.stderr.seek(0)
        return self.stderr.read().decode("utf-8", "replace")

    def begin(self):
        """A new sequence: a fresh transcript, and a fresh driver after a finding, so that
        no sequence inherits the damage of the one before (every finding reproduces alone)."""
        if self.dirty and self.process is not None:
            self.process.kill()
            self._stderr_text()
            self.process = None
        self.previous = self.transcript
        if self.process is None or self.process.poll() is not None:
            self._start()
            self.previous = []
        self.dirty = False
        self.transcript = []

    def call(self, line: str) -> Reply:
        self.transcript.append(line)
        self.calls += 1
        return self._exchange(line)

    def _exchange(self, line: str) -> Reply:
        try:
            self.process.stdin.write(line.encode() + b"\n")
        except (BrokenPipeError, OSError):
            self._crashed("the driver's stdin closed")
        log = []
        deadline = time.monotonic() + self.timeout
        while True:
            answer = self._read_line(deadline)
            if answer.startswith("L "):
                status, category, message = (answer[2:].split(" ", 2) + ["", ""])[:3]
                log.append((int(status), category, message.replace("\\n", "\n").replace("\\\\", "\\")))
            elif answer.startswith("R "):
                fields = answer[2:].split(" ")
                status = int(fields[0]) if fields[0].isdigit() and line.split()[0] not in (
                    "load", "inst", "free") else None
                if fields[0] == "bad":
                    raise RuntimeError(f"the driver refused the command {line!r}: {answer}")
                return Reply(status, fields[1:] if status is not None else fields, log)
            else:
                raise RuntimeError(f"unexpected driver output {answer!r}")

    def _read_line(self, deadline: float) -> str:
        """One line of the driver's stdout; read unbuffered, so select sees what is pending."""
        descriptor = self.process.stdout.fileno()
        while b"\n" not in self._pending:
            ready, _, _ = select.select([descriptor], [], [], max(deadline - time.monotonic(), 0.0))
            if not ready:
                self._crashed(f"no answer within {self.timeout:g} s (a hang)", kill=True)
            chunk = os.read(descriptor, 1 << 16)
            if not chunk:
                self._crashed("the driver died")
            self._pending += chunk
        line, self._pending = self._pending.split(b"\n", 1)
        return line.decode("utf-8", "replace")

    def _crashed(self, what: str, kill: bool = False):
        if kill:
            self.process.kill()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
        stderr = self._stderr_text()
        code = self.process.returncode
        self.process = None
        summary = [line for line in stderr.splitlines() if line.startswith("SUMMARY:") or "runtime error" in line]
        raise DriverCrash(f"{what} (exit code {code}){': ' + summary[0] if summary else ''}.\n{self.reproducer()}"
                          + "\n--- driver stderr (last 4000 characters) ---\n" + stderr[-4000:])

    def reproducer(self) -> str:
        """The commands of this sequence, written whole to a file (`driver < file` replays
        them) and shown with long blobs shortened."""
        self.dirty = True
        lines = self._loads + self.previous + self.transcript
        FINDINGS.mkdir(parents=True, exist_ok=True)
        path = FINDINGS / f"sequence-{os.getpid()}-{next(_numbers)}.txt"
        path.write_text("\n".join(lines) + "\n")
        shown = [line if len(line) <= 200 else f"{line[:120]}...({len(line) - 120} more characters)"
                 for line in lines]
        shown = shown[:len(self._loads)] + shown[len(self._loads) + len(self.previous):]
        return (f"Driver commands of this sequence (whole in {path}, with the {len(self.previous)} "
                "commands of the sequence before it in the same process):\n" + "\n".join(shown))

    def close(self) -> str:
        """Ends the driver; returns the stderr of its exit (a leak report if not empty)."""
        if self.process is None:
            return ""
        if self.process.poll() is None:
            self.process.stdin.write(b"quit\n")
        self.process.stdin.close()
        try:
            self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.process.kill()
        stderr = self._stderr_text()
        code = self.process.returncode
        self.process = None
        return stderr if code != 0 else ""


def native_driver(driver_binary: Path, libraries: list[Library], timeout: float = 60.0) -> Driver:
    return Driver([str(driver_binary)], libraries, timeout)


def fmpy_driver(libraries: list[Library], timeout: float = 60.0) -> Driver:
    return Driver([sys.executable, str(FMPY_DRIVER)], libraries, timeout)
