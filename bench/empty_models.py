"""Benchmark-only variants of the linear models whose step does nothing.

Staged into the runtime package of the benchmark's empty FMUs, so they are built exactly
like the real ones and differ only in the model's own work.
"""
from .slfm import SLFM
from .tlfm_decoupled import TLFMDecoupled


class EmptySLFM(SLFM):
    def step(self, state, inputs, h):
        return state


class EmptyTLFMDecoupled(TLFMDecoupled):
    def step(self, state, inputs, h):
        return state
