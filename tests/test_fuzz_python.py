"""The fuzz suite's CI run on the pythonfmu FMUs, through fmpy in a driver subprocess (a
crash in a pythonfmu FMU takes its host process with it). Lower volume than the native
run: a pythonfmu call costs tens of microseconds, a native one under one."""
from __future__ import annotations

import pytest

from flexlink.catalog import MODELS
from fuzz_targets import python_targets, run

pytestmark = pytest.mark.slow  # a fuzz campaign

EXAMPLES = 25
STEPS = 25


@pytest.fixture(scope="module")
def targets(python_fmus):
    built = python_targets(python_fmus)
    yield built
    next(iter(built.values())).driver.close()


@pytest.mark.parametrize("model", sorted(MODELS))
def test_fuzz_python(targets, model):
    run(targets[model], max_examples=EXAMPLES, steps=STEPS, derandomize=True)
