"""The fuzz driver for FMUs that must run in a Python host (the pythonfmu FMUs): the line
protocol of dev/host/fuzz_driver.c, executed through fmpy's raw FMI 2.0 calls.

It runs as its own process (dev/fuzz_process.py starts it), because a crash inside a
pythonfmu FMU takes its host process with it. `load L PATH GUID` takes the .fmu file.
"""
from __future__ import annotations

import ctypes
import sys
from ctypes import byref

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2Boolean, fmi2Byte, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       fmi2FMUstate, fmi2Integer, fmi2Real, fmi2Status, fmi2String, fmi2ValueReference, free)
from fmpy.logging import addLoggerProxy

libraries: dict[int, tuple[str, str, str]] = {}  # slot -> (unzip folder, GUID, model identifier)
instances: dict[int, FMU2Slave] = {}
states: dict[int, fmi2FMUstate] = {}


def log(component, instance, status, category, message):
    text = (message or b"(NULL)").decode("utf-8", "replace").replace("\\", "\\\\").replace("\n", "\\n")
    sys.stdout.write(f"L {status} {(category or b'(NULL)').decode('utf-8', 'replace')} {text}\n")


CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = fmi2CallbackLoggerTYPE(log)
CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
addLoggerProxy(byref(CALLBACKS))


def status_of(function, *args) -> int:
    """The FMI status of one raw call (fmpy raises on statuses above fmi2Warning)."""
    try:
        return int(function(*args))
    except FMICallException as error:
        return int(error.status)


def load(slot, path, guid):
    folder = extract(path)
    identifier = read_model_description(path).coSimulation.modelIdentifier
    libraries[int(slot)] = (folder, guid, identifier)
    return "0"


def inst(slot, library, name, logging):
    folder, guid, identifier = libraries[int(library)]
    slave = FMU2Slave(guid=guid, unzipDirectory=folder, modelIdentifier=identifier, instanceName=name)
    try:
        slave.instantiate(callbacks=CALLBACKS, loggingOn=bool(int(logging)))
    except Exception:  # noqa: BLE001 - fmpy raises when fmi2Instantiate returns NULL
        return "null"
    instances[int(slot)] = slave
    return "0"


def real(text: str) -> float:
    return float.fromhex(text)


def references(items):
    return (fmi2ValueReference * max(len(items), 1))(*[int(r) for r in items])


