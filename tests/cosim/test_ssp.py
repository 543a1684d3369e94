"""The closed loop as an SSP 1.0 file (hydrocyl export-ssp, hydrocyl.cosim.ssp): valid against
the SSP schema, holding the three FMUs, their connections, the scenario's parameters and the
experiment (and OMSimulator's annotation of its master); run by libcosim as `hydrocyl run
--master libcosim` runs and by fmpy as `hydrocyl run --master fmpy` runs, bit for bit with the
controller FMU (--controller-fmu) (docs/controller-fmu.md#third-party-masters); `--master
jacobi` is `--control-delay 1` where the disturbance is constant (Fig. 1). OMSimulator's runner
is tested with a stand-in binary (CI has no OMSimulator)."""
from __future__ import annotations

import dataclasses
import json
import math
import sys
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd
from fmpy.validation import validate_fmu

from hydrocyl import cli
from hydrocyl.cosim.controller_fmu import controller_parameters
from hydrocyl.cosim import master as master_module
from hydrocyl.cosim.master import control_steps
from hydrocyl.cosim.plant import run_cosimulation
from hydrocyl.cosim.scenario import load_scenario
from hydrocyl.cosim.ssp import (bound_value, export_ssp, scenario_signals_parameters,
                                system_parameters)
from hydrocyl.paths import shown_path
from hydrocyl.studies.ssp_runs import python_run, run_fmpy, run_libcosim, run_omsimulator
from support import controller_fmu_path, fmu_path, scenario_signals_fmu_path

DURATION = 0.5


@pytest.fixture(scope="module")
def fmus():
    return {"plant_fmu": fmu_path(), "controller_fmu": controller_fmu_path(),
            "scenario_fmu": scenario_signals_fmu_path()}


def exported(tmp_path, fmus, name, mode, noise="none"):
    scenario = load_scenario(name, {"duration": DURATION}).with_mode(mode).with_noise_case(noise)
    return scenario, export_ssp(scenario, noise != "none", tmp_path / f"{name}.ssp", **fmus)


def test_the_ssd_is_ssp_1_0_with_the_loop_the_parameters_and_the_experiment(tmp_path, fmus):
    scenario, ssp = exported(tmp_path, fmus, "fig2", "varying", "accelerometer")
    ssd = read_ssd(str(ssp), validate=True)  # against the SSP 1.0 schema
    components = {c.name: c for c in ssd.system.elements}
    assert set(components) == {"plant", "controller", "scenario"}
    assert "y" in {c.name for c in components["plant"].connectors if c.kind == "output"}
    assert "y_nom" in {c.name for c in components["scenario"].connectors if c.kind == "output"}
    bound = {name: {p.name: (p.type, p.value) for b in c.parameterBindings
                    for values in b.parameterValues for p in values.parameters}
             for name, c in components.items()}
    identifiers = {"plant": fmus["plant_fmu"], "controller": fmus["controller_fmu"],
                   "scenario": fmus["scenario_fmu"]}
    for name, parameters in system_parameters(scenario, True).items():
        variables = {v.name: v for v in
                     fmpy.read_model_description(str(identifiers[name])).modelVariables}
        assert {parameter: (f"ssv:{kind}", text) for parameter, (kind, text)
                in bound[name].items()} == {parameter: bound_value(variables[parameter], value)
                                            for parameter, value in parameters.items()}
    assert set(bound["controller"]) == set(controller_parameters(scenario, True))
    assert bound["controller"]["acceleration_std"] == ("Real", "0.02")
    assert bound["controller"]["noise_seed"] == ("Real", "2.0")
    assert bound["controller"]["mode"] == ("Integer", "2")  # the Enumeration's item value
    assert bound["scenario"]["trajectory"] == ("Integer", "0")
    connections = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
                   for c in ssd.system.connections}
    assert ("controller", "U", "plant", "U") in connections
    assert ("scenario", "F_d", "plant", "F_d") in connections
    with zipfile.ZipFile(ssp) as archive:
        assert {"resources/HydraulicCylinderLuGre.fmu", "resources/AdaptiveController.fmu",
                "resources/ScenarioSignals.fmu"} <= set(archive.namelist())
        text = archive.read("SystemStructure.ssd").decode()
    assert f'stopTime="{DURATION}"' in text and 'baseStepSize="0.001"' in text
    # OMSimulator's fixed-step master, the step and the plant's rtol (1e-6) as the tolerance
    assert ('<oms:FixedStepMaster description="oms-ma" stepSize="0.001" '
            'relativeTolerance="1e-06" />') in text


