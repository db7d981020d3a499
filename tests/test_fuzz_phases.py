"""The fuzz suite's CI run across the standards: every native model as an FMI 2.0 and an
FMI 3.0 instance, in co-simulation and in Model Exchange, given the same random calls (see
dev/fuzz_phases.py for what is checked). Derandomized, so a failure reproduces; the long
campaign is `make fuzz`."""
from __future__ import annotations

import pytest

from flexlink.catalog import MODELS
from fuzz_phases import phase_targets, run

pytestmark = pytest.mark.slow  # a fuzz campaign

EXAMPLES = 25
STEPS = 30


@pytest.fixture(scope="module")
def targets(native_fmus, fmi3_fmus):
    return phase_targets(native_fmus, fmi3_fmus)


@pytest.mark.parametrize("interface", ["CS", "ME"])
@pytest.mark.parametrize("model", sorted(MODELS))
def test_fmi2_and_fmi3_answer_every_call_alike(targets, model, interface):
    run(targets[f"{model} {interface}"], max_examples=EXAMPLES, steps=STEPS, derandomize=True)
