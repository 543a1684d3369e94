"""The baselines: the Ziegler-Nichols tuning, and that each baseline tracks on the plant FMU."""
import cmath
import json
import math

import numpy as np
import pytest

from hydrocyl.cli import main as cli_main
from hydrocyl.control import baselines
from hydrocyl.control.pid_tuning import (frequency_response, linearised_plant, ultimate_point,
                                         ziegler_nichols_gains)
from hydrocyl.cosim.master import simulate
from hydrocyl.cosim.scenario import load_scenario
from hydrocyl.paths import DEFAULT_FMU

needs_fmu = pytest.mark.skipif(not DEFAULT_FMU.exists(), reason="the FMU is built by ci/setup.sh")


def rms_error_mm(result) -> float:
    assert result.status == "completed", result.message
    return float(np.sqrt(np.mean((result.data["y"] - result.data["y_nom"]) ** 2)) * 1e3)


def test_the_ultimate_point_puts_the_loop_on_the_stability_limit():
    parameters = load_scenario("fig1").plant_parameters()
    A, B = linearised_plant(parameters, parameters["y_start"], parameters["p_A_start"], parameters["p_B_start"])
    K_u, omega_u = ultimate_point(A, B, delay=1e-3)
    loop = K_u * frequency_response(A, B, omega_u, 1e-3)
    assert abs(loop - (-1.0)) < 1e-9  # K_u G(j w_u) = -1: the Nyquist curve passes through -1
    # the loop is closed-loop stable just below K_u: below it the phase at the crossover is above -180
    assert cmath.phase(frequency_response(A, B, 0.5 * omega_u, 1e-3)) > -math.pi
    # near the hydraulic resonance sqrt(E_oil A_A^2 (1/V_A + 1/(phi^2 V_B)) / m), about 51 rad/s here
    assert 30.0 < omega_u < 80.0
    gains = ziegler_nichols_gains(parameters, 1e-3)
    assert gains.K_p == pytest.approx(0.6 * K_u) and gains.T_u == pytest.approx(2 * math.pi / omega_u)
    assert gains.T_i == pytest.approx(gains.T_u / 2) and gains.T_d == pytest.approx(gains.T_u / 8)


@needs_fmu
def test_the_valve_pid_tracks_within_what_a_pid_gives():
    # measured (hydrocyl reproduce): RMS 6.68 mm, final 0.33 mm, never saturated on fig1
    result = simulate(load_scenario("fig1"), mode="pid")
    assert 3.0 < rms_error_mm(result) < 10.0
    assert abs(result.data["y"][-1] - result.data["y_nom"][-1]) < 1e-3
    assert np.max(np.abs(result.data["U"])) < 1.0


@needs_fmu
def test_the_run_reports_the_gains_the_pid_tuned_and_only_the_pid(tmp_path, capsys):
    scenario = load_scenario("fig3")
    expected = ziegler_nichols_gains(scenario.plant_parameters(), scenario.controller.delta)
    assert cli_main(["run", "fig3", "--mode", "pid", "--out", str(tmp_path)]) == 0
    assert f"K_p = {expected.K_p:.5g} 1/m, T_i = {expected.T_i:.5g} s" in capsys.readouterr().out
    reported = json.loads((tmp_path / "fig3_pid.json").read_text())["controller_tuning"]
    assert reported == expected._asdict()
    assert cli_main(["run", "fig3", "--mode", "varying", "--out", str(tmp_path)]) == 0
    assert "gains tuned" not in capsys.readouterr().out
    assert "controller_tuning" not in json.loads((tmp_path / "fig3_varying.json").read_text())


@needs_fmu
def test_the_exact_model_tracks_and_its_friction_observer_is_what_makes_it():
    # measured: 0.0255 mm RMS on fig1 noise-free; without dF_f/dt (no friction model) 0.21 mm
    assert rms_error_mm(simulate(load_scenario("fig1"), mode="model_exact")) < 0.04
    assert rms_error_mm(simulate(load_scenario("fig1"), mode="model_exact", noisy=True)) < 0.04


@needs_fmu
def test_without_the_friction_derivative_the_model_based_control_is_worse(monkeypatch):
    monkeypatch.setattr(baselines.FlatnessController, "friction_rate", lambda self, v, a: 0.0)
    assert rms_error_mm(simulate(load_scenario("fig1"), mode="model_exact")) > 0.1


@needs_fmu
def test_the_rough_model_costs_the_model_based_control_accuracy():
    # measured on fig2 (mass 20 % high, E_oil 20 % low in the rough model): 0.063 mm vs 0.317 mm
    exact = rms_error_mm(simulate(load_scenario("fig2"), mode="model_exact"))
    rough = rms_error_mm(simulate(load_scenario("fig2"), mode="model_rough"))
    assert exact < 0.1 and 3 * exact < rough < 1.0


def test_model_rough_takes_the_rough_hydraulics_and_the_identified_friction():
    scenario = load_scenario("stiff_friction")
    rough = baselines.build_controller(scenario.controller.__class__(mode="model_rough"),
                                       scenario.rough_model_parameters(), scenario.plant_parameters())
    exact = baselines.build_controller(scenario.controller.__class__(mode="model_exact"),
                                       scenario.rough_model_parameters(), scenario.plant_parameters())
    assert rough.model.m == 60.0 and exact.model.m == 50.0
    assert exact.friction["sigma_0"] == 1e6 and rough.friction["sigma_0"] == 2500.0
