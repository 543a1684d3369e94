"""The experiment design's passes: their speeds as given, out and back to the start, the valve
feed-forward at each speed; the speed below which the static friction law falls; and what
hydrocyl experiment records of the speeds it was given."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hydrocyl import cli
from hydrocyl.models.parameters import default_parameters
from hydrocyl.studies.identification.design import (EXAMPLE_CYLINDER, PASS_SPEEDS, REST_SHARE,
                                                    SAMPLING_STEP, STATIC_PASS_SPEEDS,
                                                    falling_friction_speed, nominal_valve_speed,
                                                    programmes)
from support import fmu_path


@pytest.mark.parametrize("speeds", [PASS_SPEEDS, STATIC_PASS_SPEEDS, (0.03,)])
def test_the_passes_run_out_and_back_at_the_given_speeds(speeds):
    duration = 2.0
    passes = programmes(duration, speeds)[0]
    assert passes.name == "passes" and passes.pass_speeds == speeds
    t = np.arange(int(round(duration / SAMPLING_STEP)) + 1) * SAMPLING_STEP
    y_ref, U_ff = passes.reference(t, 0.25)
    velocity = np.diff(y_ref) / SAMPLING_STEP
    # the reference moves at the speeds only, each both ways, and rests between
    moving = np.abs(velocity) > 1e-9
    levels = sorted({round(float(v), 9) for v in velocity[moving]})
    assert levels == sorted([-s for s in speeds] + list(speeds))
    assert not moving[: int(REST_SHARE * duration / SAMPLING_STEP) - 1].any()
    assert y_ref[-1] == pytest.approx(0.25, abs=1e-12)
    # the feed-forward is the reference's velocity over the nominal valve speed
    inside = moving & (U_ff[:-1] != 0)
    assert np.allclose(U_ff[:-1][inside] * nominal_valve_speed(), velocity[inside], rtol=1e-6)
    assert ", ".join(f"{v * 1e3:g}" for v in speeds) + " mm/s" in passes.description


def test_the_static_law_falls_below_its_falling_friction_speed():
    cylinder = default_parameters() | EXAMPLE_CYLINDER
    F_S, F_v, v_s = cylinder["F_S"], cylinder["F_v"], cylinder["v_s"]

    def slope(v):  # of the static Stribeck law F_C + F_S exp(-v/v_s) + F_v v, for v > 0
        return F_v - F_S / v_s * math.exp(-v / v_s)

    band = falling_friction_speed(cylinder)
    assert 0.05 < band < 0.06  # 52.8 mm/s for the example cylinder
    assert slope(0.999 * band) < 0 < slope(1.001 * band)
    assert min(STATIC_PASS_SPEEDS) > band > max(PASS_SPEEDS[:-1])
    # a viscous friction steeper than the Stribeck drop near rest: never falls
    assert falling_friction_speed(cylinder | {"F_v": 1.01 * F_S / v_s}) == 0.0


def test_experiment_records_the_pass_speeds_it_was_given(tmp_path, capsys):
    out = tmp_path / "data"
    assert cli.main(["experiment", "--out", str(out), "--duration", "0.5", "--fmu", str(fmu_path()),
                     "--set", "friction_model=1", "--pass-speeds", "0.04,0.06"]) == 0
    # the static law of the example cylinder falls below 52.8 mm/s: 0.04 m/s sticks and slips
    assert "the passes at 0.04 m/s stick and slip" in capsys.readouterr().out
    info = json.loads((out / "experiment.json").read_text())
    assert info["pass_speeds"] == [0.04, 0.06]
    assert "40, 60 mm/s" in info["programmes"]["passes"]["description"]
    table = np.loadtxt(out / "programmes" / "passes.csv", delimiter=",", skiprows=2)
    velocity = np.diff(table[:, 1]) / SAMPLING_STEP
    assert np.max(velocity) == pytest.approx(0.06, rel=1e-6)
