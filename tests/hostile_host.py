"""A Python FMI host that makes the calls the fuzzer found crashing pythonfmu FMUs, run by
tests/test_slave_hardening.py in a subprocess (a crash here must not end the test run).

Usage: hostile_host.py SLFM_FMU AMM_FMU. Prints a JSON report: the doStep statuses and the
log messages of each scenario, and every call that returned fmi2Fatal.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fmpy.fmi1 import FMICallException  # noqa: E402

from fmi_session import STATUS, FmuSession  # noqa: E402

from flexlink.runtime.slave import CRC_SIZE, seal  # noqa: E402

fatal: list[str] = []
statuses: dict[str, list[str]] = {}
messages: dict[str, list[str]] = {}


def call(what: str, function, *args, **kwargs):
    """A non-stepping FMI call; the slave returns fmi2OK for everything but a Fatal."""
    try:
        return function(*args, **kwargs)
    except FMICallException as error:
        fatal.append(f"{what}: {STATUS[error.status]}")
        return None


def scenario(name: str, session: FmuSession, run) -> None:
    session.log.clear()
    statuses[name] = run(session)
    messages[name] = [message for _, message in session.log]
    fatal.extend(f"{name}: {message}" for status, message in session.log if status == "fatal")


def initialised_with(parameters):
    def run(session: FmuSession) -> list[str]:
        call("reset", session.slave.reset)
        session.time = 0.0
        call("setupExperiment", session.slave.setupExperiment, startTime=0.0)
        call("enterInitializationMode", session.slave.enterInitializationMode)
        for name, value in parameters.items():
            call("setReal", session.set, name, value)
        call("exitInitializationMode", session.slave.exitInitializationMode)
        return [session.step_status(1e-3), session.step_status(1e-3)]
    return run


def restored(*damages):
    """Restore damaged copies of the session's own state (each refused), then step twice."""
    def run(session: FmuSession) -> list[str]:
        blob = call("serializeFMUstate", session.slave.serializeFMUstate,
                    session.slave.getFMUstate())
        for damage in damages:
            saved = json.loads(bytes(blob)[:-CRC_SIZE].decode())
            damage(saved)
            state = call("deSerializeFMUstate", session.slave.deSerializeFMUstate,
                         seal(json.dumps(saved).encode()))
            call("setFMUstate", session.slave.setFMUstate, state)
        return [session.step_status(1e-3), session.step_status(1e-3)]
    return run


def setter(*path_and_value):
    *path, key, value = path_and_value

    def damage(saved):
        target = saved
        for part in path:
            target = target[part]
        target[key] = value
    return damage


def huge_step(session: FmuSession) -> list[str]:
    session.set("V_m", 1.0)
    return [session.step_status(1e305), session.step_status(1e306), session.step_status(1e-3)]


def main(slfm_fmu: str, amm_fmu: str) -> None:
    slfm = [FmuSession(Path(slfm_fmu), f"slfm{k}") for k in range(2)]
    amm = [FmuSession(Path(amm_fmu), f"amm{k}") for k in range(2)]
    for session in slfm + amm:
        session.initialize()
        session.step(1e-3)
    scenario("gear_ratio", slfm[0], initialised_with({"gear_ratio": 1e200}))
    scenario("link2_length", amm[0], initialised_with({"link2_length": 1e200}))
    scenario("link1_density_and_length", amm[1],
             initialised_with({"link1_density": 1e-200, "link1_length": 1e-200}))
    scenario("hub2_mass", amm[0], initialised_with({"hub2_mass": 1e30}))
    scenario("400-digit state", slfm[1], restored(setter("state", 0, 10**400)))
    scenario("percent", slfm[1], restored(setter("model", "%s%s%s%n"), setter("phase", "%n%s"),
                                          setter("values", "link_stiffness", "%s%n")))
    scenario("huge step", slfm[1], huge_step)
    theta = float(slfm[1].get("theta")[0])
    for session in slfm + amm:
        session.close()
    # the crash the fuzzer saw came at the next fmi2Instantiate after a Fatal
    fresh = [FmuSession(Path(slfm_fmu), "fresh slfm"), FmuSession(Path(amm_fmu), "fresh amm")]
    statuses["fresh instances"] = []
    for session in fresh:
        session.initialize()
        statuses["fresh instances"].append(session.step_status(1e-3))
        session.close()
    print(json.dumps({"fatal": fatal, "statuses": statuses, "messages": messages,
                      "theta_after_huge_step": theta}))


if __name__ == "__main__":
    main(*sys.argv[1:3])
