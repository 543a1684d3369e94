"""The parametric bootstrap of a fit (hydrocyl identify --bootstrap N): data resampled from the
fitted model with the fit's noise levels, refitted from the estimate; each interval the estimate
+- Student's t times the refits' standard deviation in the fit's scale; the Jacobian's kept
beside it; bad numbers of refits refused."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.stats import t as student_t

from hydrocyl import cli
from hydrocyl.studies.identification.bootstrap import bootstrap, resampled
from hydrocyl.studies.identification.coverage import problem_of, synthetic_experiments
from hydrocyl.studies.identification.fit import Fitter, simulate_job
from hydrocyl.studies.sweep.executors import SerialExecutor
from support import fmu_path

NAMES = ("F_C", "F_v")


@pytest.fixture(scope="module")
def fitted():
    experiments = synthetic_experiments(NAMES, {}, 3, 0.5, str(fmu_path()))
    problem = problem_of(experiments, NAMES, {}, str(fmu_path()))
    return Fitter(problem, SerialExecutor()).fit(60)


def test_resampled_data_are_the_fitted_model_plus_noise_at_its_levels(fitted):
    problem = fitted.problem
    new = resampled(problem, fitted.x, np.random.default_rng(7))
    for index, experiment in enumerate(new):
        simulated = simulate_job(problem.job(fitted.x, index, 0, (index, 0)))
        assert np.array_equal(experiment.U, problem.experiments[index].U)
        start = problem.parameters(fitted.x, index)
        for name, samples in experiment.measured.items():
            noise = samples[1:] - simulated[name]
            level = problem.noise[index][name]
            # 500 samples of white noise: their standard deviation within 10 % of the level
            assert np.std(noise) == pytest.approx(level, rel=0.1)
            assert abs(np.mean(noise)) < 4 * level / np.sqrt(len(noise))
            assert abs(samples[0] - start[f"{name}_start"]) < 6 * level


def test_the_intervals_are_t_times_the_refits_scatter(fitted):
    result = bootstrap(fitted, 4, 60)
    assert result["refits"] == 4 and result["failed"] == []
    values = np.array(result["values"])
    t = student_t.ppf(0.975, 3)
    for j, (label, unknown) in enumerate(zip(fitted.problem.labels(), fitted.problem.unknowns)):
        scaled = np.array([unknown.x_of(v) for v in values[:, j]])
        assert np.ptp(scaled) > 0  # each refit saw other noise
        low, high = result["ci95"][label]
        half = t * np.std(scaled, ddof=1)
        assert unknown.x_of(low) == pytest.approx(fitted.x[j] - half, rel=1e-9, abs=1e-12)
        assert unknown.x_of(high) == pytest.approx(fitted.x[j] + half, rel=1e-9, abs=1e-12)
    # the same seeds, the same refits
    assert bootstrap(fitted, 4, 60)["values"] == result["values"]


def test_identify_writes_the_bootstrap_intervals_and_keeps_the_jacobians(tmp_path, capsys):
    data = tmp_path / "data"
    assert cli.main(["experiment", "--out", str(data), "--duration", "0.5", "--fmu", str(fmu_path())]) == 0
    out = tmp_path / "fit"
    assert cli.main(["identify", *map(str, sorted(data.glob("*.csv"))), "--parameters", ",".join(NAMES),
                     "--out", str(out), "--bootstrap", "3", "--workers", "2", "--no-plot",
                     "--fmu", str(fmu_path())]) == 0
    info = json.loads((out / "identified.json").read_text())
    assert info["intervals"] == {"method": "bootstrap", "refits": 3, "failed": []}
    for entry in info["parameters"].values():
        assert set(entry) == {"value", "ci95", "ci95_jacobian", "unit", "start"}
        assert entry["ci95"] != entry["ci95_jacobian"]
        assert entry["ci95"][0] < entry["value"] < entry["ci95"][1]
    # LuGre's bootstrap intervals were not checked by the Monte Carlo: the report says so
    assert info["intervals_checked"] is False
    printed = capsys.readouterr().out
    assert "the intervals from a bootstrap of 3 refits" in printed
    assert "the intervals (bootstrap) are not checked for the LuGre friction model" in printed
