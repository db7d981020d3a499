"""FMU log messages through fmpy's logger proxy, safely shared within one process.

An FMU's logger call is printf-style; fmpy's native proxy formats it and hands the text to ONE
Python logger per process: the one most recently pointed at, also for
instances created earlier. So every Python logger here lives as long as the process (a freed
one would crash the next FMU that logs), and a master points the proxy at its own logger
before the FMU calls it logs from.
"""
from __future__ import annotations

import ctypes

_keep: list = []  # loggers and callback structs, never freed


def callbacks_for(function):
    """fmi2CallbackFunctions whose logger is the proxy, feeding `function(environment,
    instance_name, status, category, message)`; `function`'s callback lives for the process.
    Returns (callbacks, logger): pass callbacks to fmi2Instantiate, logger to point_proxy_at."""
    from fmpy.fmi1 import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    logger = fmi2CallbackLoggerTYPE(function)
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = logger
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    _keep.extend([logger, callbacks])
    from fmpy.logging import addLoggerProxy
    addLoggerProxy(ctypes.byref(callbacks))  # callbacks.logger becomes the proxy, calling `logger`
    return callbacks, logger


def point_proxy_at(logger) -> None:
    """Make `logger` the one the proxy calls (the proxy takes a struct it has not seen)."""
    from fmpy.fmi2 import fmi2CallbackFunctions
    from fmpy.logging import addLoggerProxy
    probe = fmi2CallbackFunctions()
    probe.logger = logger
    addLoggerProxy(ctypes.byref(probe))
