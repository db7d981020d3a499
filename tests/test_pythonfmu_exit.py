"""A process that hosted a pythonfmu FMU exits without touching freed memory.

pythonfmu 0.7.0's exit hooks run in the wrong order at process exit and write to freed memory
(runtime/exit_guard.py has the mechanism); glibc then aborts the host in some of its runs
("corrupted double-linked list"). The use of freed memory itself happens in every run, so
valgrind shows it deterministically: these tests look for it in a Python host and in the C host,
and check on an unguarded run that they would see it.
"""
from __future__ import annotations

import subprocess
import sys
import zipfile

import numpy as np
from native_support import assert_matches_reference, pulse_scenario, pythonfmu_host_environment

from flexlink.catalog import MODELS
from flexlink.native import unpack

VALGRIND = ["valgrind", "--error-limit=no"]
DEFECT = "finalizePythonInterpreter"  # the frame valgrind reports the use of freed memory in

# A user's script: fmpy's own calls, nothing of flexlink in the process but the FMU.
PYTHON_HOST = """
import atexit, sys
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
folder, guarded = sys.argv[1], sys.argv[2] == "guarded"
description = read_model_description(folder + "/modelDescription.xml")
refs = {v.name: v.valueReference for v in description.modelVariables}
slave = FMU2Slave(guid=description.guid, unzipDirectory=folder, modelIdentifier="flexlink_slfm",
                  instanceName="exit")
slave.instantiate(); slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode(); slave.exitInitializationMode()
slave.setReal([refs["V_m"]], [1.0])
slave.doStep(0.0, 1e-3)
print(slave.getReal([refs["theta_dot"]])[0])
slave.terminate(); slave.freeInstance()
if not guarded:
    atexit.unregister(sys.modules["flexlink_slfm_rt.exit_guard"].release)
"""


def test_python_host_exits_clean_and_the_check_sees_the_defect(python_fmus, tmp_path):
    folder = tmp_path / "slfm"
    with zipfile.ZipFile(python_fmus["flexlink_slfm"]) as archive:
        archive.extractall(folder)
    runs = {mode: subprocess.Popen(VALGRIND + [sys.executable, "-c", PYTHON_HOST, str(folder), mode],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for mode in ("guarded", "unguarded")}
    done = {mode: run.communicate(timeout=300) for mode, run in runs.items()}
    for mode, run in runs.items():
        assert run.returncode == 0, done[mode][1][-3000:]
        # after 1 ms at 1 V the hub is moving forward (eq. 2.19-2.20: b1 > 0 drives theta_dot)
        assert float(done[mode][0].split()[-1]) > 0
    assert DEFECT not in done["guarded"][1], done["guarded"][1][-4000:]
    assert DEFECT in done["unguarded"][1], "valgrind did not see the defect the guard prevents"


def test_c_host_exits_clean(python_fmus, host, tmp_path):
    """The same in a C host with libpython preloaded, where pythonfmu starts the interpreter
    itself and Python shuts down inside the bad exit order. The run is the harness pulse, with
    the host's rollback, deserialise and reset replays."""
    folder = tmp_path / "slfm"
    binary, guid, _ = unpack(python_fmus["flexlink_slfm"], folder)
    scenario = pulse_scenario("flexlink_slfm", binary, guid)
    scenario.resources = (folder / "resources").as_uri()
    path = scenario.write(tmp_path / "run.txt")
    run = subprocess.run(VALGRIND + [str(host), str(path), "run"], capture_output=True, text=True,
                         env=pythonfmu_host_environment(), timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert DEFECT not in run.stderr, run.stderr[-4000:]
    lines = run.stdout.splitlines()
    assert [line for line in lines if line.startswith("#")] == [
        "# rollback to the saved state replays bit for bit", "# the deserialised state replays bit for bit",
        "# a reset replays bit for bit"]
    table = np.array([[float(x) for x in line.split(",")] for line in lines[1:] if not line.startswith("#")])
    outputs = {v.name: table[:, 1 + k] for k, v in enumerate(MODELS["flexlink_slfm"].interface.outputs)}
    assert_matches_reference("flexlink_slfm", table[:, 0], outputs)
