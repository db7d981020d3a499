"""The fuzz suite's CI run on the native FMUs, rebuilt from their sources with ASan and
UBSan and driven in a subprocess (see dev/fuzz_machine.py for what is checked). The
examples are a fixed function of the code (derandomized), so a failure reproduces; the
long campaign is `make fuzz`."""
from __future__ import annotations

import pytest

from flexlink.catalog import MODELS
from fuzz_targets import native_targets, run

pytestmark = pytest.mark.slow  # a fuzz campaign

# About 25 s on this 2-core machine for the three models together, the sanitized build included.
EXAMPLES = {"flexlink_slfm": 150, "flexlink_tlfm_decoupled": 120, "flexlink_tlfm_amm": 150}
STEPS = 40


@pytest.fixture(scope="module")
def targets(native_fmus, fmu_cache, tmp_path_factory):
    built = native_targets(native_fmus, tmp_path_factory.mktemp("fuzz_native"), cache=fmu_cache)
    yield built
    leaks = next(iter(built.values())).driver.close()
    assert not leaks, f"the sanitized driver reported at exit:\n{leaks}"


@pytest.mark.parametrize("model", sorted(MODELS))
def test_fuzz_native(targets, model):
    run(targets[model], max_examples=EXAMPLES[model], steps=STEPS, derandomize=True)
