"""The `flexlink` command: a thin layer over the library.

Input a user can get wrong (an unknown model, a bad scenario, a missing FMU, a compiler that
fails) is one `error:` message on stderr and exit status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import __version__

EXIT_UNUSABLE_INPUT = 2


class UsageError(Exception):
    """Input the CLI refuses before running anything."""


def _build(args) -> int:
    from .build import build_all
    build_all(Path(args.out), args.model, progress=lambda line: print(line, flush=True))
    return 0


FOLDER_LISTING = 8  # entries named when --fmu is given a folder


def _check_fmu_paths(paths) -> None:
    from .inputs.fmu_archive import check_archive
    for path in paths or []:
        if Path(path).is_dir():
            entries = sorted(p.name for p in Path(path).iterdir())
            shown = ", ".join(entries[:FOLDER_LISTING]) + (", ..." if len(entries) > FOLDER_LISTING else "")
            raise UsageError(f"--fmu {path}: is a folder ({f'holding {shown}' if entries else 'empty'}); "
                             "pass an .fmu file, or --dist for a folder of built FMUs")
        if not Path(path).is_file():
            raise UsageError(f"--fmu {path}: no such file")
        check_archive(Path(path), f"--fmu {path}")


def _validate(args) -> int:
    from .harness.worker_server import start_workers
    start_workers(args.report)  # first: the workers' server imports while this process imports and plans
    from .harness.validate import validate
    _check_fmu_paths(args.fmu)
    return validate(scenario_paths=args.scenario, fmu_paths=args.fmu, dist=args.dist,
                    reference=args.reference, report=args.report, junit=args.junit,
                    jobs=args.jobs, timeout=args.timeout, harness=args.harness,
                    profile=args.profile)


def _reference(args) -> int:
    from .harness.validate import regenerate
    from .paths import is_installed_data
    if args.update_reference and is_installed_data(args.harness):
        raise UsageError(f"--update-reference would rewrite the scenarios installed with the "
                         f"package ({args.harness}); copy them and pass --harness COPY")
    return regenerate(scenario_paths=args.scenario, update=args.update_reference,
                      out_dir=args.out, harness=args.harness)


def _sweep(args) -> int:
    if not args.scheduler:
        from .sweep_server import start
        start(plots=args.out is not None)  # first: the local workers' server imports while this process does
    from .sweep import closing_text, sweep_to
    from .sweep.spec import load_spec
    from .inputs.errors import InputError
    for option, value in (("--workers", args.workers), ("--batch-size", args.batch_size)):
        if value is not None and value < 1:
            raise InputError(option, f"{value!r} must be at least 1")
    spec = load_spec(Path(args.spec))
    result = sweep_to(spec, args.out, args.scheduler, args.workers, args.batch_size, progress=True,
                      resume=args.resume)
    print(closing_text(result, Path(args.out)))
    return 0


def _crosscheck(args) -> int:
    from .crosscheck import dist_fmus, write_tree
    out = Path(args.out)
    if (out / "fmus").exists():
        raise UsageError(f"--out {out}: already holds a fmus/ tree; choose a new folder")
    try:
        fmus = dist_fmus(Path(args.dist)) if args.dist else None
    except FileNotFoundError as error:
        raise UsageError(f"--dist {args.dist}: {error}") from None
    try:
        folders = write_tree(out, fmus)
    except OSError as error:
        raise UsageError(f"--out {out}: {error.strerror or error} ({error.filename or out})") from None
    print(f"wrote {len(folders)} model folders under {out / 'fmus'}")
    return 0


def _docs(args) -> int:
    from .docs import update_pages
    pages = args.page or DOC_PAGES
    for page, changed in zip(pages, update_pages([Path(page) for page in pages])):
        print(f"{page}: {'interface tables updated' if changed else 'up to date'}")
    return 0


DOC_PAGES = ("docs/models.md", "docs/controllers.md")


def _user_errors(run):
    """Unusable input is one clear message and exit 2."""
    def guarded(args) -> int:
        from .build import UnknownModel
        from .inputs.errors import InputError
        from .build.toolchain import CompileError
        try:
            return run(args)
        except (UsageError, UnknownModel, InputError, CompileError) as error:
            print(f"error: {error}", file=sys.stderr)
            return EXIT_UNUSABLE_INPUT
    return guarded


def _harness_option(parser) -> None:
    from .paths import HARNESS
    parser.add_argument("--harness", default=str(HARNESS), type=Path,
                        help="folder of case folders (<case>/scenario.toml) to run instead of the "
                             "bundled scenarios")


def _fmu_names() -> list[str]:
    """What `build --model` takes: each model's pythonfmu, native and FMI 3.0 native FMU, and
    each controller's native and FMI 3.0 native FMU."""
    from .catalog import CONTROLLERS, MODELS
    from .ssp import SSP_FOLDER, ssp_cases
    return ([name for model in MODELS for name in (model, f"{model}_native", f"fmi3/{model}_native")]
            + [name for c in CONTROLLERS for name in (f"{c}_native", f"fmi3/{c}_native")]
            + [f"{SSP_FOLDER}/{case.name}" for case in ssp_cases()])


