"""A fit from several starts (``hydrocyl identify --starts N``): the ending of least cost.

On a rough cost (the static friction model's, docs/identification.md) where a fit ends depends on
the way there, and a fit can stop in a pit of the cost whose residuals stay visibly above the
noise while a better minimum lies near. The first start is the fit's own (plant.toml's defaults,
or the ``--start`` given); each further one multiplies every fitted parameter's start by
exp(START_SPREAD z), z standard normal, seeded with (START_SEED, k), kept inside the parameter's
range. The recordings' initial states start from their first samples each time. The fits run one
after the other, each with its Jacobian on the executor, and the ending of least cost is kept.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from hydrocyl.models import ranges
from hydrocyl.studies.identification.fit import FitFailed, FitOutcome, FitProblem, Fitter
from hydrocyl.studies.identification.uncertainty import residual_check

START_SEED = 20261222
# The further starts' spread, in the logarithm: about +-10 %, the size of the difference between a
# data sheet and the cylinder it describes (plant.toml's defaults against the example cylinder's)
START_SPREAD = 0.1


def start_points(problem: FitProblem, count: int) -> list[dict[str, float]]:
    """The fit's start, then ``count`` - 1 seeded starts spread about it (plant names)."""
    points = [dict(problem.start)]
    for k in range(1, count):
        rng = np.random.default_rng([START_SEED, k])
        point = {}
        for name in problem.names:
            bound = ranges.PLANT[name]
            point[name] = min(max(problem.start[name] * math.exp(START_SPREAD * rng.standard_normal()),
                                  bound.low), bound.high)
        points.append(point)
    return points


def cost(outcome: FitOutcome) -> float:
    """Half the sum of the scaled residuals' squares, what least_squares minimises."""
    return 0.5 * float(outcome.residuals @ outcome.residuals)


def fit_from_starts(problem: FitProblem, count: int, executor, max_evaluations: int,
                    bar=None) -> tuple[FitOutcome, list[dict]]:
    """The fit from each of ``count`` starts; the ending of least cost, with the FMU runs and
    seconds of all of them, and each start's ending: ``{"start", "cost", "converged",
    "worst_rms_over_noise", "fmu_runs"}`` or ``{"start", "failed"}``. Raises FitFailed when
    every start fails (the first one's reason)."""
    outcomes, endings, reasons = [], [], []
    for point in start_points(problem, count):
        again = replace(problem, start=point)
        try:
            outcome = Fitter(again, executor, bar).fit(max_evaluations)
        except FitFailed as error:
            endings.append({"start": point, "failed": str(error)})
            reasons.append(error)
            continue
        outcomes.append(outcome)
        endings.append({"start": point, "cost": cost(outcome), "converged": outcome.converged,
                        "worst_rms_over_noise": residual_check(outcome)[1]["worst"]["rms_over_noise"],
                        "fmu_runs": outcome.fmu_runs})
    if not outcomes:
        raise reasons[0]
    best = min(outcomes, key=cost)
    return (replace(best, fmu_runs=sum(o.fmu_runs for o in outcomes),
                    seconds=sum(o.seconds for o in outcomes)), endings)
