"""``hydrocyl validate-controller``: the controller FMU against the Python controller."""
from __future__ import annotations

from pathlib import Path

from hydrocyl.control.controller import ADAPTIVE_MODES
from hydrocyl.cosim.controller_fmu import DEFAULT_CONTROLLER_FMU
from hydrocyl.cosim.scenario import load_scenario
from hydrocyl.errors import UserError
from hydrocyl.studies.controller_fmu_validation import SCENARIOS, VARYING_TOLERANCE, cases, validate_case


def _command(args) -> int:
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration {args.duration}: must be positive")
    if not Path(args.controller_fmu).is_file():
        raise UserError(f"--controller-fmu {args.controller_fmu}: no such file (build it with "
                        "'hydrocyl build-fmu --model fmu_src/AdaptiveController --table "
                        "models/controller.toml')")
    for scenario in args.scenario:  # a bad name is refused before any run
        load_scenario(scenario)
    failed, largest = 0, {}
    print("scenario  mode     noise         steps  largest relative difference (column)   verdict")
    for scenario, mode, noise in cases(args.scenario, args.mode):
        result = validate_case(scenario, mode, noise, args.duration, args.controller_fmu)
        column, worst = max(result.differences.items(), key=lambda item: item[1])
        shown = "bit for bit" if not worst else f"{worst:.2g} ({column})"
        problems = result.problems
        failed += bool(problems)
        for name, difference in result.differences.items():
            largest[name] = max(largest.get(name, 0.0), difference)
        print(f"{scenario:9} {mode:8} {noise:13} {result.steps:5}  "
              f"{shown:38} {'FAILED: ' + '; '.join(problems) if problems else 'ok'}", flush=True)
    print("largest relative difference of each signal over these cases: "
          + ", ".join(f"{name} {difference:.2g}" for name, difference in largest.items()))
    print(f"{failed} case(s) failed; none and fixed must be bit for bit, varying within "
          f"{VARYING_TOLERANCE:g} of each column's largest magnitude")
    return 1 if failed else 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "validate-controller", help="validate the controller FMU against the Python controller",
        description="Run each scenario in each adaptive mode and noise case (none, accelerometer, "
        "all_sensors), "
        "through the master loop twice, with the Python controller and with the controller FMU "
        "in its place, and compare every recorded signal: bit for bit in the modes none and "
        "fixed, within a relative tolerance in the varying mode, where eq. 17's Gamma function "
        "differs between C and Python (docs/controller-fmu.md); exit 1 when a case fails.")
    parser.add_argument("--scenario", nargs="+", default=list(SCENARIOS), metavar="NAME",
                        help=f"scenarios (default: {' '.join(SCENARIOS)})")
    parser.add_argument("--mode", nargs="+", default=list(ADAPTIVE_MODES), choices=ADAPTIVE_MODES,
                        help="adaptive modes (default: all)")
    parser.add_argument("--duration", type=float, help="shorten every run to this (s)")
    parser.add_argument("--controller-fmu", default=str(DEFAULT_CONTROLLER_FMU),
                        help=f"the controller FMU (default {DEFAULT_CONTROLLER_FMU})")
    parser.set_defaults(func=_command)
