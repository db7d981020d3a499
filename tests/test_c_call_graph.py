"""The C sources have no call circle: each FMU's files, compiled as they ship, form an
acyclic graph of "calls a function or reads a variable defined in", read from the objects'
symbol tables (nm) rather than from the source text. The FMI adapters (fmi2.c, fmi2_me.c,
fmi3.c) sit on top as equals: nothing calls into an adapter and no adapter calls another."""
from __future__ import annotations

import graphlib
import subprocess
from collections import defaultdict
from pathlib import Path

import pytest

from flexlink.build.native import FMI_HEADERS, STANDARDS, stage_sources

ADAPTERS = {name for standard in STANDARDS.values() for name in standard.adapters}


def call_graph(identifier: str, standard: str, folder: Path) -> dict[str, set[str]]:
    """File -> the other files whose external symbols it uses."""
    _, c_files = stage_sources(identifier, folder, STANDARDS[standard])
    subprocess.run(["gcc", "-c", "-O0", "-std=c99", "-I", str(folder), "-I", str(FMI_HEADERS), *c_files],
                   cwd=folder, check=True)
    defined_in, used_by = {}, defaultdict(set)
    for c_file in c_files:
        table = subprocess.run(["nm", "-P", "-g", Path(c_file).with_suffix(".o").name], cwd=folder,
                               capture_output=True, text=True, check=True).stdout
        for name, kind, *_ in (line.split() for line in table.splitlines()):
            if kind == "U":
                used_by[c_file].add(name)
            else:
                defined_in[name] = c_file
    return {f: {defined_in[s] for s in used_by[f] if s in defined_in} - {f} for f in c_files}


@pytest.mark.parametrize("identifier, standard", [
    ("flexlink_tlfm_amm", "2.0"), ("flexlink_tlfm_amm", "3.0"), ("flexlink_slfm", "2.0"),
    ("flexlink_tlfm_decoupled", "3.0"), ("flexlink_slfm_lqr", "2.0"), ("flexlink_tlfm_amm_smc", "3.0")])
def test_no_call_circle_and_the_adapters_are_equals_on_top(identifier, standard, tmp_path):
    graph = call_graph(identifier, standard, tmp_path)
    assert {"core.c", "state.c"} <= graph["core.c"] | {"core.c"}  # the symbol tables were read
    try:
        list(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as error:
        pytest.fail("call circle: " + " -> ".join(error.args[1]))
    adapters = ADAPTERS & set(graph)
    assert {"fmi2.c" if standard == "2.0" else "fmi3.c"} <= adapters <= set(STANDARDS[standard].adapters)
    for file, callees in graph.items():
        assert not callees & adapters, f"{file} calls into the adapter(s) {sorted(callees & adapters)}"
