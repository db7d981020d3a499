"""`flexlink validate` and `flexlink reference`: the glue between options, data and reports."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from .cases import controller_fmus, default_profile, dist_fmus, fmu_info, is_controller, pair
from ..inputs.csvio import read_csv
from ..inputs.errors import InputError
from ..inputs.files import check_creatable
from .junit import write_junit
from .progress import Progress
from .refdata import load_reference, write_reference
from .report import failure_details, loop_metrics_table, side_by_side, summary_table, write_index
from .runner import run_cases
from .scenario import PROFILES, Scenario, find_scenarios, load_scenario
from .worker_server import start_workers
from ..paths import HARNESS
EXIT_PASS, EXIT_FAIL = 0, 1  # unusable input raises InputError: exit 2 in the CLI


def load_scenarios(paths: list[str] | None, root: Path = HARNESS) -> list[Scenario]:
    """The named scenario files, case folders or case names (a folder of `root`), else every
    case under `root`."""
    if paths:
        folders = [Path(p) if Path(p).exists() or not (Path(root) / p).is_dir() else Path(root) / p for p in paths]
        files = [f / "scenario.toml" if f.is_dir() else f for f in folders]
    else:
        files = find_scenarios(root)
        if not files:
            raise InputError(root, "no */scenario.toml found")
    return [load_scenario(f) for f in files]


def _inside(path: Path, folder: Path) -> bool:
    return path.resolve().is_relative_to(folder.resolve())


def check_output_location(path: Path, protected: list[Path], what: str) -> None:
    """A validation run never writes into harness/, dist/, a reference set or onto an FMU."""
    for folder in protected:
        if _inside(path, folder):
            raise InputError(path, f"{what} would be written inside {folder}, which a "
                             "validation run never modifies; choose another folder")


def plan(scenarios, fmu_paths, dist: Path, reference_root: Path | None, named_scenarios: bool,
         profile: str | None = None):
    """Cases with their reference data and bound profile. `named_scenarios`: the user chose
    the scenarios with --scenario, so an FMU given with --fmu must run every one of them.
    `profile`: the bound set for every case (default: strict for our FMUs, engineering for
    others)."""
    built = dist_fmus(dist) if Path(dist).is_dir() else []
    if fmu_paths:
        stems = [Path(p).stem for p in fmu_paths]
        # two FMUs of one name from different folders must not share a report folder
        fmus = [fmu_info(Path(p), Path(p).stem if stems.count(Path(p).stem) == 1
                         else f"{Path(p).parent.name}/{Path(p).stem}") for p in fmu_paths]
    else:
        fmus = [f for f in built if f.identifier is None or not is_controller(f.identifier)]
        if not fmus:
            raise InputError(dist, "no FMUs found; run `flexlink build` first or pass --fmu")
    cases = pair(fmus, scenarios, explicit=named_scenarios, foreign=bool(fmu_paths),
                 controllers=controller_fmus(built))
    if not cases:
        raise InputError(dist, "no FMU applies to any selected scenario")
    references = {}  # one read per scenario and model, however many FMUs run it
    for c in cases:
        if (c.scenario.path, c.model) not in references:
            references[c.scenario.path, c.model] = load_reference(c.scenario, c.model, reference_root)
    cases = [replace(c, reference=references[c.scenario.path, c.model],
                     profile=profile or default_profile(c.fmu, c.scenario)) for c in cases]
    for case in cases:
        case.bounds  # a missing profile is unusable input before anything runs
    return cases


def validate(scenario_paths=None, fmu_paths=None, dist="dist", reference=None, report="report",
             junit=None, jobs=2, timeout=None, harness=HARNESS, out=print, profile=None) -> int:
    if jobs < 1:
        raise InputError("--jobs", f"{jobs!r} must be at least 1")
    if timeout is not None and not timeout > 0:
        raise InputError("--timeout", f"{timeout!r} must be a positive number of seconds")
    scenarios = load_scenarios(scenario_paths, Path(harness))
    reference_root = Path(reference) if reference else None
    report = Path(report)
    protected = [Path(harness), Path(dist)] + [s.folder for s in scenarios]
    protected += [reference_root] if reference_root else []
    protected += [Path(p) for p in fmu_paths or []]  # an FMU given with --fmu may live anywhere
    check_output_location(report, protected, "the report")
    check_creatable(report, "--report")
    if junit:
        check_output_location(Path(junit), protected, "the JUnit file")
        check_creatable(Path(junit).parent, "--junit")
    if profile is not None and profile not in PROFILES:
        raise InputError("--profile", f"unknown profile {profile!r} (known: {', '.join(PROFILES)})")
    start_workers(report)
    cases = plan(scenarios, fmu_paths, Path(dist), reference_root, named_scenarios=bool(scenario_paths),
                 profile=profile)
    report.mkdir(parents=True, exist_ok=True)
    results = run_cases(cases, report, jobs=jobs, timeout=timeout, progress=Progress(len(cases)))
    index = write_index(results, report)
    if junit:
        write_junit(results, Path(junit))
    out(summary_table(results))
    # the thesis's Table 2.3: several FMUs against one measured set (--reference, or a
    # scenario's own reference file); not our committed references, which every FMU matches
    comparison = side_by_side([r for r in results if reference_root or r.case.scenario.reference])
    for text in (loop_metrics_table(results), failure_details(results), comparison):
        if text:
            out("\n" + text)
    passed = sum(r.passed for r in results)
    out(f"\nbounds: {profile_summary(results)}")
    out(f"\n{passed} passed, {len(results) - passed} failed; report: {index}")
    return EXIT_PASS if passed == len(results) else EXIT_FAIL


def profile_summary(results) -> str:
    """Which bound profile applied to how many cases, e.g. "strict profile (12 cases)"."""
    counts = {}
    for r in results:
        counts[r.case.profile] = counts.get(r.case.profile, 0) + 1
    return ", ".join(f"{name} profile ({n} case{'s' if n > 1 else ''})" for name, n in counts.items())


def regenerate(scenario_paths=None, update=False, out_dir="build/reference", harness=HARNESS,
               out=print) -> int:
    """Write reference data: into each case folder with `update`, else into `out_dir`, and
    say how far the fresh data are from the committed ones."""
    scenarios = load_scenarios(scenario_paths, Path(harness))
    if not update:
        check_output_location(Path(out_dir), [Path(harness)] + [s.folder for s in scenarios],
                              "regenerated reference data (without --update-reference)")
        check_creatable(Path(out_dir), "--out")
    for scenario in scenarios:
        for model in scenario.models:
            folder = scenario.folder if update else Path(out_dir) / scenario.name
            paths = write_reference(scenario, model, folder)
            line = f"{scenario.name} ({model}): wrote {paths['ref.csv']}"
            committed = scenario.folder / paths["ref.csv"].name
            if not update and committed.exists():
                difference = max_difference(paths["ref.csv"], committed)
                line += f"; max difference from the committed reference {difference:.3g}"
            out(line)
    return EXIT_PASS


def max_difference(fresh: Path, committed: Path) -> float:
    """Largest |fresh - committed| over the columns both have; inf when the rows differ."""
    new, old = read_csv(fresh), read_csv(committed)
    if len(new) != len(old):
        return float("inf")
    return max(float(np.max(np.abs(new[n] - old[n]))) for n in new.dtype.names if n in old.dtype.names)
