"""``hydrocyl identify-study --out DIR``: the identification's Monte Carlo coverage of its
intervals, the solver's error at the fit's tolerance, and the parallel Jacobian's speed-up
(docs/identification.md)."""
from __future__ import annotations

import os
from pathlib import Path

from hydrocyl.cli.experiment import parse_pass_speeds, speeds_text
from hydrocyl.cli.identify import assignments, parse_names
from hydrocyl.cli.sweep import make_executor, add_executor_options, option
from hydrocyl.errors import UserError
from hydrocyl.models import ranges
from hydrocyl.models.parameters import FRICTION_MODELS
from hydrocyl.paths import DEFAULT_FMU
from hydrocyl.studies.identification.bootstrap import check_bootstrap
from hydrocyl.studies.identification.coverage import run_coverage, timing, tolerance_check
from hydrocyl.studies.identification.design import (EXAMPLE_CYLINDER, PASS_SPEEDS,
                                                    PROGRAMME_DURATION, STATIC_PASS_SPEEDS)
from hydrocyl.studies.identification.fit import check_fitted
from hydrocyl.studies.identification.report import plot_coverage
from hydrocyl.studies.output_files import write_json
from hydrocyl.studies.run import output_folder

SEVEN = ",".join(EXAMPLE_CYLINDER)
STATIC_BOOTSTRAP = 8  # refits: each fit of the static Monte Carlo takes STATIC_STARTS + 8 fits
STATIC_STARTS = 4
STRIBECK = float({name: value for value, name in FRICTION_MODELS.items()}["Stribeck"])  # the static model


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "identify-study", help="check the identification: coverage of its intervals, solver error, speed-up",
        description="A seeded Monte Carlo of FITS fits to synthetic recordings of the example "
        "cylinder (both programmes of hydrocyl experiment, DURATION each, noise seeds SEED, SEED+1, "
        "...): how often each 95 %% interval covers the truth, the parameters' and the initial "
        "states' (OUT/coverage.json, OUT/coverage.png); the same for the static friction model "
        "(OUT/static/, STATIC_FITS fits, its passes at STATIC_PASS_SPEEDS, each fit from "
        "STATIC_STARTS starts, its intervals from a bootstrap of STATIC_BOOTSTRAP refits); "
        "the solver's error at the fit's tolerance against the sensors' noise; and the full fit "
        "of 8 s programmes with one Jacobian serial and parallel side by side (OUT/timing.json).")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--parameters", default=SEVEN, metavar="NAME,NAME,...",
                        help=f"the fitted parameters (default: {SEVEN})")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="settings",
                        help="a plant parameter of both the recordings and the fitted model other "
                        "than plant.toml's default (e.g. friction_model=1); repeatable")
    parser.add_argument("--fits", type=int, default=40, help="fits of the Monte Carlo (default: 40)")
    parser.add_argument("--static-fits", type=int, default=12,
                        help="fits of the same Monte Carlo with the static friction model "
                        "(friction_model = Stribeck) in OUT/static/; 0: none (default: 12)")
    parser.add_argument("--static-pass-speeds", default=speeds_text(STATIC_PASS_SPEEDS), metavar="V,V,...",
                        help="the static model's passes, m/s: faster than the band where its "
                        f"force falls with speed (default: {speeds_text(STATIC_PASS_SPEEDS)})")
    parser.add_argument("--static-bootstrap", type=int, default=STATIC_BOOTSTRAP, metavar="N",
                        help="the static model's intervals from a bootstrap of N refits (hydrocyl "
                        f"identify --bootstrap); 0: the Jacobian's (default: {STATIC_BOOTSTRAP})")
    parser.add_argument("--static-starts", type=int, default=STATIC_STARTS, metavar="N",
                        help="each of the static model's fits from N starts (hydrocyl identify "
                        f"--starts; default: {STATIC_STARTS})")
    parser.add_argument("--duration", type=float, default=2.0,
                        help="each programme's duration in the Monte Carlo, s (default: 2)")
    parser.add_argument("--seed", type=int, default=1, help="the first fit's noise seed (default: 1)")
    parser.add_argument("--max-evaluations", type=int, default=60,
                        help="the most residual evaluations of each fit (default: 60)")
    parser.add_argument("--no-timing", action="store_true",
                        help="only the Monte Carlo: no tolerance check, no timing of the full fit")
    parser.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"the plant FMU (default: {DEFAULT_FMU})")
    add_executor_options(parser)
    parser.set_defaults(func=main)


def coverage_study(names, fixed: dict, fits: int, pass_speeds, refits: int, starts: int, args,
                   fmu: str, executor, out: Path) -> None:
    """One Monte Carlo: run, written to OUT/coverage.json and .png, its shares printed."""
    from tqdm import tqdm
    model = "the static friction model" if fixed.get("friction_model") == STRIBECK else "LuGre"
    print(f"identify-study: {fits} fits of {', '.join(names)} ({model}) to {args.duration:g} s "
          f"programmes, passes at {speeds_text(pass_speeds)} m/s, {starts} start{'s' * (starts > 1)} "
          "each, intervals from "
          + (f"a bootstrap of {refits} refits" if refits else "the Jacobian") + f", on the {executor.label}")
    with tqdm(total=fits, desc="coverage", unit="fit", disable=None) as bar:
        coverage = run_coverage(names, fixed, fits, args.seed, args.duration, fmu, executor,
                                args.max_evaluations, bar, pass_speeds, refits, starts)
    write_json(coverage, out / "coverage.json")
    plot_coverage(coverage, out / "coverage.png")
    print(f"{coverage['converged']} of {fits} fits converged, {coverage['structure_flagged']} flagged")
    if refits:
        intervals = coverage["intervals"]
        print(f"the bootstrap left out {intervals['flagged']} of {fits * refits} refits, flagged by the "
              f"structure check; {intervals['without_intervals']} fits had too few refits for intervals")
    print_shares(coverage, "the fits")
    unflagged = coverage["unflagged"]
    if unflagged["fits"] and coverage["structure_flagged"]:
        print_shares(unflagged, f"the {unflagged['fits']} unflagged fits")
    if unflagged["fits"]:
        print(f"the {unflagged['fits']} unflagged fits' largest relative error: " + ", ".join(
            f"{name} {error:.2g}" for name, error in unflagged["largest_relative_error"].items()))
    print(f"wrote {out / 'coverage.json'}, {out / 'coverage.png'}")


