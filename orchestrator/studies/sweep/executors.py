"""Carrying out runs: one run in a worker (its row of the table), and the executors that
run many (serially, on a local pool of processes, on a Dask cluster). An executor yields
(job, row) as runs finish, or (job, LostRun) when it lost the run. A run is ``execute_run``
of the job unless ``run`` is given another module-level function of one job (the
identification's FMU runs, hydrocyl.studies.identification.fit)."""
from __future__ import annotations

import ctypes
import math
import multiprocessing
import os
import time
import signal
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any, Iterator

from hydrocyl.cosim.master import simulate
from hydrocyl.cosim.plant import PlantError
from hydrocyl.cosim.scenario import physics_problem
from hydrocyl.errors import UserError
from hydrocyl.studies.metrics import MetricsAccumulator, flatten_metrics, with_controller_counts
from hydrocyl.studies.run import steps_planned
from hydrocyl.studies.sweep.runs import Run
from hydrocyl.studies.sweep.spec import scenario_with


@dataclass(frozen=True)
class RunContext:
    """What every run of a sweep shares; sent with each run, so a worker needs no files but the
    FMU (at the same path on every machine of a cluster)."""

    sweep: str
    scenario_raw: dict
    scenario_name: str
    scenario_source: str
    overrides: dict[str, Any]
    metrics: tuple[str, ...]
    fail_above: dict[str, float]
    fmu: str


def execute_run(job: tuple[RunContext, Run]) -> dict:
    """Run one closed loop and return its row of the results table. Failures of the run are
    returned as rows with status "failed" (a plant refusing the parameters too); another
    UserError (the worker has no FMU at the path)
    propagates, so that the run counts as lost, not failed."""
    context, run = job
    row = {"run_id": run.run_id, "sweep": context.sweep, "scenario": context.scenario_name,
           "mode": run.mode, "noisy": run.noisy, "reference": run.reference, "sample": run.sample,
           "parameters": run.parameters, "status": "failed", "message": "", "metrics": {}}
    try:
        scenario = scenario_with(context.scenario_raw, context.overrides | run.parameters,
                             context.scenario_name, context.scenario_source)
        key, reason = physics_problem(scenario)
        if key:
            row["message"] = f"refused: {key}: {reason}"
            return row
        # the metrics folded in as the run goes: a run's memory does not grow with its duration
        accumulator = MetricsAccumulator(scenario.plant_parameters()["U_max"],
                                         second_half_from=steps_planned(scenario) // 2)
        result = simulate(scenario, mode=run.mode, noisy=run.noisy, fmu=context.fmu,
                          recorders=[accumulator])
        metrics = flatten_metrics(with_controller_counts(accumulator.metrics(), result))
        row["metrics"] = {name: metrics[name] for name in context.metrics}
        row["status"], row["message"] = result.status, result.message
    except PlantError as error:  # the plant refused this run's parameters: its result
        row["message"] = f"{type(error).__name__}: {error}"
        return row
    except UserError:
        raise
    except Exception as error:  # any failure of the run is its result, recorded in the table
        row["message"] = f"{type(error).__name__}: {error}"
        return row
    if row["status"] == "completed":
        row["status"], row["message"] = _judge(row["metrics"], metrics, context.fail_above)
    return row


def _judge(collected: dict, metrics: dict, fail_above: dict) -> tuple[str, str]:
    """A completed run diverged when a collected metric is not finite or a metric exceeds the
    sweep's limit."""
    for name, value in collected.items():
        if isinstance(value, float) and not math.isfinite(value):
            return "failed", f"diverged: {name} = {value}"
    for name, limit in fail_above.items():
        if metrics[name] > limit:
            return "failed", f"diverged: {name} = {metrics[name]:.6g} exceeds the sweep's limit {limit:.6g}"
    return "completed", ""


@dataclass(frozen=True)
class LostRun:
    """A run the executor could not carry out (a worker died, no FMU on a worker)."""

    message: str


class SerialExecutor:
    """Runs one after the other in this process."""

    workers = 1
    label = "serial"

    def run(self, jobs: list, function=execute_run) -> Iterator[tuple[Any, Any]]:
        for job in jobs:
            try:
                yield job, function(job)
            except UserError as error:
                yield job, LostRun(str(error))

    def close(self) -> None:
        pass


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _start_worker(parent: int) -> None:
    """Pool workers leave Ctrl-C to the parent, which stops the sweep (during a run the master
    loop's own handler still turns it into an "interrupted" run, which is not recorded), and
    die with it: on Linux the kernel kills a worker whose parent dies (a parent-death signal),
    so a killed sweep leaves no workers running on; elsewhere they end when they find the
    pool's pipe closed. (The folder's lock is not inherited either: table.folder_lock.)"""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform == "linux":
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        if os.getppid() != parent:  # the parent died before the signal was asked for
            os._exit(1)


class LocalPoolExecutor:
    """A pool of worker processes on this machine (concurrent.futures)."""

    def __init__(self, workers: int | None = None):
        self.workers = workers or default_workers()
        self.label = f"local pool of {self.workers} processes"

    def run(self, jobs: list, function=execute_run) -> Iterator[tuple[Any, Any]]:
        # fork where the platform has it: workers start at once with the parent's imports
        # (numpy, fmpy, the controller), instead of importing them again.
        context = multiprocessing.get_context("fork") if sys.platform == "linux" else None
        pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=context,
                                   initializer=_start_worker, initargs=(os.getpid(),))
        try:
            futures = {pool.submit(function, job): job for job in jobs}
            for future in as_completed(futures):
                try:
                    yield futures[future], future.result()
                except Exception as error:
                    yield futures[future], LostRun(f"{type(error).__name__}: {error}")
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        pass


