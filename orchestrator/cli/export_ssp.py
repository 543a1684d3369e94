"""``hydrocyl export-ssp SCENARIO --mode MODE [--noisy] --out FILE.ssp``: a scenario's closed
loop as an SSP 1.0 file (hydrocyl.cosim.ssp)."""
from __future__ import annotations

from pathlib import Path

from hydrocyl.control.controller import ADAPTIVE_MODES
from hydrocyl.cosim.controller_fmu import DEFAULT_CONTROLLER_FMU
from hydrocyl.cosim.scenario import NOISE_CASES, SCENARIO_DIR, load_scenario, parse_setting
from hydrocyl.cosim.ssp import export_ssp
from hydrocyl.errors import UserError
from hydrocyl.studies.ssp_runs import (MASTERS, RUNNERS, SAME_SEMANTICS, omsimulator_binary,
                                       positions_compared, python_run)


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
        "(Jacobi), as hydrocyl run --master jacobi does, and hydrocyl run --master fmpy and "
        "--master libcosim add each one's start and clock. OMSimulator, where a binary of it is "
        "on PATH or in $OMSIMULATOR, runs it as hydrocyl run --master omsimulator does.")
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
                        "0 and 1 and with --master jacobi, and beside that of hydrocyl run "
                        "with the master's semantics (--master fmpy, --master libcosim, "
                        "--master omsimulator), with the SSP's controller FMU "
                        "(--controller-fmu) and with the Python controller, and whether the "
                        "positions are bit for bit equal (docs/controller-fmu.md#third-party-masters)")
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
    for run in runs:
        print(f"RMS tracking error over t_1 ... t_{steps}: {run.rms(steps):.4g} m  ({run.master})")
    for master in args.run:
        tool = RUNNERS[master](out, scenario.duration, delta)
        print(f"RMS tracking error over t_1 ... t_{len(tool.error)}: {tool.rms():.4g} m  ({tool.master})")
        for controller_fmu in (DEFAULT_CONTROLLER_FMU, None):  # the SSP's controller, Python's
            same = python_run(scenario, noisy, controller_fmu=controller_fmu,
                              **SAME_SEMANTICS[master])
            print(f"  {same.rms():.4g} m  ({same.master}): {positions_compared(tool, same)}")
    return 0
