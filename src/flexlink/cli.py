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


def _smoke(args) -> int:
    from .smoke import smoke_all
    return smoke_all(Path(args.dist))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="flexlink", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    build = commands.add_parser("build", help="build every FMU into DIR (default dist/)")
    build.add_argument("--out", default="dist", help="output folder (default: dist)")
    build.add_argument("--model", action="append", help="build only this model identifier")
    build.set_defaults(run=_build)

    smoke = commands.add_parser("smoke", help="run every built FMU once on a short input")
    smoke.add_argument("--dist", default="dist")
    smoke.set_defaults(run=_smoke)

    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
