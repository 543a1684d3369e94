"""The parametric bootstrap of a fit (``hydrocyl identify --bootstrap N``): 95 % intervals that do
not rest on the Jacobian at the optimum.

The Jacobian's intervals assume a cost that is smooth on the scale of the intervals. The static
friction model's is not (docs/identification.md): its fits end at minima of a rough cost, and
their Jacobian intervals are several times too narrow. The bootstrap measures the scatter of the
whole fit instead: N times, each recording is made anew as the fitted model would record it (its
outputs simulated at the estimate with the recorded inputs, from the estimated initial state, read
as the sensors read: quantised on a grid drawn anew where the recording's noise is its
quantisation, else with white noise at the signal's noise level; seeded with (BOOTSTRAP_SEED, i)),
and fitted again as the fit itself was: from the same start, the initial states guessed from the
first samples. A refit the structure check flags is left out and counted, as a user would reject
such a fit. An unknown's interval is its estimate +- t s in the fit's own scale (a parameter's logarithm, a
state's offset), with s the standard deviation of the kept refits and t Student's 0.975 quantile
for their number less one, so that a few refits give a wider interval.

Refits started from the estimate instead stay in its pit of a rough cost, and their scatter
misses how far from the truth the pit may lie (measured on the static model,
docs/identification.md); refits from the fit's start repeat the whole procedure, pit included.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.stats import t as student_t

from hydrocyl.errors import UserError
from hydrocyl.studies.identification.data import Experiment, quantisation_step
from hydrocyl.studies.identification.fit import FitFailed, FitOutcome, FitProblem, Fitter, simulate_job
from hydrocyl.studies.identification.uncertainty import residual_check
from hydrocyl.studies.sweep.executors import LostRun, SerialExecutor

BOOTSTRAP_SEED = 20261221  # the resampled noise's seed, with each refit's index
FEWEST_REFITS = 3  # the standard deviation of fewer says next to nothing
# A quantised signal whose noise level is at most this many times its quantisation noise
# q/sqrt(12) is resampled by quantising alone (the position's estimate reads 1.15 times it, from
# the steps of its motion); a noisier one gets white noise at its level, its steps then small
QUANTISATION_NOISE = 1.5


@dataclass(frozen=True)
class BootstrapJob:
    """One refit, all a worker needs (picklable): the fit's problem and estimate ``x``."""

    problem: FitProblem
    x: np.ndarray
    index: int
    max_evaluations: int


def resampled(problem: FitProblem, x: np.ndarray, rng: np.random.Generator) -> list[Experiment]:
    """Each recording as the model at ``x`` would record it: a signal whose noise is its
    quantisation (data.quantisation_step, QUANTISATION_NOISE) quantised to the same step on a
    grid drawn anew, any other with new white noise at its noise level; a UserError if the FMU
    refuses the estimate."""
    experiments = []
    for index, experiment in enumerate(problem.experiments):
        simulated = simulate_job(problem.job(x, index, 0, (index, 0)))
        if isinstance(simulated, str):
            raise UserError(f"bootstrap: the plant FMU refuses the estimate: {simulated}")
        start = problem.parameters(x, index)
        measured = {}
        for name in experiment.measured:
            # the first sample only guesses the refit's initial state (its residual is not fitted)
            first = start.get(f"{name}_start", simulated[name][0])
            clean = np.concatenate([[first], simulated[name]])
            q = quantisation_step(experiment.measured[name])
            level = problem.noise[index][name]
            if q is not None and level <= QUANTISATION_NOISE * q / math.sqrt(12.0):
                # the sensor's reading: its error held while the signal rests, as in the recording
                grid = q * rng.uniform()
                measured[name] = q * np.floor((clean - grid) / q + 0.5) + grid
            else:
                measured[name] = clean + level * rng.standard_normal(len(clean))
        experiments.append(Experiment(experiment.name, experiment.path, experiment.step,
                                      experiment.U, experiment.F_d, measured))
    return experiments


