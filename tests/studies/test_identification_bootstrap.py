"""The parametric bootstrap of a fit (hydrocyl identify --bootstrap N): data resampled from the
fitted model, a quantised signal quantised anew, the others with white noise at the fit's noise
levels, refitted from the fit's own start; refits the structure
check flags left out and counted; each interval the estimate +- Student's t times the kept refits'
standard deviation in the fit's scale; the Jacobian's kept beside it; bad numbers of refits
refused."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.stats import t as student_t

from hydrocyl import cli
from hydrocyl.studies.identification import bootstrap as bootstrap_module
from hydrocyl.studies.identification.bootstrap import BootstrapJob, Refit, bootstrap, refit, resampled, with_bootstrap
from hydrocyl.studies.identification.coverage import problem_of, synthetic_experiments
from hydrocyl.studies.identification.data import quantisation_step
from hydrocyl.studies.identification.design import EXAMPLE_CYLINDER
from hydrocyl.studies.identification.fit import INITIAL_SIGNAL, FitFailed, Fitter, simulate_job
from hydrocyl.studies.identification.report import CHECKED_RESIDUAL_LIMIT, summary
from hydrocyl.studies.identification.uncertainty import analyse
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
    again = resampled(problem, fitted.x, np.random.default_rng(8))
    for index, experiment in enumerate(new):
        simulated = simulate_job(problem.job(fitted.x, index, 0, (index, 0)))
        assert np.array_equal(experiment.U, problem.experiments[index].U)
        start = problem.parameters(fitted.x, index)
        for name, samples in experiment.measured.items():
            noise = samples[1:] - simulated[name]
            level = problem.noise[index][name]
            q = quantisation_step(problem.experiments[index].measured[name])
            if name == "y":
                # the position sensor's 1 µm steps: read on a grid of that step, drawn anew
                assert q == pytest.approx(1e-6, rel=1e-6) and quantisation_step(samples) == pytest.approx(q)
                assert np.max(np.abs(noise)) <= q / 2 * (1 + 1e-6)
                assert np.std(noise) == pytest.approx(q / np.sqrt(12), rel=0.1)
                grids = [np.median(np.mod(d.measured["y"], q)) for d in (experiment, again[index])]
                assert abs(grids[0] - grids[1]) > 1e-3 * q
                continue
            # 500 samples of white noise: their standard deviation within 10 % of the level
            assert q is None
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


def test_a_refit_repeats_the_fit_from_its_start_not_from_the_estimate(fitted, monkeypatch):
    started = []

    class Recording:
        def __init__(self, problem, executor):
            started.append(problem)

        def fit(self, max_evaluations):
            raise FitFailed("stopped here")

    monkeypatch.setattr(bootstrap_module, "Fitter", Recording)
    assert refit(BootstrapJob(fitted.problem, fitted.x, 0, 60)) == "stopped here"
    again = started[0]
    assert again.start == fitted.problem.start
    estimate = [u.value(float(x)) for u, x in zip(fitted.problem.unknowns, fitted.x)]
    for j, unknown in enumerate(again.unknowns[:len(NAMES)]):
        assert unknown.start == fitted.problem.start[unknown.name] != pytest.approx(estimate[j], rel=1e-3)
    # the initial states from the resampled first samples, as the fit guessed its own
    for unknown in again.unknowns[len(NAMES):]:
        assert unknown.start == again.experiments[unknown.experiment].measured[INITIAL_SIGNAL[unknown.name]][0]


def test_flagged_refits_are_left_out_and_counted(fitted, monkeypatch):
    values = np.array(bootstrap(fitted, 4, 60)["values"])

    def flag_the_first_two(job):
        return Refit(values[job.index].tolist(), job.index < 2)

    monkeypatch.setattr(bootstrap_module, "refit", flag_the_first_two)
    too_few = bootstrap(fitted, 4, 60)
    assert too_few == {"refits": 2, "failed": [], "flagged": 2,
                       "error": "bootstrap: only 2 of 4 refits ended unflagged (2 flagged by the structure check)"}
    analysis = analyse(fitted)
    assert with_bootstrap(analysis, too_few) == analysis | {"intervals": {
        "method": "jacobian", "bootstrap_failed": too_few["error"]}}
    monkeypatch.setattr(bootstrap_module, "refit", lambda job: Refit(values[job.index % 4].tolist(), job.index < 2))
    kept = bootstrap(fitted, 6, 60)
    assert (kept["refits"], kept["flagged"]) == (4, 2)
    assert kept["values"] == np.roll(values, -2, axis=0).tolist()  # refits 2-5: values 2, 3, 0, 1


def test_identify_writes_the_bootstrap_intervals_and_keeps_the_jacobians(tmp_path, capsys):
    data = tmp_path / "data"
    assert cli.main(["experiment", "--out", str(data), "--duration", "0.5", "--fmu", str(fmu_path())]) == 0
    out = tmp_path / "fit"
    # the recorded cylinder's other values given, so that the fit of these two can explain the data
    others = [f"{name}={value!r}" for name, value in EXAMPLE_CYLINDER.items() if name not in NAMES]
    assert cli.main(["identify", *map(str, sorted(data.glob("*.csv"))), "--parameters", ",".join(NAMES),
                     *[arg for setting in others for arg in ("--set", setting)],
                     "--out", str(out), "--bootstrap", "3", "--workers", "2", "--no-plot",
                     "--fmu", str(fmu_path())]) == 0
    info = json.loads((out / "identified.json").read_text())
    assert not info["structure"]["flagged"]
    assert info["intervals"] == {"method": "bootstrap", "refits": 3, "failed": [], "flagged": 0}
    for entry in info["parameters"].values():
        assert set(entry) == {"value", "ci95", "ci95_jacobian", "unit", "start"}
        assert entry["ci95"] != entry["ci95_jacobian"]
        assert entry["ci95"][0] < entry["value"] < entry["ci95"][1]
    # LuGre's bootstrap intervals were not checked by the Monte Carlo: the report says so
    assert info["intervals_checked"] is False
    printed = capsys.readouterr().out
    assert "the intervals from a bootstrap of 3 refits" in printed
    assert "the intervals (bootstrap) are not checked for the LuGre friction model" in printed


def test_identify_keeps_the_fit_when_the_bootstrap_gives_no_intervals(tmp_path, capsys, monkeypatch):
    data = tmp_path / "data"
    assert cli.main(["experiment", "--out", str(data), "--duration", "0.5", "--fmu", str(fmu_path())]) == 0
    monkeypatch.setattr(bootstrap_module, "refit", lambda job: Refit([0.0], flagged=True))
    out = tmp_path / "fit"
    assert cli.main(["identify", *map(str, sorted(data.glob("*.csv"))), "--parameters", ",".join(NAMES),
                     "--out", str(out), "--bootstrap", "3", "--workers", "1", "--no-plot",
                     "--fmu", str(fmu_path())]) == 0
    info = json.loads((out / "identified.json").read_text())
    why = "bootstrap: only 0 of 3 refits ended unflagged (3 flagged by the structure check)"
    assert info["intervals"] == {"method": "jacobian", "bootstrap_failed": why}
    assert all("ci95_jacobian" not in entry for entry in info["parameters"].values())
    assert f"  {why}: the intervals are the Jacobian's" in capsys.readouterr().out


@pytest.mark.parametrize("model, method, starts, checked", [
    (0.0, "jacobian", 1, True), (0.0, "bootstrap", 4, False),
    (1.0, "jacobian", 4, False), (1.0, "bootstrap", 3, False), (1.0, "bootstrap", 4, True)])
def test_intervals_are_checked_for_the_model_method_and_starts_the_monte_carlo_had(fitted, model, method,
                                                                                   starts, checked):
    analysis = analyse(fitted)
    analysis["intervals"] = {"method": method}
    endings = [{"start": {}, "cost": 1.0}] * starts
    info = summary(fitted, analysis, "serial", {"friction_model": model}, endings)
    assert info["intervals_checked"] is checked
    assert ("starts" in info) == (starts > 1)
    # residuals further above the noise than the Monte Carlo's fits ended: a pit, not checked
    assert analysis["structure"]["worst"]["rms_over_noise"] <= CHECKED_RESIDUAL_LIMIT
    analysis["structure"]["worst"]["rms_over_noise"] = 1.01 * CHECKED_RESIDUAL_LIMIT
    assert summary(fitted, analysis, "serial", {"friction_model": model}, endings)["intervals_checked"] is False