def parser() -> argparse.ArgumentParser:
    main_parser = argparse.ArgumentParser(prog="flexlink", description=__doc__.split("\n")[0])
    main_parser.add_argument("--version", action="version", version=f"flexlink-fmu {__version__}")
    commands = main_parser.add_subparsers(dest="command", required=True)

    build = commands.add_parser(
        "build", help="build every FMU: pythonfmu into OUT/python/, native C into OUT/native/ and OUT/fmi3/; "
                      "the closed-loop cases as SSP packages into OUT/ssp/",
        description="Build the FMUs: the pythonfmu FMI 2.0 co-simulation FMUs into OUT/python/, the "
                    "native C FMI 2.0 (co-simulation and Model Exchange) into OUT/native/ and the "
                    "native C FMI 3.0 into OUT/fmi3/, with binaries for every platform; then each closed-loop "
                    "case as an SSP 1.0 package (SystemStructure.ssd, the native FMUs, .ssv parameter sets) into OUT/ssp/.")
    build.add_argument("--out", default="dist", help="output folder (default: dist)")
    build.add_argument("--model", action="append", metavar="NAME",
                       help="build only this FMU (repeatable): " + ", ".join(_fmu_names()))
    build.set_defaults(run=_user_errors(_build))

    validate = commands.add_parser("validate", help="run every FMU on every validation scenario "
                                   "and compare with the reference data (exit 0 pass, 1 fail, 2 unusable input)",
                                   description="Run FMUs (those in --dist, or --fmu files) on validation "
                                   "scenarios and compare every checked output with the reference data; "
                                   "writes a report folder (index.html, plots, CSVs, FMU logs). Exit status "
                                   "0: every case passed, 1: a case failed, 2: unusable input.")
    validate.add_argument("--fmu", action="append", help="validate this FMU (repeatable) instead of dist/")
    validate.add_argument("--scenario", action="append", help="scenario file, case folder or the name of a case of --harness (repeatable; default: every case of --harness)")
    _harness_option(validate)
    validate.add_argument("--reference", help="folder of reference sets, one subfolder per case (default: the case folders)")
    validate.add_argument("--report", default="report", help="report folder (default: report)")
    validate.add_argument("--junit", help="write JUnit XML here")
    validate.add_argument("--dist", default="dist", help="folder of built FMUs (default: dist)")
    validate.add_argument("--jobs", type=int, default=2, help="cases run in parallel (default: 2)")
    validate.add_argument("--timeout", type=float, help="seconds per case (default: the scenario's, 120)")
    validate.add_argument("--profile", help="bound set: strict (our FMUs' default) or engineering (what "
                          "the printed data can resolve; the default for an FMU that is not ours)")
    validate.set_defaults(run=_user_errors(_validate))

    reference = commands.add_parser("reference", help="regenerate the reference data with the "
                                    "independent solver",
                                    description="Compute the reference data of the scenarios with the "
                                    "independent solver (scipy DOP853 on the continuous models) and say how "
                                    "far they are from the committed data; --update-reference rewrites them.")
    reference.add_argument("--update-reference", action="store_true",
                           help="overwrite the reference data in the case folders of --harness")
    reference.add_argument("--scenario", action="append", help="scenario file, case folder or case name (repeatable)")
    _harness_option(reference)
    reference.add_argument("--out", default="build/reference",
                           help="where to write without --update-reference, relative to the "
                                "current folder (default: build/reference)")
    reference.set_defaults(run=_user_errors(_reference))

    sweep = commands.add_parser("sweep", help="run an FMU over varied parameters on Dask and write "
                                "a table, plots and index.html (exit 2 on a bad spec)",
                                description="Run one FMU many times with parameters varied as the spec "
                                "says (grids, Latin hypercube or Monte Carlo draws), on a local Dask "
                                "cluster or a running scheduler; write the table of runs, statistics, "
                                "plots and index.html to --out. Exit 2 on a bad spec or option.")
    sweep.add_argument("spec", help="sweep spec (TOML)")
    sweep.add_argument("--out", required=True, help="results folder")
    sweep.add_argument("--scheduler", help="address of a running Dask scheduler (default: a local "
                       "cluster started for this sweep)")
    sweep.add_argument("--workers", type=int, help="worker processes of the local cluster (default: one per core; not with --scheduler)")
    sweep.add_argument("--batch-size", type=int, help="runs per Dask task (default: batches that shrink towards the end, "
                       "so that the workers finish together)")
    sweep.add_argument("--resume", action="store_true", help="continue a sweep of the same spec that stopped "
                       "before it finished: keep the rows it left in OUT/samples.parts/ and run the rest")
    sweep.set_defaults(run=_user_errors(_sweep))

    crosscheck = commands.add_parser(
        "crosscheck", help="write every native FMU with its input, reference and options as the FMI "
                           "cross-check repository lays them out (docs/interfaces.md)",
        description="Write every native FMU (FMI 2.0 and 3.0, co-simulation and Model Exchange, each "
                    "platform it carries) with the pulse case's input, reference and options, a ReadMe "
                    "and the licence, in the layout of the FMI cross-check repository.")
    crosscheck.add_argument("--out", required=True, help="folder to write fmus/<FMI version>/... into")
    crosscheck.add_argument("--dist", help="take the FMUs from this folder (as `flexlink build` writes it) "
                                           "instead of building them")
    crosscheck.set_defaults(run=_user_errors(_crosscheck))

    docs = commands.add_parser("docs", help="regenerate the interface tables of docs/models.md and "
                               "docs/controllers.md",
                               description="Rewrite the generated interface tables of docs/models.md and "
                               "docs/controllers.md from the interfaces (in a checkout of the project).")
    docs.add_argument("--page", action="append",
                      help="a page holding generated blocks, instead of the two (may be repeated)")
    docs.set_defaults(run=_user_errors(_docs))
    return main_parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