@dataclass(frozen=True)
class Refit:
    """One refit's values of every unknown (the problem's order) and its structure flag."""

    values: list[float]
    flagged: bool


def refit(job: BootstrapJob) -> Refit | str:
    """The refit of resampled data from the fit's start, or why it failed."""
    problem = job.problem
    experiments = resampled(problem, job.x, np.random.default_rng([BOOTSTRAP_SEED, job.index]))
    again = replace(problem, experiments=experiments)
    try:
        outcome = Fitter(again, SerialExecutor()).fit(job.max_evaluations)
    except FitFailed as error:
        return str(error)
    return Refit([u.value(float(x)) for u, x in zip(again.unknowns, outcome.x)],
                 residual_check(outcome)[1]["flagged"])


def check_bootstrap(option_name: str, refits: int, shooting=None) -> None:
    """A UserError for a number of refits the bootstrap cannot work with (in its range, checked
    by hydrocyl.models.ranges, but between 1 and FEWEST_REFITS, or with multiple shooting)."""
    if refits and refits < FEWEST_REFITS:
        raise UserError(f"{option_name} {refits}: give {FEWEST_REFITS} refits or more (0: none)")
    if refits and shooting is not None:
        raise UserError(f"{option_name}: not with --shooting (its refits would fit each segment's state)")


def bootstrap(outcome: FitOutcome, refits: int, max_evaluations: int, executor=None, bar=None) -> dict:
    """The ``refits`` refits on ``executor`` (serial by default) and the intervals the unflagged
    ones give: ``{"refits" (kept), "failed": [why], "flagged" (left out), "ci95": {label: [lo, hi]},
    "values": [[one kept refit's unknowns], ...]}``, or instead of the last two an ``"error"`` when
    fewer than FEWEST_REFITS were kept; ``bar`` counts the refits."""
    problem = outcome.problem
    jobs = [BootstrapJob(problem, outcome.x, i, max_evaluations) for i in range(refits)]
    values, failed, flagged = [], [], 0
    for job, result in (executor or SerialExecutor()).run(jobs, refit):
        if isinstance(result, (str, LostRun)):
            failed.append(result if isinstance(result, str) else result.message)
        elif result.flagged:
            flagged += 1
        else:
            values.append((job.index, result.values))
        if bar is not None:
            bar.update(1)
    counts = {"refits": len(values), "failed": failed, "flagged": flagged}
    if len(values) < FEWEST_REFITS:
        return counts | {"error": f"bootstrap: only {len(values)} of {refits} refits ended unflagged"
                         + (f" ({flagged} flagged by the structure check)" if flagged else "")
                         + (f" ({failed[0]})" if failed else "")}
    values = np.array([v for _, v in sorted(values)])
    t = float(student_t.ppf(0.975, len(values) - 1))
    intervals = {}
    for j, (label, unknown) in enumerate(zip(problem.labels(), problem.unknowns)):
        scaled = np.array([unknown.x_of(v) for v in values[:, j]])
        half = t * float(np.std(scaled, ddof=1))
        intervals[label] = list(unknown.interval(float(outcome.x[j]), half if math.isfinite(half) else math.inf))
    return counts | {"ci95": intervals, "values": values.tolist()}


def with_bootstrap(analysis: dict, result: dict) -> dict:
    """``analysis`` (uncertainty.analyse's) with the bootstrap's intervals as ``ci95``, the
    Jacobian's kept as ``ci95_jacobian``; when the bootstrap has none, the Jacobian's stay, and
    ``intervals`` says why (``bootstrap_failed``)."""
    if "error" in result:
        return analysis | {"intervals": analysis["intervals"] | {"bootstrap_failed": result["error"]}}
    estimates = {label: entry | {"ci95": result["ci95"][label], "ci95_jacobian": entry["ci95"]}
                 for label, entry in analysis["estimates"].items()}
    return analysis | {"estimates": estimates,
                       "intervals": {"method": "bootstrap", "refits": result["refits"],
                                     "failed": result["failed"], "flagged": result["flagged"]}}
