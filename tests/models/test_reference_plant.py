"""The Python reference plant (eqs. 6-13) on its own: no FMU needed."""
import math

import numpy as np
import pytest

from hydrocyl.models.parameters import default_parameters, output_names
from hydrocyl.models.reference_plant import ReferencePlant

STEP = 1e-3


def test_defaults_are_the_plant_table():
    assert ReferencePlant().parameters == default_parameters()


def test_overrides_are_checked_by_name_and_value():
    assert ReferencePlant({"m": 60.0}).parameters["m"] == 60.0
    with pytest.raises(ValueError, match="mass"):
        ReferencePlant({"mass": 60.0})
    with pytest.raises(ValueError, match="m = -1"):
        ReferencePlant({"m": -1.0})
    # the Enumeration friction_model by item name or value, as the FMU holds it
    assert ReferencePlant({"friction_model": "Karnopp"}).parameters["friction_model"] == 2
    assert ReferencePlant({"friction_model": 1.0}).parameters["friction_model"] == 1
    with pytest.raises(ValueError, match="friction_model must be one of LuGre"):
        ReferencePlant({"friction_model": "Coulomb"})


def test_simulate_rejects_mismatched_inputs():
    with pytest.raises(ValueError):
        ReferencePlant().simulate(STEP, [0.0, 0.0], [0.0])
    with pytest.raises(ValueError):
        ReferencePlant().simulate(0.0, [0.0], [0.0])


def test_static_start_is_an_equilibrium():
    """The default start has p_A A_A = p_B A_A/phi and z = 0: no force, no flow with U = 0."""
    plant = ReferencePlant()
    assert np.all(plant.derivatives(plant.initial_state(), 0.0, 0.0) == 0.0)
    result = plant.simulate(STEP, np.zeros(50), np.zeros(50))
    assert np.all(result["y"] == plant.parameters["y_start"])
    assert np.all(result["a"] == 0.0) and np.all(result["jerk"] == 0.0)


def test_closed_valve_conserves_the_oil_in_each_chamber():
    """With U = 0, eqs. 7-9 integrate to p = p_start - E_oil ln(V / V_start) in each chamber,
    whatever the motion: checks the signs of the volume terms and the integration."""
    plant = ReferencePlant()
    p = plant.parameters
    n = 300
    disturbance = np.where(np.arange(n) < 150, 3000.0, -3000.0)
    result = plant.simulate(STEP, np.zeros(n), disturbance)
    assert np.ptp(result["y"]) > 1e-3  # the piston really moved
    V_A = p["V_pipeA"] + p["A_A"] * result["y"]
    V_B = p["V_pipeB"] + p["A_A"] / p["phi"] * (p["H"] - result["y"])
    V_A0 = p["V_pipeA"] + p["A_A"] * p["y_start"]
    V_B0 = p["V_pipeB"] + p["A_A"] / p["phi"] * (p["H"] - p["y_start"])
    np.testing.assert_allclose(result["p_A"], p["p_A_start"] - p["E_oil"] * np.log(V_A / V_A0),
                               rtol=0, atol=1e-7 * p["p_0"])
    np.testing.assert_allclose(result["p_B"], p["p_B_start"] - p["E_oil"] * np.log(V_B / V_B0),
                               rtol=0, atol=1e-7 * p["p_0"])


def _acceleration(plant, state, U, F_d):
    return plant.outputs(state, U, F_d)["a"]


@pytest.mark.parametrize("overrides", [{}, {"E_oil": 1.8e9}, {"sigma_0": 1e6, "sigma_1": 100.0},
                                       {"friction_model": 1.0}, {"friction_model": 2.0}])
def test_jerk_is_the_derivative_of_the_acceleration(overrides):
    """The analytic jerk against a central difference of a along the state's own motion
    (d a(x(t))/dt = grad a . dx/dt with the inputs held), at seeded random states on both
    branches of eq. 10, with the valve saturated, and in end-stop contact."""
    plant = ReferencePlant(overrides)
    p = plant.parameters
    rng = np.random.default_rng(4)
    states = []
    for _ in range(40):
        states.append([rng.uniform(0.05, 0.45) * p["H"] / 0.5, rng.choice([-1, 1])
                       * rng.uniform(0.005, 0.4), rng.uniform(0.1, 0.9) * p["p_0"],
                       rng.uniform(0.1, 0.9) * p["p_0"],
                       rng.uniform(-1, 1) * (p["F_C"] + p["F_S"]) / p["sigma_0"]])
    states.append([-2e-5, -0.01, 5e6, 6e6, 0.0])            # pressed into the stop at y = 0
    states.append([p["H"] + 2e-5, 0.01, 5e6, 6e6, 0.0])     # and at y = H
    checked = 0
    for state in states:
        for U in (0.7, -0.4, 1.5, -3.0):
            F_d = 400.0
            x = np.array(state)
            rate = plant.derivatives(x, U, F_d)
            h = 1e-9
            numeric = (_acceleration(plant, x + h * rate, U, F_d)
                       - _acceleration(plant, x - h * rate, U, F_d)) / (2 * h)
            jerk = plant.outputs(x, U, F_d)["jerk"]
            assert jerk == pytest.approx(numeric, rel=1e-5, abs=1e-3), (state, U)
            checked += 1
    assert checked == 4 * len(states)


