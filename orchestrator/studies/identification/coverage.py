"""The identification's checks of itself (``hydrocyl identify-study``): a seeded Monte Carlo of
fits to synthetic recordings, counting how often each 95 % interval covers the truth; the
solver's error at the fit's tolerance against the sensors' noise; and the time of a full fit
with the serial against the parallel Jacobian, measured side by side.

Every fit of the Monte Carlo records both programmes of hydrocyl.studies.identification.design
on the example cylinder with its own noise seed (seed + i) and fits the named parameters from
plant.toml's defaults, its Jacobian serial inside a worker (the fits run in parallel). Each
recording's initial state (INITIAL_STATE, true values plant.toml's or ``fixed``) is counted too.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydrocyl.cosim.plant import run_cosimulation
from hydrocyl.models.parameters import default_parameters
from hydrocyl.studies.identification.bootstrap import bootstrap, with_bootstrap
from hydrocyl.studies.identification.data import Experiment, noise_levels
from hydrocyl.studies.identification.design import (EXAMPLE_CYLINDER, PASS_SPEEDS, RECORDED,
                                                    SAMPLING_STEP, SensorLevels, programmes, record)
from hydrocyl.studies.identification.fit import FIT_RTOL, INITIAL_STATE, FitProblem, Fitter
from hydrocyl.studies.identification.starts import fit_from_starts
from hydrocyl.studies.identification.uncertainty import analyse
from hydrocyl.studies.sweep.executors import LostRun, SerialExecutor

# How much tighter the reference solution of the tolerance check is.
TOLERANCE_CHECK_FACTOR = 100.0


@dataclass(frozen=True)
class CoverageJob:
    names: tuple[str, ...]
    fixed: dict
    seed: int
    duration: float
    fmu: str
    max_evaluations: int
    pass_speeds: tuple[float, ...] = PASS_SPEEDS
    bootstrap: int = 0  # refits of a parametric bootstrap for the intervals; 0: the Jacobian's
    starts: int = 1  # the fit's starts (hydrocyl.studies.identification.starts)


def synthetic_experiments(names, fixed: dict, seed: int, duration: float, fmu: str,
                          pass_speeds: tuple[float, ...] = PASS_SPEEDS) -> list[Experiment]:
    """Both programmes (the passes at ``pass_speeds``, m/s) recorded on the example cylinder's
    values of ``names`` (``fixed``, then the defaults for the others), the noise seeded with
    ``seed``, data-sheet sensors."""
    truth = fixed | {name: EXAMPLE_CYLINDER[name] for name in names}
    experiments = []
    for index, programme in enumerate(programmes(duration, pass_speeds)):
        recorded = record(programme, truth, SensorLevels.data_sheet(), seed, index, fmu, FIT_RTOL)
        experiments.append(Experiment(programme.name, Path(f"{programme.name}.csv"), SAMPLING_STEP,
                                      recorded["U"], recorded["F_d"],
                                      {name: recorded[name] for name in RECORDED}))
    return experiments


def problem_of(experiments, names, fixed: dict, fmu: str) -> FitProblem:
    defaults = default_parameters()
    return FitProblem(experiments, tuple(names), {n: defaults[n] for n in names}, defaults | fixed,
                      noise_levels(experiments, {}), fmu)


def initial_truth(recordings, fixed: dict) -> dict[str, float]:
    """Each recording's (by name) true initial state by its label in the fit
    (``recording:name``)."""
    truth = default_parameters() | fixed
    return {f"{recording}:{name}": truth[name] for recording in recordings for name in INITIAL_STATE}


def coverage_fit(job: CoverageJob) -> dict:
    """One fit of the Monte Carlo: its estimates, intervals, whether each covers the truth (the
    named parameters', and each recording's initial state's); with a bootstrap, its refits kept,
    flagged and failed (when too few were kept, the fit has no intervals and covers nothing)."""
    experiments = synthetic_experiments(job.names, job.fixed, job.seed, job.duration, job.fmu,
                                        job.pass_speeds)
    outcome, _ = fit_from_starts(problem_of(experiments, job.names, job.fixed, job.fmu), job.starts,
                                 SerialExecutor(), job.max_evaluations)
    analysis = analyse(outcome)
    refits = {}
    if job.bootstrap:
        result = bootstrap(outcome, job.bootstrap, job.max_evaluations)
        refits = {"refits": {key: result[key] for key in ("refits", "flagged", "failed", "error") if key in result}}
        if "error" in result:
            # no interval: each a point at the estimate, which covers nothing
            analysis["estimates"] = {label: entry | {"ci95": [entry["value"]] * 2}
                                     for label, entry in analysis["estimates"].items()}
        else:
            analysis = with_bootstrap(analysis, result)
    row = {"seed": job.seed, "converged": outcome.converged, "fmu_runs": outcome.fmu_runs,
           "seconds": outcome.seconds, "structure_flagged": analysis["structure"]["flagged"],
           "worst_rms_over_noise": analysis["structure"]["worst"]["rms_over_noise"],
           "parameters": {}, "initial_states": {}} | refits
    truths = {"parameters": {name: EXAMPLE_CYLINDER[name] for name in job.names},
              "initial_states": initial_truth([e.name for e in experiments], job.fixed)}
    for kind, truth in truths.items():
        for label, value in truth.items():
            estimate = analysis["estimates"][label]
            low, high = estimate["ci95"]
            row[kind][label] = {"value": estimate["value"], "ci95": [low, high],
                                "covered": bool(low <= value <= high)}
    return row


def binomial_range(fits: int, p: float = 0.95) -> tuple[float, float]:
    """The share of covering fits that a true 95 % interval gives in about 95 % of Monte Carlos
    of ``fits`` fits (the binomial's normal approximation, +-1.96 standard deviations)."""
    sd = math.sqrt(p * (1 - p) / fits)
    return max(0.0, p - 1.959963984540054 * sd), min(1.0, p + 1.959963984540054 * sd)


def normalised_errors(coverage: dict, kind: str = "parameters") -> dict[str, list[float]]:
    """Each fit's (estimate - truth) over its interval's half-width on the truth's side, by
    parameter (``kind`` "parameters") or initial state ("initial_states"): inside +-1 the
    interval covers the truth."""
    truths = coverage["truth"] if kind == "parameters" else coverage["initial_state_truth"]
    errors = {}
    for name, truth in truths.items():
        errors[name] = []
        for row in coverage["rows"]:
            entry = row[kind][name]
            (low, high), value = entry["ci95"], entry["value"]
            half = value - low if value > truth else high - value
            errors[name].append((value - truth) / half if half > 0 else 0.0)
    return errors


def scatter(coverage: dict, kind: str = "parameters") -> dict:
    """The normalised errors' mean and standard deviation by parameter or initial state; a true
    95 % interval's would be 0 and 1/1.96 = 0.51."""
    return {name: {"mean": float(np.mean(e)), "sd": float(np.std(e))}
            for name, e in normalised_errors(coverage, kind).items()}


def run_coverage(names, fixed: dict, fits: int, seed: int, duration: float, fmu: str, executor,
                 max_evaluations: int, bar=None, pass_speeds: tuple[float, ...] = PASS_SPEEDS,
                 bootstrap_refits: int = 0, starts: int = 1) -> dict:
    jobs = [CoverageJob(tuple(names), fixed, seed + i, duration, fmu, max_evaluations, tuple(pass_speeds),
                        bootstrap_refits, starts) for i in range(fits)]
    rows = []
    for _, row in executor.run(jobs, coverage_fit):
        if isinstance(row, LostRun):
            raise RuntimeError(f"a fit of the Monte Carlo was lost: {row.message}")
        rows.append(row)
        if bar is not None:
            bar.update(1)
    rows.sort(key=lambda r: r["seed"])

    initial = initial_truth([programme.name for programme in programmes(duration)], fixed)
    result = {"fits": fits, "parameters": list(names), "fixed": fixed, "duration": duration, "seed": seed,
              "pass_speeds": list(pass_speeds), "starts": starts,
              "intervals": ({"method": "bootstrap", "refits": bootstrap_refits,
                             "flagged": sum(r["refits"]["flagged"] for r in rows),
                             "without_intervals": sum("error" in r["refits"] for r in rows)}
                            if bootstrap_refits else {"method": "jacobian"}),
              "truth": {name: EXAMPLE_CYLINDER[name] for name in names}, "initial_state_truth": initial,
              "expected_range": list(binomial_range(fits)),
              "converged": sum(r["converged"] for r in rows),
              "structure_flagged": sum(r["structure_flagged"] for r in rows), "rows": rows}
    unflagged = [r for r in rows if not r["structure_flagged"]]
    return (result | counted(result, rows)
            # the fits the structure check lets through: how far from the truth, how often covered
            | {"unflagged": counted(result, unflagged) | {"fits": len(unflagged), "expected_range": list(
                binomial_range(len(unflagged))) if unflagged else None, "largest_relative_error": {
                    name: max((abs(r["parameters"][name]["value"] / truth - 1) for r in unflagged), default=None)
                    for name, truth in result["truth"].items()}}})


def counted(result: dict, rows: list[dict]) -> dict:
    """The shares of ``rows`` whose intervals cover the truth, and their normalised errors."""
    if not rows:
        return {}

    def share(kind: str, label: str) -> float:
        return sum(r[kind][label]["covered"] for r in rows) / len(rows)

    some = result | {"rows": rows}
    return {"coverage": {name: share("parameters", name) for name in result["truth"]},
            "initial_state_coverage": {label: share("initial_states", label)
                                       for label in result["initial_state_truth"]},
            "normalised_error": scatter(some), "initial_state_normalised_error": scatter(some, "initial_states")}


def tolerance_check(names, fixed: dict, seed: int, duration: float, fmu: str) -> dict:
    """The FMU's outputs at FIT_RTOL and at the FMU's default rtol (plant.toml's) against a
    TOLERANCE_CHECK_FACTOR times tighter solution than FIT_RTOL, with the recordings' inputs at
    the truth: the largest difference per signal, over the data-sheet noise level of that
    signal."""
    experiments = synthetic_experiments(names, fixed, seed, duration, fmu)
    sensors = SensorLevels.data_sheet()
    noise = {"y": sensors.position_resolution / math.sqrt(12), "p_A": sensors.pressure_std,
             "p_B": sensors.pressure_std}
    parameters = default_parameters() | fixed | {name: EXAMPLE_CYLINDER[name] for name in names}
    tolerances = {"fit": FIT_RTOL, "fmu_default": default_parameters()["rtol"]}
    reference = FIT_RTOL / TOLERANCE_CHECK_FACTOR
    worst = {label: {} for label in tolerances}
    for experiment in experiments:
        def outputs(tolerance):
            return run_cosimulation(fmu, parameters, experiment.step, experiment.U, experiment.F_d,
                                    hold="zero", tolerance=tolerance)
        exact = outputs(reference)
        for label, tolerance in tolerances.items():
            run = outputs(tolerance)
            for name in RECORDED:
                ratio = float(np.max(np.abs(run[name] - exact[name]))) / noise[name]
                worst[label][name] = max(worst[label].get(name, 0.0), ratio)
    return {"rtol": tolerances, "reference_rtol": reference, "max_error_over_noise": worst,
            "noise": noise}


def timing(names, fixed: dict, seed: int, duration: float, fmu: str, pool) -> dict:
    """One Jacobian at the start, serial and on ``pool``, then the whole fit on ``pool``; with
    the machine's load average before each Jacobian (on a shared machine the pool's workers
    compete with other processes for the cores)."""
    experiments = synthetic_experiments(names, fixed, seed, duration, fmu)
    problem = problem_of(experiments, names, fixed, fmu)
    x0 = np.zeros(len(problem.unknowns))
    seconds, load = {}, {}
    for label, executor in (("serial", SerialExecutor()), ("parallel", pool)):
        load[label] = os.getloadavg()[0]
        fitter = Fitter(problem, executor)
        fitter.residuals(x0)
        started = time.perf_counter()
        fitter.jacobian(x0)
        seconds[label] = time.perf_counter() - started
        runs = fitter.fmu_runs - len(experiments)
    fitter = Fitter(problem, pool)
    outcome = fitter.fit(60)
    analysis = analyse(outcome)
    return {"parameters": list(names), "experiments": len(experiments), "duration": duration,
            "unknowns": len(problem.unknowns), "jacobian_fmu_runs": runs,
            "jacobian_seconds": seconds, "load_average_1min": load, "speed_up": seconds["serial"] / seconds["parallel"],
            "parallel": pool.label, "fit_seconds": outcome.seconds, "fit_fmu_runs": outcome.fmu_runs,
            "fit_evaluations": outcome.evaluations, "fit_jacobians": outcome.jacobians,
            "converged": outcome.converged,
            "covered": {name: bool(analysis["estimates"][name]["ci95"][0] <= EXAMPLE_CYLINDER[name]
                                   <= analysis["estimates"][name]["ci95"][1]) for name in names},
            "poorly_identifiable": analysis["poorly_identifiable"]}
