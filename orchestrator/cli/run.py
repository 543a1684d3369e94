"""``hydrocyl run SCENARIO``: one closed-loop run, its time series streamed to CSV, metrics JSON."""
from __future__ import annotations

import sys
from pathlib import Path

from hydrocyl.control.controller import DISTURBANCE_HOLDS, JERK_SOURCES, MASTER_SEMANTICS, MODES
from hydrocyl.control.pid_tuning import GAIN_UNITS
from hydrocyl.cosim.master import SIGNALS
from hydrocyl.cosim.scenario import NOISE_CASES, SCENARIO_DIR, load_scenario, parse_setting
from hydrocyl.cli.plot import plot
from hydrocyl.paths import DEFAULT_FMU
from hydrocyl.errors import UserError
from hydrocyl.studies.run import SERIES_FORMATS, stream_run


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "run", help="run one closed-loop scenario, write its time series (CSV) and metrics (JSON)",
        description="Run one closed-loop scenario: the plant FMU stepped every control period "
        "under the adaptive controller or a baseline. Writes OUT/<scenario>_<mode>[_noisy|_all_sensors].csv "
        "(every plant output, true values without the sensor noise, and controller signal, headed "
        "'name [unit]', streamed as the run goes; .arrow with --format arrow) and the "
        "matching .json (metrics; status 'running' until the run ends).")
    shipped = ", ".join(sorted(path.stem for path in SCENARIO_DIR.glob("*.toml")))
    parser.add_argument("scenario", help=f"a scenario file, or the name of a shipped one ({shipped})")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="settings",
                        help="set a key of the scenario, dotted (plant.m=70, duration=5, "
                        "controller.mode=fixed); VALUE is a TOML value; checked as the file's "
                        "own keys are; repeatable (docs/scenarios.md)")
    parser.add_argument("--mode", choices=MODES, help="controller mode (default: the scenario's)")
    noise = parser.add_mutually_exclusive_group()
    noise.add_argument("--noise", choices=NOISE_CASES, default="none",
                       help="seeded sensor noise: none (default), accelerometer (the scenario's [noise] "
                       "table), all_sensors (data-sheet levels on every sensor, models/sensors.toml)")
    noise.add_argument("--noisy", action="store_const", dest="noise", const="accelerometer",
                       help="the same as --noise accelerometer")
    parser.add_argument("--control-delay", type=int, metavar="STEPS",
                        help="computation delay: U computed from the samples at t_k reaches the valve "
                        "STEPS control periods later (default: the scenario's controller.control_delay, 0)")
    parser.add_argument("--jerk-source", choices=JERK_SOURCES,
                        help="the controller's observed jerk (default: the scenario's)")
    parser.add_argument("--disturbance-hold", choices=DISTURBANCE_HOLDS,
                        help="F_d to the plant held (zero) or with its derivative as a "
                        "first-order hold (first) (default: the scenario's)")
    parser.add_argument("--master", choices=MASTER_SEMANTICS,
                        help="the master's semantics: gauss_seidel (F_d and U set before the "
                        "plant's outputs are read and it steps), jacobi (every output read before "
                        "any input is set, as libcosim and fmpy do; U then reaches the valve one "
                        "period later), libcosim (jacobi on libcosim's clock of integer "
                        "nanoseconds), fmpy (jacobi from connections at zero, on fmpy's clock "
                        "of the steps added up) or omsimulator (gauss_seidel with U one period "
                        "later, on OMSimulator's clock of the steps added up) (default: the scenario's controller.master, "
                        "gauss_seidel; docs/sensors.md#the-master-semantics)")
    parser.add_argument("--controller-fmu", type=Path, metavar="FMU",
                        help="step this controller FMU (the adaptive modes; build/"
                        "AdaptiveController.fmu) in place of the Python controller, as a master "
                        "running the exported SSP does (docs/controller-fmu.md)")
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder (default: results)")
    parser.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"the plant FMU (default: {DEFAULT_FMU})")
    parser.add_argument("--format", choices=tuple(SERIES_FORMATS), default="csv",
                        help="the time series' file: csv (default), or arrow (Arrow IPC stream: "
                        "2.5 times smaller and faster to write, for long runs)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the files of a run there that did not end (killed or "
                        "interrupted); without it such a run is kept and the command refuses")
    parser.add_argument("--plot", action="store_true",
                        help="at the end, draw the run as hydrocyl plot does (OUT/<stem>.png)")
    parser.set_defaults(func=main)


def main(args) -> int:
    if args.control_delay is not None and args.control_delay < 0:
        raise UserError(f"--control-delay {args.control_delay}: must be 0 or more control periods")
    settings = dict(parse_setting(text) for text in args.settings)
    # the options that set one controller key go through the same checks as --set and the file
    settings |= {f"controller.{name}": value for name, value in (
        ("jerk_source", args.jerk_source), ("disturbance_hold", args.disturbance_hold),
        ("control_delay", args.control_delay), ("master", args.master)) if value is not None}
    scenario = load_scenario(args.scenario, overrides=settings).with_noise_case(args.noise)
    # A signal during the run ends it (status "interrupted"); one while the files are written
    # waits until they are.
    with SIGNALS.deferring():
        run = stream_run(scenario, args.out, mode=args.mode, noisy=args.noise != "none", fmu=args.fmu,
                         progress=True, series_format=args.format, overwrite=args.overwrite,
                         controller_fmu=args.controller_fmu)
    result, info, m = run.result, run.info, run.info["metrics"]
    noise = "" if result.noise == "none" else f" noise {result.noise}"
    print(f"{scenario.name} mode={result.mode}{noise}: {result.status}, "
          f"{result.steps} of {info['steps_planned']} steps; position error rms "
          f"{m['position_error_rms_m'] * 1e3:.4g} mm, max {m['position_error_max_m'] * 1e3:.4g} mm, "
          f"final {m['final_position_error_m'] * 1e3:.4g} mm")
    if info["null_metrics"]:
        key, reason = next(iter(info["null_metrics"].items()))
        print(f"{len(info['null_metrics'])} metrics undefined (null in the JSON), e.g. {key}: {reason}")
    if result.tuning:
        print("gains tuned for this plant (Ziegler-Nichols): " + ", ".join(
            f"{name} = {value:.5g} {GAIN_UNITS[name]}"
            for name, value in result.tuning.items()))
    print(f"wrote {run.series_path} and {run.json_path}")
    if args.plot and not run.problem:
        print(f"wrote {plot(run.json_path)}")
    for line in result.plant_messages[-5:]:
        print(f"plant: {line}", file=sys.stderr)
    if run.problem:
        print(f"hydrocyl: {run.problem}", file=sys.stderr)
    if result.status != "completed":
        print(f"hydrocyl: run {result.status}: {result.message}", file=sys.stderr)
        return 130 if result.status == "interrupted" else 1
    return 1 if run.problem else 0
