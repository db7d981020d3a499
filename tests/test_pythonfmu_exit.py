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

import pytest
from host_support import table
from pulse_cases import assert_matches_reference, pulse_scenario, pythonfmu_host_environment

from c_host import unpack

pytestmark = pytest.mark.slow  # valgrind

# The defect is a use of freed memory, which memcheck's addressability checks find; its
# tracking of undefined values finds nothing here and takes a third of the time, and its
# leak search at exit (a scan of the interpreter's whole heap) looks for something else.
VALGRIND = ["valgrind", "--error-limit=no", "--undef-value-errors=no", "--leak-check=no"]
C_HOST_STEPS = 600  # of the 3000 of the pulse case, at 1 ms
DEFECT = "finalizePythonInterpreter"  # the frame valgrind reports the use of freed memory in

# A user's script: fmpy's own calls, nothing of flexlink in the process but the FMU. After
# the FMU is freed the process forks: the child exits unguarded, then the parent guarded. One
# interpreter under valgrind instead of two (its start alone is seconds of memcheck); each
# process writes its own valgrind log (--log-file=...%p), and the parent prints the child's
# process ID and exit status.
PYTHON_HOST = """
import atexit, os, sys
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
folder = sys.argv[1]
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
sys.stdout.flush()
child = os.fork()
if child == 0:
    atexit.unregister(sys.modules["flexlink_slfm_rt.exit_guard"].release)
    sys.exit(0)
_, status = os.waitpid(child, 0)
print(child, status)
"""


def test_python_and_c_hosts_exit_clean_and_the_check_sees_the_defect(python_fmus, host, tmp_path):
    """Three hosts under valgrind, in two processes side by side: the Python script
    (unguarded in a fork, then guarded), and the C host with libpython preloaded, where
    pythonfmu starts the interpreter itself and Python shuts down inside the bad exit order.
    The C host runs the harness pulse with its rollback, deserialise and reset replays, over
    the first 0.6 s (the pulse and its falling edge: what shuts down is the same however long
    the run, and valgrind makes each step cost some milliseconds)."""
    folder = tmp_path / "slfm"
    binary, guid, _ = unpack(python_fmus["flexlink_slfm"], folder)
    scenario = pulse_scenario("flexlink_slfm", binary, guid)
    scenario.steps = C_HOST_STEPS
    scenario.resources = (folder / "resources").as_uri()
    logs = tmp_path / "valgrind"
    logs.mkdir()
    commands = {"Python": ([sys.executable, "-c", PYTHON_HOST, str(folder)], None),
                "C host": ([str(host), str(scenario.write(tmp_path / "run.txt")), "run"],
                           pythonfmu_host_environment())}
    runs = {name: subprocess.Popen(VALGRIND + [f"--log-file={logs}/{name[0]}.%p"] + command, env=env,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for name, (command, env) in commands.items()}
    done = {name: run.communicate(timeout=600) for name, run in runs.items()}
    for name, run in runs.items():  # the programs' own errors; valgrind's are in its logs
        assert run.returncode == 0, (name, done[name][1][-3000:])
    value, child, status = done["Python"][0].split()
    report = {"guarded": logs / f"P.{runs['Python'].pid}", "unguarded": logs / f"P.{child}",
              "C host": logs / f"C.{runs['C host'].pid}"}
    report = {name: path.read_text() for name, path in report.items()}
    assert status == "0", report["unguarded"][-3000:]
    # after 1 ms at 1 V the hub is moving forward (eq. 2.19-2.20: b1 > 0 drives theta_dot)
    assert float(value) > 0
    assert DEFECT not in report["guarded"], report["guarded"][-4000:]
    assert DEFECT not in report["C host"], report["C host"][-4000:]
    assert DEFECT in report["unguarded"], "valgrind did not see the defect the guard prevents"

    times, outputs = table(done["C host"][0], "flexlink_slfm")
    assert_matches_reference("flexlink_slfm", times, outputs, steps=C_HOST_STEPS)