def print_shares(counted: dict, which: str) -> None:
    low, high = counted["expected_range"]
    print(f"{which}: a true 95 % interval covers the truth in {low:.0%}-{high:.0%} of {counted['fits']} "
          "fits about 95 % of the time")
    for kind, shares, errors in (("parameter", counted["coverage"], counted["normalised_error"]),
                                 ("initial state", counted["initial_state_coverage"],
                                  counted["initial_state_normalised_error"])):
        for name, share in shares.items():
            error = errors[name]
            print(f"  {kind} {name}: the interval covers the truth in {share:.0%} of {which}; "
                  f"(estimate - truth) / half-width: mean {error['mean']:+.2f}, sd {error['sd']:.2f} "
                  "(a true 95 % interval's: 0, 0.51)")


def main(args) -> int:
    names = parse_names(args.parameters)
    fixed = assignments("--set", args.settings)
    check_fitted(names, {}, fixed)
    unknown = [name for name in names if name not in EXAMPLE_CYLINDER]
    if unknown:
        raise UserError(f"--parameters: {unknown[0]!r} has no true value in the example cylinder "
                        f"(the study fits some of {SEVEN})")
    for name in ("--fits", "--duration", "--seed", "--max-evaluations"):
        option(name, getattr(args, name[2:].replace("-", "_")))
    wrong = ranges.problem("--bootstrap", args.static_bootstrap)
    if wrong:
        raise UserError(f"--static-bootstrap {wrong}")
    check_bootstrap("--static-bootstrap", args.static_bootstrap)
    wrong = ranges.problem("--starts", args.static_starts)
    if wrong:
        raise UserError(f"--static-starts {wrong}")
    if args.static_fits < 0:
        raise UserError(f"--static-fits {args.static_fits}: must be 0 or more")
    if args.static_fits and "friction_model" in fixed:
        raise UserError("--static-fits: the static model's Monte Carlo sets friction_model itself; "
                        "with --set friction_model give --static-fits 0")
    if not Path(args.fmu).exists():
        raise UserError(f"no FMU at {args.fmu} (build it with 'hydrocyl build-fmu')")
    static_speeds = parse_pass_speeds("--static-pass-speeds", args.static_pass_speeds,
                                      EXAMPLE_CYLINDER | fixed, args.duration)
    out = output_folder(args.out)
    studies = [(out, fixed, args.fits, PASS_SPEEDS, 0, 1)]
    if args.static_fits:
        studies.append((output_folder(out / "static"), fixed | {"friction_model": STRIBECK},
                        args.static_fits, static_speeds, args.static_bootstrap, args.static_starts))
    fmu = str(Path(args.fmu).resolve())
    executor = make_executor(args)
    try:
        for folder, settings, fits, pass_speeds, refits, starts in studies:
            coverage_study(names, settings, fits, pass_speeds, refits, starts, args, fmu, executor, folder)
        if args.no_timing:
            return 0
        tolerance = tolerance_check(names, fixed, args.seed, PROGRAMME_DURATION, fmu)
        for label, rtol in tolerance["rtol"].items():
            print(f"solver at rtol {rtol:g} ({label.replace('_', ' ')}) against rtol "
                  f"{tolerance['reference_rtol']:g}: largest difference over the noise level: "
                  + ", ".join(f"{k} {v:.2g}" for k, v in tolerance["max_error_over_noise"][label].items()))
        timed = timing(names, fixed, args.seed, PROGRAMME_DURATION, fmu, executor)
        seconds = timed["jacobian_seconds"]
        print(f"one Jacobian ({timed['jacobian_fmu_runs']} FMU runs of {PROGRAMME_DURATION:g} s): "
              f"serial {seconds['serial']:.2f} s, parallel {seconds['parallel']:.2f} s on the "
              f"{timed['parallel']}: speed-up {timed['speed_up']:.2f} (load average "
              f"{timed['load_average_1min']['parallel']:.1f} on {os.cpu_count()} cores)")
        print(f"the fit of {len(names)} parameters to {timed['experiments']} experiments of "
              f"{PROGRAMME_DURATION:g} s: {timed['fit_seconds']:.1f} s, {timed['fit_fmu_runs']} FMU "
              f"runs, {timed['fit_jacobians']} Jacobians, "
              f"{'converged' if timed['converged'] else 'NOT converged'}")
        write_json({"tolerance": tolerance, "timing": timed}, out / "timing.json")
        print(f"wrote {out / 'timing.json'}")
    finally:
        executor.close()
    return 0