def test_valve_sign_moves_the_piston_and_the_valve_saturates():
    plant = ReferencePlant()
    n = 200
    forward = plant.simulate(STEP, np.full(n, 0.5), np.zeros(n))
    backward = plant.simulate(STEP, np.full(n, -0.5), np.zeros(n))
    assert forward["v"][-1] > 0.05 and forward["y"][-1] > plant.parameters["y_start"]
    assert backward["v"][-1] < -0.05 and backward["y"][-1] < plant.parameters["y_start"]
    beyond = plant.simulate(STEP, np.full(n, 3.0), np.zeros(n))
    at_limit = plant.simulate(STEP, np.full(n, plant.parameters["U_max"]), np.zeros(n))
    for name in output_names():
        np.testing.assert_array_equal(beyond[name], at_limit[name])


@pytest.mark.parametrize("velocity", [-0.3, -0.02, 0.001, 0.05, 0.5])
def test_lugre_steady_sliding_is_the_stribeck_curve(velocity):
    """At z = sgn(v) g(v)/sigma_0 the bristles are in steady state (dz/dt = 0, eq. 12) and
    eq. 13 reduces to the static curve sgn(v) (F_C + F_S exp(-|v|/v_s)) + F_v v (eq. 11)."""
    plant = ReferencePlant()
    p = plant.parameters
    g = p["F_C"] + p["F_S"] * math.exp(-abs(velocity) / p["v_s"])
    state = [0.25, velocity, 2e6, 4e6, math.copysign(g / p["sigma_0"], velocity)]
    assert plant.derivatives(state, 0.0, 0.0)[4] == pytest.approx(0.0, abs=1e-15)
    expected = math.copysign(g, velocity) + p["F_v"] * velocity
    assert plant.outputs(state, 0.0, 0.0)["F_f"] == pytest.approx(expected, rel=1e-12)


def test_end_stop_holds_the_piston_against_a_large_disturbance():
    plant = ReferencePlant()
    n = 1000
    result = plant.simulate(STEP, np.full(n, -0.5), np.full(n, 20000.0))
    assert result["y"].min() < 0.0                      # it did reach the stop at y = 0
    assert result["y"].min() > -1e-3                    # and the contact held it there
    # still resting on it at the end, creeping only as the chamber pressures settle
    assert result["y"][-1] < 0.0 and abs(result["v"][-1]) < 1e-3


def test_valve_open_against_a_near_stall_load_drives_p_A_towards_the_pump_pressure():
    """Valve fully open against 37 kN (the stall force is about 39 kN): p_A climbs to within
    3 % of p_0 along the steep square root of eq. 10 while the piston still creeps forward."""
    p = default_parameters()
    load, p_B_start = 37000.0, 1e6
    p_A_start = (load + p_B_start * p["A_A"] / p["phi"]) / p["A_A"]   # static start
    plant = ReferencePlant({"y_start": 0.1, "p_A_start": p_A_start, "p_B_start": p_B_start})
    n = 600
    result = plant.simulate(STEP, np.full(n, 1.0), np.full(n, load))
    assert 0 < p["p_0"] - result["p_A"].max() < 0.03 * p["p_0"]
    assert result["v"][-1] > 0 and result["y"][-1] > 0.1
    assert np.all(np.isfinite(result["jerk"]))


@pytest.mark.parametrize("overrides", [{}, {"E_oil": 1.8e9}])
def test_reference_tolerance_is_converged(overrides):
    """The reference's default tolerance against a run 1000 times tighter: within 1e-8 of each
    output's magnitude, far below the validation tolerances."""
    plant = ReferencePlant(overrides)
    n = 150
    U = np.where(np.arange(n) < 75, 0.6, -0.6)
    F_d = np.full(n, 500.0)
    default = plant.simulate(STEP, U, F_d)
    tight = plant.simulate(STEP, U, F_d, rtol=1e-12, atol=1e-14)
    for name in output_names():
        scale = np.abs(tight[name]).max()
        assert np.abs(default[name] - tight[name]).max() <= 1e-8 * scale, name


def test_restarting_at_communication_points_does_not_change_the_solution():
    plant = ReferencePlant()
    coarse = plant.simulate(2 * STEP, np.full(50, 0.4), np.full(50, 500.0))
    fine = plant.simulate(STEP, np.full(100, 0.4), np.full(100, 500.0))
    for name in ("y", "v", "p_A", "p_B", "z"):
        scale = np.abs(fine[name]).max()
        np.testing.assert_allclose(coarse[name], fine[name][::2], rtol=0, atol=1e-8 * scale)
