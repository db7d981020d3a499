"""Shared fixtures: the FMUs and C test hosts of the current sources, from the test cache
(tests/fmu_cache.py) or built into it, so the tests never depend on (or overwrite) dist/;
the Wine prefix that runs the Windows host; the native binaries unpacked."""
from __future__ import annotations

import os
import sys
from functools import partial
from pathlib import Path

# Byte-code caches, whatever the environment says: with PYTHONDONTWRITEBYTECODE set (as it is on
# the machine these tests were timed on) no process writes them, so every process of the
# session compiles the project's modules again, and each pytest worker rewrites every test
# module's asserts again (2-3 s of a core a worker). Python still reads caches it finds, so
# once one session has written them (into __pycache__/, ignored by git; the FMU builders, the
# wheel's checks and the test cache's digest all leave __pycache__ out) every later process
# of every later session reads them. Set here, before the imports below, the subprocesses
# of the session (the pytest workers among them) inherit it.
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

import pytest
from fmu_cache import FmuCache, cache_home, fmi3_targets
from host_support import run

from flexlink.build.python_fmu import build_python_fmu
from flexlink.catalog import CONTROLLERS, MODELS
from flexlink.build.native import build_native_fmu
from c_host import compile_host, unpack
from flexlink.harness.figure_cache import STORE_VARIABLE

# Every validation of the session (in process, in the harness's workers, in a CLI run as a
# subprocess) keeps its result files and plots in one store by their content key, so a case
# drawn once is copied wherever it runs again, this session or the next with the same code
# (harness/figure_cache.py); the tests of the store itself set their own.
os.environ.setdefault(STORE_VARIABLE, str(cache_home() / "figure-store"))


# The test files that take longest under `make test` (its --durations), longest first; the
# Makefile keeps this order (--no-loadscope-reorder) so that no long file starts last and
# leaves the other worker idle. Any other file follows in pytest's order.
LONGEST_FIRST = ["test_sweep_fast.py", "test_docs.py", "test_closed_loop.py", "test_pythonfmu_exit.py",
                 "test_wheel.py", "test_harness_run.py", "test_harness_rerun.py", "test_amm_model.py",
                 "test_harness_profiles.py", "test_fuzz_native.py", "test_model_exchange.py", "test_native_build.py",
                 "test_amm_validity.py", "test_loop_sweep.py", "test_sweep.py", "test_user_pages.py",
                 "test_harness_isolation.py", "test_platforms.py"]


def pytest_collection_modifyitems(items):
    rank = {name: place for place, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


@pytest.fixture(scope="session", autouse=True)
def workers_server():
    """The one forkserver of this process, started with what both its kinds of worker need.

    multiprocessing keeps one server per process, and it keeps the preload of whoever starts
    it. A pytest worker runs sweeps and harness cases alike: started by a sweep, the server
    hands every case worker a process without scipy's interpolation and the harness modules
    (each then imports them, about 0.7 s a case, 25 s of a session); started by the harness,
    every Dask worker imports distributed. The environment the sweep gives its server is the
    server's only, as in the CLI's run."""
    from flexlink import sweep_server
    from flexlink.harness import worker_server
    if not sweep_server.available():
        yield
        return
    kept = {name: os.environ.get(name) for name in (*sweep_server.THREAD_VARIABLES, "MPLBACKEND")}
    sweep_server.prepare(plots=True)
    context = worker_server.worker_context(draw=True)
    both = (*worker_server.PRELOAD, *worker_server.DRAWING, *sweep_server.PRELOAD, *sweep_server.PLOT_PRELOAD)
    context.set_forkserver_preload([*dict.fromkeys(both), *sweep_server.EXIT])
    from multiprocessing import forkserver
    forkserver.ensure_running()
    for name, value in kept.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    yield


@pytest.fixture(scope="session")
def fmu_cache() -> FmuCache:
    return FmuCache()


@pytest.fixture(scope="session")
def python_fmus(fmu_cache) -> dict[str, Path]:
    """model identifier -> path of a pythonfmu FMU of the current sources."""
    return {model: fmu_cache.get(f"python-{model}", partial(build_python_fmu, model)) for model in MODELS}


@pytest.fixture(scope="session")
def native_fmus(fmu_cache) -> dict[str, Path]:
    """model identifier -> path of a native (C) FMU of the current sources."""
    return {model: fmu_cache.get(f"native-{model}", partial(build_native_fmu, model)) for model in MODELS}


@pytest.fixture(scope="session")
def fmi3_fmus(fmu_cache) -> dict[str, Path]:
    """model identifier -> path of an FMI 3.0 native FMU of the current sources."""
    return {model: fmu_cache.get(f"fmi3-{model}", lambda out, m=model: build_native_fmu(m, out, "3.0", fmi3_targets(m)))
            for model in MODELS}


@pytest.fixture(scope="session")
def controller_fmus(fmu_cache) -> dict[str, Path]:
    """controller identifier -> path of its native FMU (FMI 2.0 co-simulation) of the current sources."""
    return {c: fmu_cache.get(f"native-{c}", partial(build_native_fmu, c)) for c in CONTROLLERS}


@pytest.fixture(scope="session")
def host(fmu_cache) -> Path:
    """The C test host (dev/host/host.c) for this machine."""
    return fmu_cache.get("host-x86_64-linux", lambda out: compile_host(out / "host"))


@pytest.fixture(scope="session")
def windows_host(fmu_cache) -> Path:
    return fmu_cache.get("host-x86_64-windows", lambda out: compile_host(out / "host.exe", "x86_64-windows"))


@pytest.fixture(scope="session")
def aarch64_host(fmu_cache) -> Path:
    return fmu_cache.get("host-aarch64-linux", lambda out: compile_host(out / "host", "aarch64-linux"))


@pytest.fixture(scope="session")
def wine():
    """The environment of one Wine prefix, kept in the user's cache across sessions and
    clones (as the test cache is): creating it takes 10-25 s, using it a second. Sessions
    that run at once share its wineserver, which exits by itself a few seconds after the
    last Wine process (stopping it would stop the others' programs)."""
    prefix = cache_home() / "wine-prefix"
    env = {**os.environ, "WINEPREFIX": str(prefix), "WINEDEBUG": "-all",
           "WINEDLLOVERRIDES": "mscoree,mshtml="}  # no Mono or Gecko installer on first start
    prefix.parent.mkdir(parents=True, exist_ok=True)  # wine makes only the last level
    run(["wineboot", "--init"], env=env)
    return env


@pytest.fixture(scope="session")
def unpacked(native_fmus, tmp_path_factory):
    """model -> (binary, GUID) of each native FMU, extracted once."""
    root = tmp_path_factory.mktemp("unpacked")
    return {model: unpack(fmu, root / model)[:2] for model, fmu in native_fmus.items()}


@pytest.fixture
def open_fmu(python_fmus):
    """open_fmu(model, name) -> an FmuSession on that pythonfmu FMU; all closed after the test."""
    from fmi_session import FmuSession
    opened = []

    def open_(model: str, name: str = "instance") -> FmuSession:
        session = FmuSession(python_fmus[model], name)
        opened.append(session)
        return session

    yield open_
    for session in opened:
        session.close()
