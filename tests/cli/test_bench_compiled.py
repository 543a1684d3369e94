"""hydrocyl bench compiled: the closed loop stepped in C (tests/c/closed_loop.c) from the plant,
controller and scenario-signals FMUs' binaries, in the Python master's order."""
from __future__ import annotations

from hydrocyl.cli.bench_compiled import bench_compiled
from support import controller_fmu_path, fmu_path, scenario_signals_fmu_path


def test_the_c_driver_steps_the_three_fmus_as_the_python_master():
    """the Python master's positions bit for bit, with the sensor noise (the accelerometer's,
    drawn by the controller FMU)"""
    fmu_path(), controller_fmu_path(), scenario_signals_fmu_path()
    report = bench_compiled("fig1", "fixed", "accelerometer", repeats=1)
    assert report["steps"] == 3000 and report["compiled_s"] > 0
    assert report["largest_position_difference_m"] == 0.0
