"""``hydrocyl identify DATA.csv ... --parameters NAMES --out DIR``: fit the plant FMU's
parameters to recorded experiments (docs/identification.md)."""
from __future__ import annotations

import math
from pathlib import Path

from hydrocyl.cli.sweep import add_executor_options, make_executor, option
from hydrocyl.cosim.plant import INPUT_HOLDS
from hydrocyl.errors import UserError
from hydrocyl.models import ranges
from hydrocyl.paths import DEFAULT_FMU
from hydrocyl.studies.identification.data import FITTED_SIGNALS, noise_levels, read_experiment
from hydrocyl.studies.identification.fit import (FIT_RTOL, SHOOTING_SIGNALS, FitProblem,
                                                 check_fitted)
from hydrocyl.models.parameters import default_parameters
from hydrocyl.studies.identification.report import (CHECKED_RESIDUAL_LIMIT, INTERVALS_CHECKED,
                                                    friction_model_name, interval_text, plot_fit, summary,
                                                    write_scenario, write_summary)
from hydrocyl.studies.identification.bootstrap import bootstrap, check_bootstrap, with_bootstrap
from hydrocyl.studies.identification.starts import fit_from_starts
from hydrocyl.studies.identification.uncertainty import analyse
from hydrocyl.studies.run import output_folder


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "identify", help="fit the plant FMU's parameters to recorded experiments (output error)",
        description="Fit the named parameters of the plant FMU to one or more recorded experiments "
        "at once: the FMU simulated with each recording's inputs U and F_d, least squares on the "
        "measured outputs scaled by their noise levels, each experiment's initial state (y, p_A, "
        "p_B at rest) estimated too. Writes OUT/identified.json (values, 95 %% intervals, "
        "correlations, residuals, FMU runs, time), OUT/<experiment>_fit.png and OUT/identified.toml "
        "(a scenario on the identified plant).")
    parser.add_argument("data", nargs="+", type=Path,
                        help="recordings: CSV headed 'name [unit]', time first, then U and F_d, then "
                        f"any of {', '.join(FITTED_SIGNALS)} (as hydrocyl run and hydrocyl experiment write)")
    parser.add_argument("--parameters", required=True, metavar="NAME,NAME,...",
                        help="the plant parameters to fit (names of models/plant.toml)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="settings",
                        help="a plant parameter of the fitted model other than plant.toml's default, "
                        "fixed (e.g. friction_model=1); repeatable")
    parser.add_argument("--start", action="append", default=[], metavar="NAME=VALUE",
                        help="a fitted parameter's starting value (default: plant.toml's); repeatable")
    parser.add_argument("--noise", action="append", default=[], metavar="SIGNAL=STD",
                        help="a signal's noise level, SI (default: estimated from each recording's "
                        "differences); repeatable")
    parser.add_argument("--hold", choices=tuple(INPUT_HOLDS), default="zero",
                        help="the inputs between two samples: held (zero, default: a controller's "
                        "DAC holds them) or linear (first)")
    parser.add_argument("--rtol", type=float, default=FIT_RTOL,
                        help=f"the embedded solver's tolerance during the fit (default: {FIT_RTOL:g})")
    parser.add_argument("--shooting", type=float, default=None, metavar="SECONDS",
                        help="multiple shooting: cut each recording into segments of SECONDS, each "
                        "simulated from its own estimated state, tied by continuity residuals (for "
                        "the static friction model's stick-slip; needs y, p_A and p_B recorded; "
                        "default: off, one simulation per recording)")
    parser.add_argument("--max-evaluations", type=int, default=60,
                        help="the most residual evaluations of the fit (default: 60)")
    parser.add_argument("--starts", type=int, default=1, metavar="N",
                        help="fit from N starts, the first the --start values, the others spread "
                        "about them by some 10 %%, and keep the ending of least cost (for the "
                        "static friction model's rough cost; default: 1)")
    parser.add_argument("--bootstrap", type=int, default=0, metavar="N",
                        help="the intervals from N refits, from the fit's start, to data resampled "
                        "from the fit (a parametric bootstrap), not from the Jacobian; for the "
                        "static friction model, whose Jacobian intervals are too narrow (default: "
                        "0, none)")
    parser.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"the plant FMU (default: {DEFAULT_FMU})")
    parser.add_argument("--no-plot", action="store_true", help="write no plots")
    add_executor_options(parser)
    parser.set_defaults(func=main)


