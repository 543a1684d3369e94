"""hydrocyl bench compiled: the closed loop stepped in C (tests/c/closed_loop.c) from the plant,
controller and scenario-signals FMUs' binaries, in the Python master's order."""
from __future__ import annotations

import numpy as np
import pytest

from hydrocyl import cli
from hydrocyl.cli.bench_compiled import bench_compiled
from hydrocyl.cosim.scenario import load_scenario
from support import controller_fmu_path, fmu_path, scenario_signals_fmu_path


def test_the_c_driver_steps_the_three_fmus_as_the_python_master():
    """the Python master's positions bit for bit, with the sensor noise (the accelerometer's,
    drawn by the controller FMU), after two whole runs on each side"""
    fmu_path(), controller_fmu_path(), scenario_signals_fmu_path()
    scenario = load_scenario("fig1")
    times = np.arange(3000) * 1e-3
    if not np.array_equal(scenario.trajectory.evaluate_array(times)[0],
                          [scenario.trajectory.evaluate(t)[0] for t in times.tolist()]):
        pytest.skip("numpy's exp is not libm's here: the master's nominal differs in the last bit")
    report, = bench_compiled("fig1", ("fixed",), "accelerometer", repeats=1, runs=2)
    assert report["mode"] == "fixed" and report["steps"] == 3000 and report["compiled_s"] > 0
    assert report["largest_position_difference_m"] == 0.0


def test_the_command_prints_one_row_per_adaptive_mode(capsys):
    """--mode all (the default): none, fixed and varying measured in one run, each row with its
    ratio and the positions' comparison"""
    fmu_path(), controller_fmu_path(), scenario_signals_fmu_path()
    assert cli.main(["bench", "compiled", "--scenario", "fig1", "--repeats", "1",
                     "--runs", "1"]) == 0
    out = capsys.readouterr().out
    assert "one measurement = 1 whole run on each side" in out
    rows = [line.split() for line in out.splitlines()
            if line.split()[:1] in (["none"], ["fixed"], ["varying"])]
    assert [row[0] for row in rows] == ["none", "fixed", "varying"]
    for row in rows:
        c_us, python_us, ratio = float(row[1]), float(row[3]), float(row[5])
        assert c_us > 0 and python_us > 0
        assert ratio == pytest.approx(python_us / c_us, rel=0.03, abs=0.05)  # (all rounded)
        assert "Python master's" in " ".join(row[6:])
