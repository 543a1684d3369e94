"""``hydrocyl export-ssp SCENARIO --mode MODE [--noisy] --out FILE.ssp``: a scenario's closed
loop as an SSP 1.0 file (hydrocyl.cosim.ssp)."""
from __future__ import annotations

from pathlib import Path

from hydrocyl.control.controller import ADAPTIVE_MODES
from hydrocyl.cosim.scenario import NOISE_CASES, SCENARIO_DIR, load_scenario, parse_setting
from hydrocyl.cosim.ssp import export_ssp
from hydrocyl.errors import UserError
from hydrocyl.studies.ssp_runs import MASTERS, RUNNERS, omsimulator_binary, python_run


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "export-ssp", help="write a scenario's closed loop (plant, controller and scenario FMUs) "
        "as an SSP 1.0 file",
        description="Write the closed loop of a scenario as an SSP 1.0 file: the plant FMU, the "
        "controller FMU (the adaptive modes) and the FMU of the scenario's nominal trajectory "
        "and disturbance, their connections, the scenario's parameters as parameter bindings, "
        "and DefaultExperiment with the duration and the control period as the fixed step "
        "(docs/controller-fmu.md). fmpy (fmpy.ssp.simulation.simulate_ssp) and libcosim "
        "(CosimExecution.from_ssp_file) run it; both step every FMU from the outputs at t_k "
        "(Jacobi), as hydrocyl run --master jacobi does. OMSimulator, where a binary of it is on "
        "PATH or in $OMSIMULATOR, runs it as hydrocyl run --control-delay 1 does.")
    shipped = ", ".join(sorted(path.stem for path in SCENARIO_DIR.glob("*.toml")))
    parser.add_argument("scenario", help=f"a scenario file, or the name of a shipped one ({shipped})")
    parser.add_argument("--mode", choices=ADAPTIVE_MODES,
                        help="controller mode (default: the scenario's)")
    noise = parser.add_mutually_exclusive_group()
    noise.add_argument("--noise", choices=NOISE_CASES, default="none",
                       help="the sensor noise the controller FMU applies (as hydrocyl run's)")
    noise.add_argument("--noisy", action="store_const", dest="noise", const="accelerometer",
                       help="the same as --noise accelerometer")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="settings",
                        help="set a key of the scenario, as hydrocyl run --set; repeatable")
    parser.add_argument("--out", type=Path, required=True, help="the SSP file to write")
    parser.add_argument("--run", nargs="+", choices=MASTERS, default=[], metavar="MASTER",
                        help=f"then run the SSP in these masters ({', '.join(MASTERS)}) and print "
                        "each one's RMS tracking error beside hydrocyl run's with --control-delay "
                        "0 and 1 and with --master jacobi "
                        "(docs/controller-fmu.md#third-party-masters)")
    parser.set_defaults(func=main)


def main(args) -> int:
    if args.out.suffix != ".ssp":
        raise UserError(f"--out {args.out}: an SSP file's name ends in .ssp")
    settings = dict(parse_setting(text) for text in args.settings)
    scenario = load_scenario(args.scenario, overrides=settings).with_noise_case(args.noise)
    if args.mode is not None:
        scenario = scenario.with_mode(args.mode)
    if "omsimulator" in args.run:
        omsimulator_binary()
    noisy = args.noise != "none"
    out = export_ssp(scenario, noisy, args.out)
    delta = scenario.controller.delta
    print(f"wrote {out}: {scenario.name}, mode {scenario.controller.mode}, noise {args.noise}, "
          f"{scenario.duration:g} s in steps of {delta:g} s")
    steps = round(scenario.duration / delta)
    runs = ([python_run(scenario, noisy, delay) for delay in (0, 1)]
            + [python_run(scenario, noisy, master="jacobi")]) if args.run else []
    runs += [RUNNERS[master](out, scenario.duration, delta) for master in args.run]
    for run in runs:
        print(f"RMS tracking error over t_1 ... t_{steps}: {run.rms(steps):.4g} m  ({run.master})")
    return 0