def assignments(option_name: str, texts: list[str]) -> dict[str, float]:
    """NAME=VALUE options as floats; a UserError for a malformed one."""
    values = {}
    for text in texts:
        name, equals, value = text.partition("=")
        name = name.strip()
        if not equals or not name:
            raise UserError(f"{option_name} {text[:60]!r}: expected NAME=VALUE")
        try:
            number = float(value)
        except ValueError:
            raise UserError(f"{option_name} {name}: {value.strip()[:40]!r} is not a number") from None
        if not math.isfinite(number):
            raise UserError(f"{option_name} {name}: {value.strip()} is not a finite number")
        if name in values:
            raise UserError(f"{option_name} {name}: given twice")
        values[name] = number
    return values


def parse_names(text: str) -> list[str]:
    """--parameters' names, checked (fittable, each once)."""
    names = [name.strip() for name in text.split(",") if name.strip()]
    check_fitted(names, {}, {})
    return names


def parse(args) -> tuple[list[str], dict, dict, dict]:
    """The fitted names, starts, fixed values and given noise levels, checked."""
    names = [name.strip() for name in args.parameters.split(",") if name.strip()]
    start, fixed = assignments("--start", args.start), assignments("--set", args.settings)
    check_fitted(names, start, fixed)
    noise = assignments("--noise", args.noise)
    for name, value in noise.items():
        if name not in FITTED_SIGNALS:
            raise UserError(f"--noise {name}: no fitted signal (signals: {', '.join(FITTED_SIGNALS)})")
        option("--noise", value)
    wrong = ranges.PLANT["rtol"].problem(args.rtol)
    if wrong:
        raise UserError(f"--rtol {args.rtol!r} {wrong}")
    option("--max-evaluations", args.max_evaluations)
    if args.shooting is not None:
        option("--shooting", args.shooting)
    option("--bootstrap", args.bootstrap)
    option("--starts", args.starts)
    check_bootstrap("--bootstrap", args.bootstrap, args.shooting)
    return names, start, fixed, noise


def check_shooting_data(seconds: float, experiments) -> None:
    """A UserError of one line for recordings multiple shooting cannot start its segments from:
    a segment shorter than a sampling step, or a state's signal not recorded."""
    for experiment in experiments:
        missing = [name for name in SHOOTING_SIGNALS if name not in experiment.measured]
        if missing:
            raise UserError(f"{experiment.path}: --shooting needs {', '.join(SHOOTING_SIGNALS)} "
                            f"recorded (its segments start from them); {missing[0]!r} is not")
        if seconds < experiment.step:
            raise UserError(f"--shooting {seconds:g}: shorter than {experiment.path}'s sampling "
                            f"step {experiment.step:g} s")


def print_starts(endings: list[dict]) -> None:
    """A line for each start's ending, the kept one marked."""
    kept = min((e for e in endings if "cost" in e), key=lambda e: e["cost"])
    for k, ending in enumerate(endings, 1):
        if "failed" in ending:
            print(f"  start {k}: failed: {ending['failed']}")
            continue
        print(f"  start {k}: cost {ending['cost']:.6g}, worst residual {ending['worst_rms_over_noise']:.3g} "
              f"times its noise, {'converged' if ending['converged'] else 'NOT converged'}, "
              f"{ending['fmu_runs']} FMU runs" + ("  (kept)" if ending is kept else ""))


