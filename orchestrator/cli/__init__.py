"""The one entry point of the project: ``hydrocyl COMMAND ...`` (or ``python -m hydrocyl``).

Each command lives in its own module, which provides ``register(subparsers)``; the module adds its
sub-parser and sets ``func`` (called with the parsed arguments, returns the exit code).
"""
from __future__ import annotations

import argparse
import importlib
import sys

from hydrocyl import __version__
from hydrocyl.errors import UserError

# Modules that provide commands, in the order ``--help`` lists them.
COMMAND_MODULES = (
    "hydrocyl.cli.build_fmu",
    "hydrocyl.cli.validate",
    "hydrocyl.cli.validate_controller",
    "hydrocyl.cli.export_fmu",
    "hydrocyl.cli.cross_check",
    "hydrocyl.cli.export_ssp",
    "hydrocyl.cli.run",
    "hydrocyl.cli.plot",
    "hydrocyl.cli.reproduce",
    "hydrocyl.cli.sweep",
    "hydrocyl.cli.contest",
    "hydrocyl.cli.friction_study",
    "hydrocyl.cli.realism_study",
    "hydrocyl.cli.stiff_study",
    "hydrocyl.cli.input_hold_study",
    "hydrocyl.cli.experiment",
    "hydrocyl.cli.identify",
    "hydrocyl.cli.identify_study",
    "hydrocyl.cli.bench",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hydrocyl",
        description="Hydraulic cylinder with LuGre friction: plant FMU, adaptive controller, "
        "reproduction of Tar, Rudas, Bito, Kosuge.",
    )
    parser.add_argument("--version", action="version", version=f"hydrocyl {__version__}")
    subparsers = parser.add_subparsers(title="commands", metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except UserError as error:
        print(f"hydrocyl: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hydrocyl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