# In the varying mode the Python controller's Gamma function (math.gamma) and the controller
# FMU's (C) differ in the last bits, and those differences grow where eq. 18's signs switch: at
# most 2.2e-10 m measured between the SSP and the Python master with the Python controller on
# Fig. 2 over 0.5 s (docs/controller-fmu.md#third-party-masters); with the controller FMU in the
# Python master the runs are the same bit for bit.
VARYING_ROUNDING = 1e-9


def assert_reproduced(master, scenario, noisy, fmus):
    """The SSP run of ``master`` is the Python master's with that master's semantics: bit for bit
    with the SSP's controller FMU in every mode, and with the Python controller in the modes
    none and fixed; and not the Jacobi master's, which lacks the master's start or clock."""
    same_controller = python_run(scenario, noisy, master=master.master,
                                 controller_fmu=fmus["controller_fmu"])
    assert len(master.error) == len(same_controller.error) == control_steps(
        DURATION, dataclasses.replace(scenario.controller, master=master.master))
    assert np.array_equal(master.error, same_controller.error)
    python = python_run(scenario, noisy, master=master.master)
    if scenario.controller.mode == "varying":
        assert np.max(np.abs(master.error - python.error)) <= VARYING_ROUNDING
    else:
        assert np.array_equal(master.error, python.error)
    jacobi = python_run(scenario, noisy, master="jacobi")
    shortest = min(len(jacobi.error), len(master.error))
    assert not np.array_equal(master.error[:shortest], jacobi.error[:shortest])


@pytest.mark.parametrize("mode", ["none", "fixed", "varying"])
@pytest.mark.parametrize("name", ["fig1", "fig2"])  # F_d constant, and periodic
def test_each_master_runs_it_as_hydrocyl_run_with_its_semantics(tmp_path, fmus, name, mode):
    """libcosim: Jacobi with the outputs transferred at the start, on its clock of integer
    nanoseconds (``--master libcosim``); fmpy: Jacobi from connections at zero, on the clock of
    the steps added up (``--master fmpy``)"""
    scenario, ssp = exported(tmp_path, fmus, name, mode)
    assert_reproduced(run_libcosim(ssp, DURATION, scenario.controller.delta), scenario, False, fmus)
    assert_reproduced(run_fmpy(ssp, DURATION, scenario.controller.delta), scenario, False, fmus)


@pytest.mark.parametrize("mode", ["fixed", "varying"])
def test_each_master_runs_a_noisy_loop_as_hydrocyl_run_with_its_semantics(tmp_path, fmus, mode):
    """the controller FMU draws the same noise sequence as the Python master"""
    scenario, ssp = exported(tmp_path, fmus, "fig2", mode, "accelerometer")
    assert_reproduced(run_libcosim(ssp, DURATION, scenario.controller.delta), scenario, True, fmus)
    assert_reproduced(run_fmpy(ssp, DURATION, scenario.controller.delta), scenario, True, fmus)


def test_hydrocyl_run_with_libcosims_semantics_and_the_controller_fmu_is_libcosims_run(tmp_path,
                                                                                       fmus):
    """the documented command, from the command line: its CSV's positions are libcosim's"""
    scenario, ssp = exported(tmp_path, fmus, "fig2", "varying")
    master = run_libcosim(ssp, DURATION, scenario.controller.delta)
    assert cli.main(["run", "fig2", "--mode", "varying", "--set", f"duration={DURATION + 1e-3}",
                     "--master", "libcosim", "--controller-fmu", str(fmus["controller_fmu"]),
                     "--out", str(tmp_path)]) == 0
    rows = np.loadtxt(tmp_path / "fig2_varying.csv", delimiter=",", skiprows=2, comments="#")
    assert np.array_equal(rows[1:, 1] - rows[1:, 10], master.error)  # y - y_nom at t_1 ... t_N
    info = json.loads((tmp_path / "fig2_varying.json").read_text())
    assert info["controller"]["master"] == "libcosim"
    assert info["controller_fmu"] == shown_path(fmus["controller_fmu"])


