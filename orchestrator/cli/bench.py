"""``hydrocyl bench TARGET``: speed measured as ratios side by side in one run.

Each target lives in its own module, which provides ``register_bench(subparsers)``.
"""
from __future__ import annotations

import argparse
import importlib

BENCH_MODULES = (
    "hydrocyl.cli.bench_loop",
    "hydrocyl.cli.bench_sweep",
    "hydrocyl.cli.bench_plant",
    "hydrocyl.cli.bench_compiled",
)


def positive_int(text: str) -> int:
    """argparse type of --repeats and the like: a whole number of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is less than 1")
    return value


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bench", help="measure speed as ratios side by side in one run",
        description="Speed benchmarks. Each prints ratios measured side by side in one run "
        "(the machines are shared and noisy, so absolute times mean little).")
    targets = parser.add_subparsers(title="targets", metavar="TARGET")
    for module_name in BENCH_MODULES:
        importlib.import_module(module_name).register_bench(targets)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])