def run(command: str, args: list[str]) -> str:
    if command == "load":
        return load(*args)
    if command == "inst":
        return inst(*args)
    slave = instances[int(args[0])]
    c = slave.component
    if command == "free":
        slave.fmi2FreeInstance(c)
        del instances[int(args[0])]
        return "0"
    simple = {"enter": slave.fmi2EnterInitializationMode, "exit": slave.fmi2ExitInitializationMode,
              "term": slave.fmi2Terminate, "reset": slave.fmi2Reset, "cancel": slave.fmi2CancelStep}
    if command in simple:
        return str(status_of(simple[command], c))
    if command == "setup":
        tolerance_defined, tolerance, start, stop_defined, stop = args[1:]
        return str(status_of(slave.fmi2SetupExperiment, c, fmi2Boolean(int(tolerance_defined)), real(tolerance),
                             real(start), fmi2Boolean(int(stop_defined)), real(stop)))
    if command == "debug":
        categories = args[3:]
        array = (fmi2String * max(len(categories), 1))(*[n.encode() for n in categories])
        return str(status_of(slave.fmi2SetDebugLogging, c, fmi2Boolean(int(args[1])), len(categories), array))
    if command.startswith("set") and command in ("setreal", "setint", "setbool", "setstring"):
        n = int(args[1])
        vr, raw = args[2:2 + 2 * n:2], args[3:3 + 2 * n:2]
        kind, function, convert = {
            "setreal": (fmi2Real, slave.fmi2SetReal, real), "setint": (fmi2Integer, slave.fmi2SetInteger, int),
            "setbool": (fmi2Boolean, slave.fmi2SetBoolean, int),
            "setstring": (fmi2String, slave.fmi2SetString, bytes.fromhex)}[command]
        values = (kind * max(n, 1))(*[convert(v) for v in raw])
        return str(status_of(function, c, references(vr), n, values))
    if command in ("getreal", "getint", "getbool", "getstring"):
        n = int(args[1])
        kind, function, show = {
            "getreal": (fmi2Real, slave.fmi2GetReal, lambda v: float(v).hex()),
            "getint": (fmi2Integer, slave.fmi2GetInteger, str), "getbool": (fmi2Boolean, slave.fmi2GetBoolean, str),
            "getstring": (fmi2String, slave.fmi2GetString, lambda v: (v or b"").hex())}[command]
        values = (kind * max(n, 1))()
        status = status_of(function, c, references(args[2:2 + n]), n, values)
        return " ".join([str(status)] + ([show(values[i]) for i in range(n)] if status <= 1 else []))
    if command == "dostep":
        return str(status_of(slave.fmi2DoStep, c, real(args[1]), real(args[2]), fmi2Boolean(int(args[3]))))
    if command == "status":
        which, kind = args[1], int(args[2])
        value_type, function = {"status": (fmi2Status, slave.fmi2GetStatus), "real": (fmi2Real, slave.fmi2GetRealStatus),
                                "integer": (fmi2Integer, slave.fmi2GetIntegerStatus),
                                "boolean": (fmi2Boolean, slave.fmi2GetBooleanStatus),
                                "string": (fmi2String, slave.fmi2GetStringStatus)}[which]
        value = value_type()
        status = status_of(function, c, kind, byref(value))
        shown = float(value.value).hex() if which == "real" else ("set" if value.value else "null") \
            if which == "string" else str(int(value.value))
        return f"{status} {shown}"
    if command == "derivatives":
        vr = references([args[1]])
        order, value, seed = (fmi2Integer * 1)(1), (fmi2Real * 1)(0.0), (fmi2Real * 1)(1.0)
        return " ".join(str(s) for s in (
            status_of(slave.fmi2SetRealInputDerivatives, c, vr, 1, order, value),
            status_of(slave.fmi2GetRealOutputDerivatives, c, vr, 1, order, value),
            status_of(slave.fmi2GetDirectionalDerivative, c, vr, 1, vr, 1, seed, value)))
    slot = int(args[1])
    state = states.setdefault(slot, fmi2FMUstate())
    if command == "getstate":
        return str(status_of(slave.fmi2GetFMUstate, c, byref(state)))
    if command == "setstate":
        return str(status_of(slave.fmi2SetFMUstate, c, state))
    if command == "freestate":
        return str(status_of(slave.fmi2FreeFMUstate, c, byref(state)))
    if command == "sersize":
        size = ctypes.c_size_t()
        return f"{status_of(slave.fmi2SerializedFMUstateSize, c, state, byref(size))} {size.value}"
    if command == "serialize":
        size = int(args[2])
        buffer = (fmi2Byte * max(size, 1))()
        status = status_of(slave.fmi2SerializeFMUstate, c, state, buffer, size)
        return f"{status} {bytes(buffer)[:size].hex() if status <= 1 else ''}"
    if command == "deserialize":
        blob = bytes.fromhex(args[2]) if len(args) > 2 else b""
        buffer = (fmi2Byte * max(len(blob), 1)).from_buffer_copy(blob or b"\0")
        return str(status_of(slave.fmi2DeSerializeFMUstate, c, buffer, len(blob), byref(state)))
    return "bad command"


def main():
    for line in sys.stdin:
        words = line.split()
        if not words:
            continue
        if words[0] == "quit":
            break
        sys.stdout.write(f"R {run(words[0], words[1:])}\n")
        sys.stdout.flush()
    for slave in instances.values():
        slave.fmi2FreeInstance(slave.component)
    sys.stdout.write("R 0\n")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