def test_jacobi_is_a_delay_of_one_period_where_the_disturbance_is_constant():
    """reading a(t_k) before F_d(t_k) changes nothing when F_d is constant (Fig. 1), and costs
    the adaptive modes error when it varies (Fig. 2); without the delay the error is smaller"""
    for name in ("fig1", "fig2"):
        scenario = load_scenario(name, {"duration": DURATION}).with_mode("fixed")
        jacobi = python_run(scenario, False, master="jacobi")
        delayed = python_run(scenario, False, control_delay=1)
        if name == "fig1":
            assert np.array_equal(jacobi.error, delayed.error)
            assert python_run(scenario, False).rms() < 0.1 * delayed.rms()
        else:
            assert jacobi.rms() > 1.1 * delayed.rms()


def test_fmpy_runs_it_from_connectors_at_zero(tmp_path, fmus):
    """fmpy's simulate_ssp starts every connector at 0: its first step is the plant's open-loop
    step with U = 0 and F_d = 0 (then it is a Jacobi loop); its clock adds up the steps."""
    scenario, ssp = exported(tmp_path, fmus, "fig1", "fixed")
    master = run_fmpy(ssp, DURATION, scenario.controller.delta)
    time, steps = 0.0, 0
    while time < DURATION:  # fmpy's clock: the step added up (3 s take 3001 steps of 1 ms)
        time, steps = time + scenario.controller.delta, steps + 1
    assert len(master.error) == steps
    assert control_steps(DURATION, dataclasses.replace(scenario.controller, master="fmpy")) == steps
    assert control_steps(3.0, dataclasses.replace(scenario.controller, master="fmpy")) == 3001
    first = run_cosimulation(fmus["plant_fmu"], scenario.plant_overrides(), 1e-3, [0.0], [0.0],
                             hold="zero")["y"][0]
    y_nom = scenario.trajectory.evaluate(1e-3)[0]
    assert master.error[0] == first - y_nom
    assert np.isfinite(master.error).all() and master.rms() < 1e-3



def test_omsimulators_clock_adds_up_the_steps_and_hands_their_differences():
    """OMSimulator's clock, block by block as the master loop asks for it: the points are the
    running sum of the step, each step the difference of the two points it joins"""
    clock, sums, total = master_module._Clock("sum_differences", 1e-3), [], 0.0
    for _ in range(1001):
        sums.append(total)
        total += 1e-3
    points, steps = [], []
    for start, stop in ((0, 600), (600, 1000)):
        block_points, block_steps = clock.block(start, [k * 1e-3 for k in range(start, stop)])
        points += block_points
        steps += list(block_steps)
    assert points == sums[:1000]
    assert steps == [b - a for a, b in zip(sums, sums[1:])]
    assert steps != [1e-3] * 1000  # the differences are not all the step


def test_omsimulators_semantics_are_a_delay_of_one_period_on_its_clock():
    """--master omsimulator: F_d(t_k) set before the plant's outputs are read and U one period
    later, as --control-delay 1, on the clock above: on Fig. 2 (F_d periodic) the run is
    --control-delay 1's but for the last bits of the plant's step times, not --master jacobi's"""
    scenario = load_scenario("fig2", {"duration": DURATION}).with_mode("fixed")
    omsimulator = python_run(scenario, False, master="omsimulator")
    delayed = python_run(scenario, False, control_delay=1)
    assert len(omsimulator.error) == len(delayed.error) == round(DURATION / 1e-3)
    assert not np.array_equal(omsimulator.error, delayed.error)
    assert np.max(np.abs(omsimulator.error - delayed.error)) < 1e-12
    jacobi = python_run(scenario, False, master="jacobi")
    assert np.max(np.abs(omsimulator.error - jacobi.error)) > 1e-6

