"""A fit from several starts (hydrocyl identify --starts N): the fit's own start first, the others
seeded and spread about it inside the parameters' ranges; the ending of least cost kept, with the
FMU runs and time of all; failed starts reported, not fatal unless all fail."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hydrocyl.models import ranges
from hydrocyl.studies.identification import starts as starts_module
from hydrocyl.studies.identification.coverage import problem_of, synthetic_experiments
from hydrocyl.studies.identification.fit import FitFailed, FitOutcome
from hydrocyl.studies.identification.starts import START_SPREAD, cost, fit_from_starts, start_points
from support import fmu_path

NAMES = ("m", "F_C", "F_v")


@pytest.fixture(scope="module")
def problem():
    experiments = synthetic_experiments(NAMES, {}, 3, 0.1, str(fmu_path()))
    return problem_of(experiments, NAMES, {}, str(fmu_path()))


def test_the_first_start_is_the_fits_the_others_seeded_about_it(problem):
    points = start_points(problem, 40)
    assert points[0] == problem.start
    assert start_points(problem, 40) == points  # seeded: the same starts each time
    assert start_points(problem, 5) == points[:5]  # start k does not depend on how many there are
    logs = np.array([[math.log(p[n] / problem.start[n]) for n in NAMES] for p in points[1:]])
    for name, column in zip(NAMES, logs.T):
        # 39 draws of a normal of sd START_SPREAD: their sd within 30 % of it, their mean near 0
        assert np.std(column) == pytest.approx(START_SPREAD, rel=0.3)
        assert abs(np.mean(column)) < 3 * START_SPREAD / math.sqrt(len(column))
    assert len({tuple(p.values()) for p in points}) == 40


def test_a_start_beyond_a_range_is_kept_inside_it(problem):
    near_the_top = replace(problem, start=problem.start | {"F_C": ranges.PLANT["F_C"].high})
    points = start_points(near_the_top, 20)
    assert all(p["F_C"] <= ranges.PLANT["F_C"].high for p in points)
    assert any(p["F_C"] == ranges.PLANT["F_C"].high for p in points[1:])


class FakeFitter:
    """Ends each start at a cost set by its F_C start (the first start fails when told to)."""

    failing = None  # the F_C start that fails

    def __init__(self, problem, executor, bar=None):
        self.problem = problem

    def fit(self, max_evaluations):
        if self.problem.start["F_C"] == self.failing:
            raise FitFailed("refused")
        r = np.full(4, self.problem.start["F_C"])
        return FitOutcome(self.problem, np.zeros(3), np.zeros((4, 3)), r, 1, "done", 5, 2, 10, 0.5)


def test_the_ending_of_least_cost_is_kept_with_all_the_runs(problem, monkeypatch):
    monkeypatch.setattr(starts_module, "Fitter", FakeFitter)
    monkeypatch.setattr(starts_module, "residual_check", lambda outcome: ({}, {"worst": {"rms_over_noise": 1.0}}))
    points = start_points(problem, 5)
    best, endings = fit_from_starts(problem, 5, None, 60)
    lowest = min(range(5), key=lambda k: points[k]["F_C"])
    assert best.problem.start == points[lowest]
    assert cost(best) == 0.5 * 4 * points[lowest]["F_C"] ** 2
    assert (best.fmu_runs, best.seconds) == (50, 2.5)
    assert [e["start"] for e in endings] == points
    assert [e["cost"] for e in endings] == [0.5 * 4 * p["F_C"] ** 2 for p in points]

    monkeypatch.setattr(FakeFitter, "failing", points[0]["F_C"])
    best, endings = fit_from_starts(problem, 3, None, 60)
    assert endings[0] == {"start": points[0], "failed": "refused"}
    assert best.fmu_runs == 20 and best.problem.start in points[1:3]
    with pytest.raises(FitFailed, match="refused"):
        fit_from_starts(problem, 1, None, 60)
