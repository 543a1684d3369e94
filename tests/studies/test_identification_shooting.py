"""Multiple shooting in the identification's fit (hydrocyl identify --shooting): the recordings
cut into segments, each started from its own state; at the true parameters and states the
segments continue each other (continuity residuals near 0) and reproduce the single
simulation's residuals; a segment state's Jacobian column reaches only its own segment's samples
and the two boundaries beside it."""
from __future__ import annotations

import math

import numpy as np

from hydrocyl.cosim.plant import run_cosimulation
from hydrocyl.models.parameters import default_parameters
from hydrocyl.studies.identification import fit
from hydrocyl.studies.identification.coverage import synthetic_experiments
from hydrocyl.studies.identification.data import noise_levels
from hydrocyl.studies.identification.design import EXAMPLE_CYLINDER
from hydrocyl.studies.sweep.executors import SerialExecutor
from support import fmu_path

STATIC = {"friction_model": 1.0}
NAMES = ("F_C",)
DURATION = 0.3  # s per programme: 301 samples, three segments of 0.1 s each


def truth_point(problem: fit.FitProblem, fmu: str) -> np.ndarray:
    """x at the true F_C and, for each segment, the true state at its first sample (the single
    simulation's at the truth)."""
    truth = default_parameters() | STATIC | {name: EXAMPLE_CYLINDER[name] for name in NAMES}
    runs = [run_cosimulation(fmu, truth, e.step, e.U[:-1], e.F_d[:-1], hold="zero",
                             tolerance=fit.FIT_RTOL) for e in problem.experiments]
    x = np.zeros(len(problem.unknowns))
    for j, unknown in enumerate(problem.unknowns):
        if unknown.experiment is None:
            x[j] = math.log(EXAMPLE_CYLINDER[unknown.name] / unknown.start)
        else:
            first = problem.segments[unknown.experiment][unknown.segment][0]
            value = (truth[unknown.name] if first == 0
                     else runs[unknown.experiment][fit.STATE_OUTPUT[unknown.name]][first - 1])
            x[j] = (value - unknown.start) / fit.INITIAL_SCALES[unknown.name]
    return x


def test_segments_at_the_truth_continue_each_other_and_the_single_simulation():
    fmu = str(fmu_path())
    experiments = synthetic_experiments(NAMES, STATIC, 1, DURATION, fmu)
    defaults = default_parameters()
    single, shooting = (fit.FitProblem(experiments, NAMES, {n: defaults[n] for n in NAMES},
                                       defaults | STATIC, noise_levels(experiments, {}), fmu,
                                       shooting=seconds) for seconds in (None, 0.1))
    assert [len(s) for s in shooting.segments] == [3, 3]
    assert shooting.segments[0] == [(0, 100), (100, 200), (200, 300)]
    # F_C, each recording's state at rest, and y, v, p_A, p_B (no z: a static model) of its
    # second and third segment; one continuity residual for each of the latter
    assert len(shooting.unknowns) == 1 + 2 * 3 + 2 * 2 * 4
    assert shooting.residual_count == single.residual_count + 2 * 2 * 4
    assert "passes@0.1s:v_start" in shooting.labels()
    x_single = truth_point(single, fmu)
    x = truth_point(shooting, fmu)
    fitter = fit.Fitter(shooting, SerialExecutor())
    r = fitter.residuals(x)
    measured, continuity = r[:single.residual_count], r[single.residual_count:]
    assert len(continuity) == 16
    # restarted from the true state, a segment ends where the single simulation is: the gaps
    # (the solver's restarts) below 1e-3 of each state's scale
    assert np.max(np.abs(continuity)) < fit.CONTINUITY_WEIGHT * 1e-3
    assert np.max(np.abs(measured - fit.Fitter(single, SerialExecutor()).residuals(x_single))) < 1e-2
    # at the truth the measured residuals are the noise (scaled: about 1)
    assert 0.7 < np.sqrt(np.mean(measured ** 2)) < 1.3
    J = fitter.jacobian(x)
    j = shooting.labels().index("passes@0.1s:p_A_start")
    rows = np.flatnonzero(J[:, j])
    rows_per_signal = experiments[0].rows - 1
    samples = rows[rows < single.residual_count]
    # only the second segment's samples (101..200, rows 100..199 of each of y, p_A, p_B)
    assert set(samples % rows_per_signal) <= set(range(100, 200))
    assert samples.max() < 3 * rows_per_signal and len(samples) > 100
    # and the continuity residuals of its own start and of its end
    p_A_start = [label for label in shooting.labels() if label.startswith("passes@")].index(
        "passes@0.1s:p_A_start")
    assert set(rows[rows >= single.residual_count] - single.residual_count) >= {p_A_start}
    assert len(rows[rows >= single.residual_count]) <= 4 + 1
    # a parameter's column reaches every segment
    assert np.count_nonzero(J[:single.residual_count, 0]) > 0.9 * single.residual_count