FAKE_OMSIMULATOR = """#!{python}
# writes the MAT file (MATLAB 4, OpenModelica's binTrans layout) OMSimulator would: t_0, then every
# communication point twice, before and after the connections are applied
import sys
import numpy as np
arguments = dict(a.split("=", 1) for a in sys.argv[2:])
assert arguments["--stopTime"] == repr(0.001 + 0.001), arguments
print({message!r})
names = ["time", "m.closed_loop.plant.y", "m.closed_loop.scenario.y_nom", "m.closed_loop.plant.m"]
time = [0.0, 0.001, 0.001, 0.002, 0.002]
y = [0.1, 0.25, 0.2, 0.35, 0.3]
y_nom = [0.1, 0.125, 0.125, 0.0, 0.0]
def matrix(out, name, values, kind):  # kind: 0 double, 20 int32, 51 text as uint8
    values = np.asarray(values)
    out.write(np.array([kind, *values.shape, 0, len(name) + 1], np.int32).tobytes())
    out.write(name.encode() + b"\\0")
    dtype = {{0: np.float64, 20: np.int32, 51: np.uint8}}[kind]
    out.write(values.astype(dtype).tobytes(order="F"))
width = max(map(len, names))
text = lambda rows: np.array([[ord(c) for c in r.ljust(width)] for r in rows]).T
with open(arguments["--resultFile"], "wb") as out:
    matrix(out, "Aclass", text(["Atrajectory", "1.1", "", "binTrans"])[:11], 51)
    matrix(out, "name", text(names), 51)
    matrix(out, "description", text(["" for _ in names]), 51)
    matrix(out, "dataInfo", [[0, 2, 2, 1], [1, 2, -3, 2], [0, 0, 0, 0], [-1, -1, -1, -1]], 20)
    matrix(out, "data_1", [[0.0, 0.002], [60.0, 60.0]], 0)
    matrix(out, "data_2", [time, y, y_nom], 0)
"""


def test_the_omsimulator_runner_stops_on_t_n_and_reads_the_points_after_the_connections(
        tmp_path, monkeypatch):
    """(a stand-in binary writing OMSimulator's result file: CI has no OMSimulator)"""
    binary = tmp_path / "OMSimulator"
    monkeypatch.setenv("OMSIMULATOR", str(binary))
    binary.write_text(FAKE_OMSIMULATOR.format(python=sys.executable, message="info: ran"))
    binary.chmod(0o755)
    run = run_omsimulator(tmp_path / "loop.ssp", 0.002, 0.001)
    # the last point at each time, the name ending in y_nom stored negated (dataInfo's sign)
    assert run.error.tolist() == [0.2 - -0.125, 0.3 - -0.0]
    binary.write_text(FAKE_OMSIMULATOR.format(python=sys.executable,
                                              message="error:   [stepUntil] fmi2_doStep failed"))
    with pytest.raises(RuntimeError, match="fmi2_doStep failed"):
        run_omsimulator(tmp_path / "loop.ssp", 0.002, 0.001)


def test_export_ssp_refuses_bad_input_before_writing(tmp_path, capsys):
    assert cli.main(["export-ssp", "fig1", "--out", str(tmp_path / "loop.zip")]) == 2
    assert "ends in .ssp" in capsys.readouterr().err
    assert cli.main(["export-ssp", "fig1", "--set", "controller.control_delay=1",
                     "--out", str(tmp_path / "loop.ssp")]) == 2
    assert "the master decides the delay" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
    assert cli.main(["validate-controller", "--scenario", "fig1", "nosuch"]) == 2
    captured = capsys.readouterr()
    assert "no scenario file 'nosuch'" in captured.err and captured.out == ""


@pytest.mark.parametrize("fmi_version", [2, 3])
@pytest.mark.parametrize("name", ["fig2", "fig3"])  # asymptotic and periodic, periodic F_d
def test_the_scenario_fmu_gives_the_nominal_trajectory_and_disturbance_bit_for_bit(fmus, name,
                                                                                  fmi_version):
    """as the Python trajectory and disturbance compute them with libm, one time at a time (the
    master loop's numpy arrays are the same where numpy's exp, sin and cos are libm's), in
    either FMI version"""
    scenario = load_scenario(name, {"duration": DURATION})
    fmu = scenario_signals_fmu_path(fmi_version)
    if fmi_version == 3:
        assert validate_fmu(str(fmu)) == []
    # (the parameters' types as the SSD binds them, the FMI 2.0 FMU's; the same table)
    variables = {v.name: v for v in
                 fmpy.read_model_description(str(fmus["scenario_fmu"])).modelVariables}
    start = {}
    for name, value in scenario_signals_parameters(scenario).items():
        kind, text = bound_value(variables[name], value)  # (the Enumeration by its item's value)
        start[name] = int(text) if kind == "ssv:Integer" else float(text)
    rows = fmpy.simulate_fmu(str(fmu), stop_time=DURATION, output_interval=1e-3,
                             start_values=start)
    d = scenario.disturbance
    for k, row in enumerate(rows):
        t = k * 1e-3
        assert tuple(row)[1:5] == scenario.trajectory.evaluate(t), t
        assert row["F_d"] == d.constant + d.amplitude * math.sin(2 * math.pi * d.frequency * t + d.phase)
