"""``hydrocyl sweep SPEC``: a study of many closed-loop runs, resumable."""
from __future__ import annotations

import sys
from pathlib import Path

from hydrocyl.errors import UserError
from hydrocyl.models import ranges
from hydrocyl.paths import DEFAULT_FMU
from hydrocyl.studies.run import output_folder
from hydrocyl.studies.sweep import (CSV_NAME, TABLE_NAME, DaskExecutor, LocalPoolExecutor,
                                    SerialExecutor, check_plot, default_workers, expand_runs,
                                    findings, load_sweep, plot_sweep, run_sweep)


# ---------------------------------------------------------------------------------------------
# The command


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "sweep", help="run a study of many closed-loop runs (sweep or Monte Carlo), resumable",
        description="Run the runs of a sweep file (TOML: base scenario, swept scenario keys, modes, "
        "metrics) on a local pool of processes (default: all cores) or on a Dask cluster "
        "(--scheduler, or --cluster local[:N] for one started on this machine), appending one row per finished run to OUT/runs.jsonl; running it again "
        "runs only what is missing. Writes OUT/runs.csv and a plot per swept parameter.")
    parser.add_argument("spec", help="a sweep file, or the name of a shipped one (in models/sweeps/)")
    add_executor_options(parser)
    parser.add_argument("--out", type=Path, help="output folder (default: results/sweeps/<sweep name>)")
    parser.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"the plant FMU (default: {DEFAULT_FMU})")
    parser.add_argument("--retry-failed", action="store_true", help="run the runs recorded as failed again")
    parser.add_argument("--rerun", action="store_true",
                        help="run every run again, also those already in the table (their new rows replace the old)")
    parser.add_argument("--plot", metavar="METRIC", action="append",
                        help="metric to plot (repeatable; default: the sweep file's [plot] metrics)")
    parser.add_argument("--against", metavar="PARAM",
                        help="swept parameter on the plot's x axis (default: one plot per swept parameter)")
    parser.add_argument("--no-plot", action="store_true", help="write no plots")
    parser.set_defaults(func=main)


def add_executor_options(parser) -> None:
    """Where the FMU runs go (make_executor): --workers, --scheduler, --cluster, and on Dask
    --worker-timeout and --no-workers."""
    parser.add_argument("--workers", type=int, help="local worker processes (default: all cores; 1 = serial in this process)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on the Dask distributed cluster of this scheduler (e.g. tcp://127.0.0.1:8786)")
    parser.add_argument("--cluster", metavar="local[:N]",
                        help="run on a Dask LocalCluster of N worker processes on 127.0.0.1 that "
                        "the command starts and stops (default N: all cores)")
    parser.add_argument("--worker-timeout", type=float, default=60.0, metavar="SECONDS",
                        help="on Dask: say so when the cluster has had no worker this long (default: 60)")
    parser.add_argument("--no-workers", choices=("wait", "fail"), default="wait",
                        help="on Dask, after --worker-timeout without a worker: keep waiting "
                        "(default) or give the runs not done up as lost (exit 1; the next call runs them)")


def option(name: str, value):
    """``value`` of a command option within its range (hydrocyl.models.ranges), else a UserError."""
    problem = ranges.problem(name, value)
    if problem:
        raise UserError(f"{name} {problem}")
    return value


def local_cluster_workers(text: str) -> int:
    """N of ``--cluster local[:N]`` (all cores without N)."""
    kind, _, count = text.partition(":")
    if kind != "local" or (count and not count.isdigit()):
        raise UserError(f"--cluster {ranges.short(text)}: must be local or local:N (N worker processes)")
    return option("--cluster local:N", int(count)) if count else default_workers()


def make_executor(args):
    chosen = [name for name, value in (("--scheduler", args.scheduler), ("--cluster", args.cluster),
                                       ("--workers", args.workers)) if value is not None]
    if len(chosen) > 1:
        raise UserError(f"{' and '.join(chosen)}: choose one place to run")
    if args.scheduler or args.cluster:
        option("--worker-timeout", args.worker_timeout)
        dask = {"worker_timeout": args.worker_timeout, "no_workers": args.no_workers}
        if args.cluster:
            return DaskExecutor(local_workers=local_cluster_workers(args.cluster), **dask)
        return DaskExecutor(args.scheduler, **dask)
    if args.workers is not None:
        option("--workers", args.workers)
    if args.workers == 1:
        return SerialExecutor()
    return LocalPoolExecutor(args.workers)


def main(args) -> int:
    spec = load_sweep(args.spec)
    out = args.out or Path("results") / "sweeps" / spec.name
    output_folder(out)
    if not args.scheduler and not Path(args.fmu).exists():
        raise UserError(f"no FMU at {args.fmu} (build it with 'hydrocyl build-fmu')")
    metrics = tuple(args.plot) if args.plot else spec.plot_metrics
    plots = [] if args.no_plot else ([args.against] if args.against else list(spec.plot_against))
    for against in plots:
        check_plot(spec, metrics, against)
    executor = make_executor(args)
    try:
        print(f"sweep {spec.name}: {len(expand_runs(spec))} runs of {spec.scenario_name} on the {executor.label}")
        report = run_sweep(spec, out, executor, fmu=args.fmu, retry_failed=args.retry_failed,
                           rerun=args.rerun, progress=True)
    finally:
        executor.close()
    for line in report.bad_rows[:5]:
        print(f"hydrocyl: left out of the table, its run runs again: {line}", file=sys.stderr)
    if len(report.bad_rows) > 5:
        print(f"hydrocyl: ... {len(report.bad_rows) - 5} more rows left out", file=sys.stderr)
    failed = [row for row in report.rows.values() if row["status"] == "failed"]
    print(f"{report.already_done} already in the table, {report.ran} ran now ({report.failed_now} failed), "
          f"{report.missing} missing; {len(failed)} failed in all; table {out / TABLE_NAME}, {out / CSV_NAME}")
    if report.already_done:
        print(f"skipped {report.already_done} runs already in {out / TABLE_NAME} (from an earlier call, "
              "on whichever executor ran them): --rerun runs them again, --retry-failed only the "
              "failed ones, or choose another --out")
    for row in failed[:5]:
        print(f"  failed {row['run_id']} {row['mode']} {row['parameters']}: {row['message'].splitlines()[0]}")
    for line in report.lost[:5]:
        print(f"  lost (rerun to retry) {line}", file=sys.stderr)
    if report.interrupted:
        print("hydrocyl: sweep interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    for line in findings(spec, report, metrics[0]):
        print(line)
    for against in plots:
        stem = "+".join(metrics) + f"_vs_{against}"
        print(f"wrote {plot_sweep(spec, report, metrics, against, out / f'{stem}.png')}")
    if report.lost:
        print(f"hydrocyl: {len(report.lost)} runs lost by the executor; run the same command again to retry",
              file=sys.stderr)
        return 1
    return 0