def main(args) -> int:
    names, start, fixed, noise = parse(args)
    experiments = [read_experiment(path) for path in args.data]
    seen = {}
    for experiment in experiments:
        if experiment.name in seen:
            raise UserError(f"{experiment.path}: the same name as {seen[experiment.name]}: recordings "
                            "are told apart by their file names")
        seen[experiment.name] = experiment.path
    if args.shooting is not None:
        check_shooting_data(args.shooting, experiments)
    levels = noise_levels(experiments, noise)
    if not args.scheduler and not Path(args.fmu).exists():
        raise UserError(f"no FMU at {args.fmu} (build it with 'hydrocyl build-fmu')")
    out = output_folder(args.out)
    defaults = default_parameters()
    problem = FitProblem(experiments, tuple(names), {n: start.get(n, defaults[n]) for n in names},
                         defaults | fixed, levels, str(Path(args.fmu).resolve()), args.hold, args.rtol,
                         args.shooting)
    executor = make_executor(args)
    rows = sum(e.rows for e in experiments)
    shooting = (f", multiple shooting in {len(problem.segment_keys())} segments of "
                f"{args.shooting:g} s" if args.shooting is not None else "")
    print(f"identify {', '.join(names)} from {len(experiments)} recordings ({rows} samples), "
          f"{len(problem.unknowns)} unknowns with the initial states{shooting}, on the {executor.label}")
    from tqdm import tqdm
    bar = tqdm(desc="identify", unit="FMU run", disable=None)
    try:
        outcome, endings = fit_from_starts(problem, args.starts, executor, args.max_evaluations, bar)
        bar.close()
        analysis = analyse(outcome)
        if args.bootstrap:
            with tqdm(total=args.bootstrap, desc="bootstrap", unit="refit", disable=None) as refits:
                analysis = with_bootstrap(analysis, bootstrap(outcome, args.bootstrap, args.max_evaluations,
                                                              executor, refits))
    finally:
        bar.close()
        executor.close()
    info = summary(outcome, analysis, executor.label, fixed, endings)
    print(f"{'converged' if outcome.converged else 'NOT converged'}: {outcome.message} "
          f"({outcome.evaluations} evaluations, {outcome.jacobians} Jacobians, {outcome.fmu_runs} "
          f"FMU runs, {outcome.seconds:.1f} s)")
    if args.starts > 1:
        print_starts(endings)
    intervals = info["intervals"]
    if "bootstrap_failed" in intervals:
        print(f"  {intervals['bootstrap_failed']}: the intervals are the Jacobian's")
    if intervals["method"] == "bootstrap":
        print(f"  the intervals from a bootstrap of {intervals['refits']} refits"
              + (f" ({intervals['flagged']} more flagged by the structure check, left out)" if intervals["flagged"] else "")
              + (f" ({len(intervals['failed'])} failed: {intervals['failed'][0]})" if intervals["failed"] else ""))
    for name, entry in info["parameters"].items():
        low, high = entry["ci95"]
        print(f"  {name} = {entry['value']:.6g} {entry['unit']}   95 %: "
              f"{interval_text(entry['value'], low, high)}")
    for pair in info["poorly_identifiable"]:
        a, b = pair["parameters"]
        print(f"  poorly identifiable: {a} and {b}, correlation {pair['correlation']:+.3f}")
    structure = info["structure"]
    worst = structure["worst"]
    verdict = ("the model does NOT explain the data (a wrong structure?)" if structure["flagged"]
               else "the residuals are at the noise level")
    print(f"  residuals: {verdict}: worst {worst['experiment']} {worst['signal']}, RMS "
          f"{worst['rms_over_noise']:.3g} times its noise (limit {structure['limit']:g})")
    if not info["intervals_checked"]:
        model = friction_model_name(fixed)
        starts = INTERVALS_CHECKED.get((model, intervals["method"]))
        if structure["flagged"]:
            print("  note: the fit is flagged, so its intervals mean nothing and are not checked")
        elif starts and len(endings) >= starts:
            print(f"  note: the worst residual is {worst['rms_over_noise']:.3g} times its noise, above the "
                  f"{CHECKED_RESIDUAL_LIMIT:g} the Monte Carlo's fits ended within: the fit may have stopped in "
                  "a pit of the cost near the truth (more --starts may find a better ending); its intervals "
                  "are not checked (docs/identification.md)")
        else:
            fewer = f" with fewer than {starts} starts (--starts)" if starts else ""
            print(f"  note: the intervals ({intervals['method']}) are not checked for the {model} friction "
                  f"model by hydrocyl identify-study's Monte Carlo{fewer} (docs/identification.md)")
    print(f"wrote {write_summary(info, out)}, {write_scenario(info, out)}")
    if not args.no_plot:
        print("wrote " + ", ".join(str(p) for p in plot_fit(outcome, out)))
    return 0
