"""A content-addressed cache of the FMUs and C hosts a test session builds, in
~/.cache/flexlink-fmu/test-cache/<digest>/<key>/ ($XDG_CACHE_HOME if set): like pip's and
zig's caches, one per user, shared by every clone and worktree, so a fresh clone of sources
built before builds nothing.

The digest covers everything a build reads: the flexlink modules that `flexlink.build`
imports and the data files beside them, the package data folders of pyproject.toml (C
sources, slave template, scenarios), dev/'s C test host and fuzz driver with their builders
(not the fuzz suites' modules: a sanitized fuzz build keys itself by the source of its
compile commands), and the versions of the tools that compile and package (gcc, zig,
pythonfmu, fmpy's FMI headers, Python). Same digest, same FMU: a fresh build
would give the same bytes. tests/test_fmu_cache.py and tests/test_wheel.py build one FMU of
each kind (and the C host) for real and compare it with the cached one, so a digest that
misses an input fails a test there.

The KEPT_DIGESTS most recently opened digests are kept (clones at other commits), the older
ones removed when a session opens the cache. The cached FMUs are read-only, so a test cannot
change what the next one reads. A lock per entry lets the pytest workers of one run (and
the sessions of several clones) share it: one builds, the others wait and read.
"""
from __future__ import annotations

import fcntl
import hashlib
import importlib.metadata
import json
import os
import shutil
import stat
import subprocess
import sys
import tomllib
from collections.abc import Callable
from pathlib import Path

from flexlink.paths import CHECKOUT


def cache_home() -> Path:
    """The user's cache folder of this project's tests."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "flexlink-fmu"


ROOT = cache_home() / "test-cache"
KEPT_DIGESTS = 4
DEV = CHECKOUT / "dev"  # the C test host and the fuzz driver, outside the package
# dev/'s files that build nothing the cache keeps
NOT_BUILD_INPUTS = ("README.md", "fuzz_*.py")
TOOL_DISTRIBUTIONS = ("pythonfmu", "fmpy", "ziglang")

# The files of every flexlink module the builders import, in a fresh interpreter (the test
# process has imported much more).
BUILDER_MODULES = """
import json, sys
import flexlink.build
print(json.dumps(sorted(m.__file__ for name, m in sys.modules.items()
                        if name.split(".")[0] == "flexlink" and getattr(m, "__file__", None))))
"""


def builder_files() -> list[Path]:
    """The builders' modules, the non-Python files in their folders (templates), every file
    of the package data folders, and dev/'s but the fuzz suites' modules."""
    listing = subprocess.run([sys.executable, "-c", BUILDER_MODULES], capture_output=True, text=True, check=True)
    modules = [Path(name) for name in json.loads(listing.stdout)]
    beside = {p for module in modules for p in module.parent.iterdir() if p.is_file() and p.suffix not in (".py", ".pyc")}
    pyproject = tomllib.loads((CHECKOUT / "pyproject.toml").read_text())
    folders = [CHECKOUT / f for f in pyproject["tool"]["setuptools"]["package-dir"].values() if f != "src"] + [DEV]
    data = {p for folder in folders for p in folder.rglob("*") if p.is_file() and "__pycache__" not in p.parts
            and not (p.parent == DEV and any(p.match(pattern) for pattern in NOT_BUILD_INPUTS))}
    return sorted(set(modules) | beside | data)


def tool_versions() -> list[str]:
    gcc = subprocess.run(["gcc", "--version"], capture_output=True, text=True, check=True).stdout.splitlines()[0]
    return [sys.version, gcc] + [f"{d} {importlib.metadata.version(d)}" for d in TOOL_DISTRIBUTIONS]


def digest() -> str:
    sha = hashlib.sha256()
    for line in tool_versions():
        sha.update(line.encode() + b"\0")
    for path in builder_files():
        sha.update(str(path.relative_to(CHECKOUT) if path.is_relative_to(CHECKOUT) else path).encode() + b"\0")
        sha.update(hashlib.sha256(path.read_bytes()).digest())
    return sha.hexdigest()[:20]


def fmi3_targets(model: str):
    """The targets of the FMI 3.0 FMUs the tests use: only the AMM's carries every platform
    tuple (test_fmi3.py runs it on each), the others only x86_64-linux, which saves a cold
    test session about 50 s of cross-compiling."""
    return None if model == "flexlink_tlfm_amm" else ("x86_64-linux",)


def _opened(folder: Path) -> float:
    try:
        return folder.stat().st_mtime
    except FileNotFoundError:  # removed by another session meanwhile
        return 0.0


class FmuCache:
    """get(key, build) -> the cached file of that key (an FMU, a host), built by build(folder)
    on a miss; build returns the one file it wrote into that folder."""

    def __init__(self, root: Path = ROOT):
        self.folder = root / digest()
        self.folder.mkdir(parents=True, exist_ok=True)
        os.utime(self.folder)  # opened now: the most recent
        for old in sorted(root.iterdir(), key=_opened, reverse=True)[KEPT_DIGESTS:]:
            shutil.rmtree(old, ignore_errors=True)  # another worker may be at it too

    def get(self, key: str, build: Callable[[Path], Path]) -> Path:
        entry = self.folder / key
        # one builder per key: a second pytest worker (or session) waits, then reads the cache
        with open(self.folder / f".{key}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not entry.is_dir():
                self._build(entry, build)
        (built,) = entry.iterdir()
        return built

    def _build(self, entry: Path, build: Callable[[Path], Path]) -> None:
        staging = entry.with_name(f".{entry.name}.{os.getpid()}")
        shutil.rmtree(staging, ignore_errors=True)
        built = Path(build(staging))
        for other in staging.iterdir():  # a compiler's side files
            if other != built:
                shutil.rmtree(other) if other.is_dir() else other.unlink()
        built.chmod(built.stat().st_mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
        staging.rename(entry)  # all of it or nothing, should the build be interrupted