NO_WORKERS = ("wait", "fail")


class DaskExecutor:
    """A Dask distributed cluster: an existing one by its scheduler's address, or with
    ``local_workers`` a LocalCluster of that many worker processes on 127.0.0.1 that this
    executor starts and stops. The workers run the same function; they need this project
    installed and the FMU at the same path.

    A cluster with no worker (none started, or the last one lost) runs nothing: after
    ``worker_timeout`` seconds without a worker the executor says so (``say``), then keeps
    waiting (``no_workers`` "wait": workers may still come) or gives the runs not done up as
    lost ("fail"), which the next call of the sweep runs."""

    def __init__(self, address: str | None = None, *, local_workers: int | None = None,
                 timeout: float = 30.0, worker_timeout: float = 60.0, no_workers: str = "wait",
                 say=None):
        from distributed import Client
        if no_workers not in NO_WORKERS:
            raise ValueError(f"no_workers = {no_workers!r} must be one of {', '.join(NO_WORKERS)}")
        self.worker_timeout, self.no_workers = worker_timeout, no_workers
        self.say = say or (lambda line: print(line, file=sys.stderr))
        self.cluster = None
        if local_workers is not None:
            from distributed import LocalCluster
            self.cluster = LocalCluster(n_workers=local_workers, threads_per_worker=1,
                                        processes=True, host="127.0.0.1", dashboard_address=None)
            address = self.cluster.scheduler_address
        try:
            self.client = Client(address, timeout=timeout)
        except (OSError, TimeoutError) as error:
            raise UserError(f"cannot reach the Dask scheduler at {address!r}: {error}") from None
        self.address = address
        self.workers = len(self.client.scheduler_info().get("workers", {}))
        where = (f"local Dask cluster of {local_workers} processes at {address}" if self.cluster
                 else f"Dask cluster at {address} ({self.workers} workers now)")
        self.label = where

    def run(self, jobs: list, function=execute_run) -> Iterator[tuple[Any, Any]]:
        from distributed import wait
        futures = self.client.map(function, jobs, pure=False)
        by_key = {future.key: job for future, job in zip(futures, jobs)}
        pending, idle_since, told = set(futures), None, False
        try:
            while pending:
                try:
                    done = wait(pending, timeout=min(1.0, self.worker_timeout),
                                return_when="FIRST_COMPLETED").done
                except TimeoutError:
                    done = set()
                for future in done:
                    pending.discard(future)
                    try:
                        yield by_key[future.key], future.result()
                    except Exception as error:
                        yield by_key[future.key], LostRun(f"{type(error).__name__}: {error}")
                if done or self.client.nthreads():
                    idle_since, told = None, False
                    continue
                idle_since = idle_since or time.monotonic()
                if time.monotonic() - idle_since < self.worker_timeout or told:
                    continue
                told = True
                waiting = len(pending)
                if self.no_workers == "fail":
                    self.say(f"hydrocyl: the Dask cluster at {self.address} has had no worker for "
                             f"{self.worker_timeout:g} s: giving up its {waiting} runs not done "
                             "(the next call of the sweep runs them)")
                    for future in pending:
                        yield by_key[future.key], LostRun(f"no Dask worker for {self.worker_timeout:g} s")
                    return
                self.say(f"hydrocyl: the Dask cluster at {self.address} has had no worker for "
                         f"{self.worker_timeout:g} s; {waiting} runs wait for one (start workers: "
                         f"dask worker {self.address}; Ctrl-C stops, keeping what finished; "
                         "--no-workers fail gives up instead)")
        finally:
            self.client.cancel([future for future in futures if not future.done()])

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1
