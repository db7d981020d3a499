"""Benchmark of the flexlink_tlfm_amm pythonfmu FMU (not a test).

Prints medians, in microseconds:
- doStep of the AMM FMU on the thesis's square wave (+-0.2 N.m, 1 Hz, both joints) at 1 ms
  communication steps and the default tolerance, timed around each raw fmi2DoStep call
  (fmpy's FMU2Slave; the Python loop, the input setReal and the output getReal are outside
  the timed region);
- the same for the SLFM FMU (an exact 4-state linear step): the floor of one raw doStep
  through ctypes, pythonfmu and the shared slave, i.e. what is not the AMM's own cost;
- the model's step, its outputs (`observed`, published after every doStep) and its
  right-hand side called in-process (no FMI at all);
each for the first-order inertia model (the default) and the untruncated one
(inertia_model = 1).

Usage: .venv/bin/python bench/bench_amm.py [--stop 5] [--fmus DIR]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from flexlink.build.python_fmu import build_python_fmu
from flexlink.runtime.amm import FIRST_ORDER, INTERFACE, UNTRUNCATED, TLFMAmm
from raw_fmi import lockstep_step_costs

H = 1e-3


def square(t: float) -> float:
    return 0.2 if int(np.floor(2.0 * t + 1e-9)) % 2 == 0 else -0.2


def time_in_process(stop: float, inertia_model: int) -> tuple[list[float], list[float], float, float]:
    model = TLFMAmm(INTERFACE.defaults() | {"inertia_model": inertia_model})
    state = model.initial_state()
    steps, observed = [], []
    for k in range(int(round(stop / H))):
        u = np.full(2, square(k * H))
        start = time.perf_counter()
        state = model.step(state, u, H)
        middle = time.perf_counter()
        model.observed(state)
        observed.append(time.perf_counter() - middle)
        steps.append(middle - start)
    force = np.zeros(model.dynamics.n)
    force[:2] = 0.2
    rhs_times = []
    for _ in range(20000):
        start = time.perf_counter()
        model.dynamics.rhs(state, force)
        rhs_times.append(time.perf_counter() - start)
    return steps, observed, statistics.median(rhs_times), model.rtol


def us(seconds: float) -> str:
    return f"{seconds * 1e6:8.1f} us"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=5.0)
    parser.add_argument("--fmus", help="folder with built python FMUs (default: build afresh)")
    args = parser.parse_args()
    out = Path(args.fmus) if args.fmus else Path(tempfile.mkdtemp(prefix="bench_amm_"))
    amm = out / "flexlink_tlfm_amm.fmu"
    slfm = out / "flexlink_slfm.fmu"
    if not args.fmus:
        amm, slfm = build_python_fmu("flexlink_tlfm_amm", out), build_python_fmu("flexlink_slfm", out)
    # one after the other: stepped in lockstep, the AMM would evict the SLFM's caches and
    # inflate the floor
    steps_count = int(round(args.stop / H))
    (floor_steps,) = lockstep_step_costs([slfm], square, steps_count, H)
    floor_median = statistics.median(floor_steps)
    print(f"square wave, {args.stop:g} s at {H * 1e3:g} ms")
    print(f"SLFM FMU raw doStep, median (floor) {us(floor_median)}")
    for inertia_model, label in ((FIRST_ORDER, "first-order"), (UNTRUNCATED, "untruncated")):
        (amm_steps,) = lockstep_step_costs([amm], square, steps_count, H,
                                           {"inertia_model": inertia_model})
        steps, observed, rhs, rtol = time_in_process(args.stop, inertia_model)
        amm_median = statistics.median(amm_steps)
        print(f"-- AMM, {label} inertia model (inertia_model = {inertia_model}), relative "
              f"tolerance {rtol:g}")
        print(f"AMM FMU raw doStep, median          {us(amm_median)}   (p90 "
              f"{us(float(np.percentile(amm_steps, 90)))})")
        print(f"AMM model step in-process, median   {us(statistics.median(steps))}")
        print(f"AMM outputs (observed), median      {us(statistics.median(observed))}")
        print(f"AMM right-hand side, median         {us(rhs)}")
        print(f"AMM model cost per 1 ms step (AMM doStep - SLFM doStep) "
              f"{us(amm_median - floor_median)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
