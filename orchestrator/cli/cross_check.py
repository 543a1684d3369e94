"""``hydrocyl cross-check --out DIR``: the FMUs with reference results in the FMI cross-check
repository's layout, checked as that repository checks a submission."""
from __future__ import annotations

import sys
from pathlib import Path

from hydrocyl.studies.cross_check import cross_check


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "cross-check", help="write the FMUs with reference results in the FMI cross-check "
        "repository's layout",
        description="Write every shipped FMU with an experiment in models/cross_check.toml (the "
        "plant's, FMI 2.0 and 3.0) for co-simulation and model exchange and each platform it "
        "has a binary for, with its inputs, reference results, "
        "simulation options and a ReadMe, to OUT/fmus/<FMI version>/<cs|me>/<platform>/"
        "hydrocyl/<version>/<model>/, the layout of the Modelica Association's FMI cross-check "
        "repository; then check every folder with fmpy's validator of that repository "
        "(fmpy.cross_check.validate_vendor_repo) and exit 1 when it finds a problem.")
    parser.add_argument("--out", type=Path, default=Path("."),
                        help="the folder that gets fmus/ (default: the current directory)")
    parser.set_defaults(func=main)


def main(args) -> int:
    checked = cross_check(args.out)
    problems = [problem for found in checked.values() for problem in found]
    for problem in problems:
        print(f"hydrocyl: {problem}", file=sys.stderr)
    print(f"wrote {len(checked)} cross-check folders under {args.out / 'fmus'}; fmpy's "
          f"validate_test_fmu found {len(problems)} problems")
    return 1 if problems else 0
