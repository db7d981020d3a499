"""Benchmark (not a test) of a new user's `make validate`: in a fresh clone of this
checkout's HEAD (the system packages installed, pip's download cache as it is), the first
run (the .venv, every FMU for every platform, the cases) and a second one with nothing
changed (the cases only: dist/ is up to date and each plot is kept when the run draws the
same figure, harness/figure_cache.py). Wall time of each, with the load average before and
after, since other jobs on the machine slow both; then the second run's slowest cases (their
wall time from worker start to result, from its JUnit file) and their sum over all cases
(2 jobs at a time: the cases take at least half of it). Results also go to
bench/results/validate.txt.

    .venv/bin/python bench/bench_validate.py
"""
from __future__ import annotations

import os
import subprocess
import tempfile
import time
import xml.etree.ElementTree as ElementTree
from datetime import datetime, timezone
from pathlib import Path

HERE = Path(__file__).resolve().parent
CHECKOUT = HERE.parent


def timed_validate(clone: Path) -> tuple[float, str]:
    start = time.perf_counter()
    run = subprocess.run(["make", "validate"], cwd=clone, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if run.returncode != 0:
        raise RuntimeError(f"make validate failed ({run.returncode}): {run.stdout[-2000:]}{run.stderr[-2000:]}")
    return wall, run.stdout.strip().splitlines()[-1]


def slowest_cases(junit: Path, shown: int = 6) -> list[str]:
    """The cases of a run by wall time, slowest first, and their sum."""
    suites = ElementTree.parse(junit).getroot().iter("testsuite")
    walls = sorted(((float(s.get("time")), s.get("name")) for s in suites), reverse=True)
    lines = [f"  {wall:5.1f} s  {name}" for wall, name in walls[:shown]]
    return lines + [f"  sum over the {len(walls)} cases: {sum(w for w, _ in walls):.1f} s"]


def main() -> None:
    lines = [f"make validate in a fresh clone, {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC, "
             f"{os.cpu_count()} cores"]
    with tempfile.TemporaryDirectory(prefix="flexlink_bench_validate_") as tmp:
        clone = Path(tmp) / "flexlink-fmu"
        subprocess.run(["git", "clone", "--quiet", str(CHECKOUT), str(clone)], check=True)
        for run in ("first", "second"):
            load = os.getloadavg()[0]
            wall, verdict = timed_validate(clone)
            lines.append(f"{run} make validate: {wall:.1f} s wall (load average {load:.1f} before, "
                         f"{os.getloadavg()[0]:.1f} after); {verdict}")
            print(lines[-1], flush=True)
        lines += ["second run, the slowest cases (wall, worker start to result):"]
        lines += slowest_cases(clone / "report" / "junit.xml")
        print("\n".join(lines[3:]))
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "validate.txt").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
