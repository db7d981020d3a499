"""The `flexlink` command: a thin layer over the library."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _build(args) -> int:
    from .build import build_all
    for fmu in build_all(Path(args.out), args.model or None):
        print(f"built {fmu}")
    return 0


def _validate(args) -> int:
    from .harness.validate import validate
    return validate(scenario_paths=args.scenario, fmu_paths=args.fmu, dist=args.dist,
                    reference=args.reference, report=args.report, junit=args.junit,
                    jobs=args.jobs, timeout=args.timeout)


def _reference(args) -> int:
    from .harness.validate import regenerate
    return regenerate(scenario_paths=args.scenario, update=args.update_reference, out_dir=args.out)


def _docs(args) -> int:
    from .docs import update_page
    changed = update_page(Path(args.page))
    print(f"{args.page}: {'interface tables updated' if changed else 'up to date'}")
    return 0


def _harness_errors(run):
    """Unusable input (a bad scenario, CSV or option) is one clear message and exit 2."""
    def guarded(args) -> int:
        from .harness.errors import HarnessInputError
        try:
            return run(args)
        except HarnessInputError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
    return guarded


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="flexlink", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    build = commands.add_parser(
        "build", help="build every FMU: pythonfmu into OUT/python/, native C into OUT/native/")
    build.add_argument("--out", default="dist", help="output folder (default: dist)")
    build.add_argument("--model", action="append", help="build only this model identifier")
    build.set_defaults(run=_build)

    validate = commands.add_parser("validate", help="run every FMU on every validation scenario "
                                   "and compare with the reference data (exit 0 pass, 1 fail, 2 unusable input)")
    validate.add_argument("--fmu", action="append", help="validate this FMU (repeatable) instead of dist/")
    validate.add_argument("--scenario", action="append", help="scenario file or case folder (repeatable; default: all of harness/)")
    validate.add_argument("--reference", help="folder of reference sets, one subfolder per case (default: harness/)")
    validate.add_argument("--report", default="report", help="report folder (default: report)")
    validate.add_argument("--junit", help="write JUnit XML here")
    validate.add_argument("--dist", default="dist", help="folder of built FMUs (default: dist)")
    validate.add_argument("--jobs", type=int, default=2, help="cases run in parallel (default: 2)")
    validate.add_argument("--timeout", type=float, help="seconds per case (default: the scenario's, 120)")
    validate.set_defaults(run=_harness_errors(_validate))

    reference = commands.add_parser("reference", help="regenerate the reference data with the "
                                    "independent solver")
    reference.add_argument("--update-reference", action="store_true",
                           help="overwrite the committed reference data under harness/")
    reference.add_argument("--scenario", action="append", help="scenario file or case folder (repeatable)")
    reference.add_argument("--out", default="build/reference",
                           help="where to write without --update-reference (default: build/reference)")
    reference.set_defaults(run=_harness_errors(_reference))

    docs = commands.add_parser("docs", help="regenerate the interface tables of docs/models.md")
    docs.add_argument("--page", default="docs/models.md",
                      help="the page holding the generated block (default: docs/models.md)")
    docs.set_defaults(run=_docs)

    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
