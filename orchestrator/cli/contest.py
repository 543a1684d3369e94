"""``hydrocyl contest --out DIR``: every controller family tuned by the same seeded search,
accuracy against valve effort, robustness over sampled plants (docs/contest.md)."""
from __future__ import annotations

from pathlib import Path

from hydrocyl.cli.sweep import make_executor
from hydrocyl.errors import UserError
from hydrocyl.paths import DEFAULT_FMU
from hydrocyl.studies.contest import (CONTEST_FILE, load_contest, planned_runs, read_result,
                                     run_contest, write_all)
from hydrocyl.studies.contest.report import RUN_FILE
from hydrocyl.studies.run import output_folder


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "contest", help="tune every controller family alike and compare error against valve effort",
        description="Tune every controller family (the adaptive modes, the model-based ones, the "
        "PID, the feedforward loop) by the same seeded search with the same number of runs on "
        "each case of the contest file (scenarios, plants, noise cases); write OUT/fronts.csv "
        "(every evaluated setting), OUT/robustness.csv (the tuned settings on sampled plants), "
        "OUT/tuned.toml, OUT/contest.md and figures.")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--spec", type=Path, default=CONTEST_FILE,
                        help="the contest file (default: models/contest/contest.toml)")
    parser.add_argument("--quick", action="store_true",
                        help="the contest file's reduced [quick] case (minutes of CPU less: the tests)")
    parser.add_argument("--workers", type=int, help="local worker processes (default: all cores; 1 = serial in this process)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask cluster of this scheduler")
    parser.add_argument("--cluster", metavar="local[:N]",
                        help="run on a Dask LocalCluster of N worker processes that the command starts and stops")
    parser.add_argument("--worker-timeout", type=float, default=60.0, metavar="SECONDS",
                        help="on Dask: say so when the cluster has had no worker this long (default: 60)")
    parser.add_argument("--no-workers", choices=("wait", "fail"), default="wait",
                        help="on Dask, without a worker for --worker-timeout: keep waiting (default) or give up")
    parser.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"the plant FMU (default: {DEFAULT_FMU})")
    parser.add_argument("--rewrite", action="store_true",
                        help="run nothing: write the reports and figures again from OUT's fronts.csv, "
                        "robustness.csv and contest_run.json (of an earlier call with the same "
                        "contest file and --quick)")
    parser.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
    parser.set_defaults(func=main)


def main(args) -> int:
    spec = load_contest(args.spec, quick=args.quick)
    output_folder(args.out)
    if args.rewrite:
        missing = [n for n in ("fronts.csv", "robustness.csv", RUN_FILE) if not (args.out / n).is_file()]
        if missing:
            raise UserError(f"--rewrite: no {args.out / missing[0]} (written by an earlier "
                            f"hydrocyl contest --out {args.out})")
        result = read_result(spec, args.out)
        for path in write_all(spec, result, args.out):
            print(f"wrote {path}")
        return 0
    if not args.scheduler and not Path(args.fmu).exists():
        raise UserError(f"no FMU at {args.fmu} (build it with 'hydrocyl build-fmu')")
    executor = make_executor(args)
    try:
        print(f"contest: at most {planned_runs(spec)} runs ({len(spec.families)} families, "
              f"{len(spec.scenarios) * len(spec.plants) * len(spec.noise_cases)} cases) on the "
              f"{executor.label}", flush=True)
        result = run_contest(spec, executor, fmu=args.fmu, progress=not args.no_progress)
    finally:
        executor.close()
    for path in write_all(spec, result, args.out):
        print(f"wrote {path}")
    print(f"contest: {result.runs} runs in {result.seconds:.0f} s")
    return 0
