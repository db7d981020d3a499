"""A long fuzz campaign (`make fuzz`): random examples on every FMU until FUZZ_SECONDS
(default 3600) have passed, then a summary of sequences, calls and findings.

    FUZZ_SECONDS=1200 FUZZ_VARIANTS=native,python .venv/bin/python dev/fuzz_campaign.py

A finding is a failed example: a crash, a sanitizer report, a hang or a broken oracle
rule. Examples run unshrunk; the first finding of each kind is then shrunk (hypothesis
replays it from an in-memory database) so its reproducer is short. The summary goes to
stdout and to FUZZ_REPORT (default fuzz-report.json); reproducers, and the builds their
`load` lines name, to FUZZ_FINDINGS.
"""
from __future__ import annotations

import json
import os
import re
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))  # dev/: the fuzz modules and the C host

from hypothesis import HealthCheck, Phase, settings  # noqa: E402
from hypothesis.database import InMemoryExampleDatabase  # noqa: E402
from hypothesis.stateful import run_state_machine_as_test  # noqa: E402

from flexlink.build.python_fmu import build_python_fmu  # noqa: E402
from flexlink.catalog import MODELS  # noqa: E402
from flexlink.build.native import build_native_fmu  # noqa: E402
from fuzz_phases import PhaseTarget, phase_targets  # noqa: E402
from fuzz_process import FINDINGS  # noqa: E402
from fuzz_targets import machine_for, native_targets  # noqa: E402

EXAMPLES_PER_ROUND = {"native": 50, "python": 5, "phases": 20}
STEPS = {"native": 50, "python": 25, "phases": 40}


def signature(error: BaseException) -> str:
    """The kind of a finding: its first line with numbers, hex and paths masked."""
    text = str(error).split("\n", 1)[0]
    text = re.sub(r"0x[0-9a-fA-Fp.+-]+|[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "N", text)
    return text[:300]


def run_round(target, variant: str, shrink: bool, database) -> BaseException | None:
    phases = [Phase.reuse, Phase.shrink] if shrink else [Phase.generate]
    config = settings(max_examples=EXAMPLES_PER_ROUND[variant], stateful_step_count=STEPS[variant],
                      deadline=None, database=database, phases=phases, print_blob=False,
                      report_multiple_bugs=False, suppress_health_check=list(HealthCheck))
    try:
        machine = target.machine() if isinstance(target, PhaseTarget) else machine_for(target)
        run_state_machine_as_test(machine, settings=config)
    except BaseException as error:  # noqa: BLE001 - every failure is a finding
        if isinstance(error, KeyboardInterrupt):
            raise
        return error
    return None


def record_round(name: str, target, findings: dict):
    """One round of examples on one target; a finding is counted by kind, the first of
    each kind shrunk and printed."""
    variant = name.split()[0]
    database = InMemoryExampleDatabase()
    error = run_round(target, variant, shrink=False, database=database)
    if error is None:
        return
    kind = f"{name}: {signature(error)}"
    entry = findings.setdefault(kind, {"target": name, "count": 0, "example": None})
    entry["count"] += 1
    if entry["example"] is None:
        shrunk = run_round(target, variant, shrink=True, database=database)
        entry["example"] = str(shrunk or error)
        print(f"\nFINDING {kind}\n{entry['example'][:3000]}\n", flush=True)


def build_targets(variants: list[str], folder: Path) -> dict[str, object]:
    targets = {}
    if "native" in variants:
        fmus = {m: build_native_fmu(m, folder / "dist" / "native") for m in MODELS}
        for model, target in native_targets(fmus, folder / "native").items():
            targets[f"native {model}"] = target
    if "phases" in variants:
        fmus2 = {m: build_native_fmu(m, folder / "dist" / "native") for m in MODELS}
        fmus3 = {m: build_native_fmu(m, folder / "dist" / "fmi3", "3.0", ["x86_64-linux"]) for m in MODELS}
        for name, target in phase_targets(fmus2, fmus3).items():
            targets[f"phases {name}"] = target
    if "python" in variants:
        from fuzz_targets import python_targets
        fmus = {m: build_python_fmu(m, folder / "dist" / "python") for m in MODELS}
        for model, target in python_targets(fmus).items():
            targets[f"python {model}"] = target
    return targets


def main() -> int:
    seconds = float(os.environ.get("FUZZ_SECONDS", "3600"))
    variants = os.environ.get("FUZZ_VARIANTS", "native,phases,python").split(",")
    report = Path(os.environ.get("FUZZ_REPORT", "fuzz-report.json"))
    # The builds stay beside the reproducers, whose `load` lines name them.
    targets = build_targets(variants, FINDINGS / "build")
    findings: dict[str, dict] = {}
    started = time.monotonic()
    rounds = 0
    # Ctrl-C or SIGTERM ends the campaign early, with its summary.
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt))
    try:
        while time.monotonic() - started < seconds:
            for name, target in targets.items():
                if time.monotonic() - started >= seconds:
                    break
                rounds += 1
                record_round(name, target, findings)
    except KeyboardInterrupt:
        print("\ninterrupted", flush=True)
    elapsed = time.monotonic() - started
    summary = {
        "seconds": round(elapsed),
        "targets": {name: {"sequences": t.sequences, "accepted_mutated_blobs": getattr(t, "accepted_mutations", 0)}
                    for name, t in targets.items()},
        "calls": {variant: sum({id(getattr(t, "driver", t)): getattr(t, "driver", t).calls
                                for n, t in targets.items() if n.startswith(variant)}.values())
                  for variant in variants},
        "findings": [{"kind": kind, **entry} for kind, entry in findings.items()],
    }
    for target in {id(t.driver): t for t in targets.values() if hasattr(t, "driver")}.values():
        leaks = target.driver.close()
        if leaks:
            summary["findings"].append({"kind": f"{target.name}: sanitizer report at exit", "count": 1,
                                        "example": leaks[-3000:]})
    report.write_text(json.dumps(summary, indent=1))
    print(f"\n{rounds} rounds in {elapsed:.0f} s")
    for name, counts in summary["targets"].items():
        print(f"  {name}: {counts['sequences']} sequences")
    print(f"  calls: {summary['calls']}")
    print(f"  findings: {sum(f['count'] for f in summary['findings'])} in {len(summary['findings'])} kinds")
    for finding in summary["findings"]:
        print(f"    {finding['count']:5d}  {finding['kind']}")
    return 1 if summary["findings"] else 0


if __name__ == "__main__":
    sys.exit(main())
