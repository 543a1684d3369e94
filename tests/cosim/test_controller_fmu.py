"""The controller FMU (fmu_src/AdaptiveController/, models/controller.toml) on the generic FMI
layer: built by the plant's pipeline with linux64 and win64 binaries and sources/, valid for
fmpy, and in the master loop in place of the Python controller the same run, on Figs. 1-3 in
each adaptive mode and noise case (none, accelerometer, all sensors; shortened to 0.3 s here; `hydrocyl
validate-controller` runs them at full length): bit for bit in the modes none and fixed, within
VARYING_TOLERANCE in the varying mode, and bit for bit there too once Python's Gamma function is
libm's, the one function the C does not share with Python."""
from __future__ import annotations

import ctypes
import ctypes.util
import dataclasses
import math
import zipfile

import fmpy
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

import hydrocyl.control.fractional as fractional
from hydrocyl.control.controller import (ADAPTIVE_MODES, DUMMY_SCALINGS, JERK_SOURCES,
                                         ControllerSettings)
from hydrocyl.fmu.model import CONTROLLER_MODEL
from hydrocyl.models.ranges import MAX_MEMORY_STEPS
from hydrocyl.cosim.controller_fmu import INPUTS as CONTROLLER_INPUTS
from hydrocyl.cosim.controller_fmu import OUTPUTS, FmuController, controller_parameters
from hydrocyl.fmu import build as builder
from hydrocyl.fmu.fmi3 import build_fmu3
from hydrocyl.cosim.master import simulate
from hydrocyl.cosim.plant import PlantError, set_parameters
from hydrocyl.cosim.scenario import load_scenario
from hydrocyl.errors import UserError
from hydrocyl.studies.controller_fmu_validation import cases, compare, validate_case
from support import controller_fmu_path

DURATION = 0.3


def test_the_fmu_has_both_binaries_and_its_sources_and_fmpy_finds_no_problem():
    fmu = controller_fmu_path()
    names = zipfile.ZipFile(fmu).namelist()
    assert {"binaries/linux64/AdaptiveController.so", "binaries/win64/AdaptiveController.dll",
            "sources/model.c", "sources/fmi2Functions.c"} <= set(names)
    assert validate_fmu(str(fmu)) == []
    description = fmpy.read_model_description(str(fmu))
    assert description.coSimulation is not None and description.modelExchange is None


@pytest.mark.parametrize("scenario, mode, noise", cases())
def test_the_fmu_runs_the_python_controllers_loop(scenario, mode, noise):
    result = validate_case(scenario, mode, noise, DURATION, controller_fmu_path())
    assert result.steps == round(DURATION / 1e-3)
    assert result.problems == []
    if mode != "varying":
        assert not any(result.differences.values())


class _LibmGamma:
    """``math`` with libm's tgamma as its gamma, for hydrocyl.control.fractional."""

    def __init__(self):
        libm = ctypes.CDLL(ctypes.util.find_library("m"))
        self.gamma = libm.tgamma
        self.gamma.restype, self.gamma.argtypes = ctypes.c_double, [ctypes.c_double]

    def __getattr__(self, name):
        return getattr(math, name)


@pytest.mark.parametrize("scenario, noise", [("fig2", "none"), ("fig3", "all_sensors")])
def test_with_libms_gamma_in_python_the_varying_mode_is_bit_for_bit(scenario, noise, monkeypatch):
    loaded = load_scenario(scenario, {"duration": DURATION}).with_noise_case(noise)
    noisy = noise != "none"
    in_c = simulate(loaded, mode="varying", noisy=noisy, controller_fmu=controller_fmu_path())
    python = simulate(loaded, mode="varying", noisy=noisy)
    assert any(compare(python, in_c).differences.values())  # math.gamma is not tgamma
    monkeypatch.setattr(fractional, "math", _LibmGamma())
    python = simulate(loaded, mode="varying", noisy=noisy)
    result = compare(python, in_c)
    assert not any(result.differences.values()) and result.problems == []


def test_baseline_modes_and_unrepresentable_seeds_are_refused():
    with pytest.raises(UserError, match="adaptive modes"):
        controller_parameters(load_scenario("fig1").with_mode("pid"), noisy=False)
    seeded = load_scenario("fig2", {"noise.seed": 2 ** 53})
    with pytest.raises(UserError, match="noise seed"):
        controller_parameters(seeded, noisy=True)


def test_a_memory_that_is_no_multiple_of_delta_gives_nan_and_a_warning():
    parameters = controller_parameters(load_scenario("fig1"), noisy=False) | {"memory": 0.0205}
    controller = FmuController(parameters, controller_fmu_path())
    try:
        U = controller.step(0.1, 0.0, 0.0, 2.255e6, 1e5, 0.1, 0.0, 0.0, 0.0)
    finally:
        controller.close()
    assert math.isnan(U)
    assert any("whole multiple of delta" in message for message in controller.messages)


def test_the_tables_defaults_are_the_python_controllers():
    """models/controller.toml states the defaults of ControllerSettings, LOCKUP_STEPS, the rough
    model (the plant's) and no noise, its codes the indices of the settings' names; model.h's
    ring length is ranges.MAX_MEMORY_STEPS"""
    defaults = CONTROLLER_MODEL.table.default_parameters()
    scenario = dataclasses.replace(load_scenario("fig1"), controller=ControllerSettings(),
                                   rough_model={})
    expected = controller_parameters(scenario, noisy=False)
    assert {name: defaults[name] for name in expected} == expected
    # the codes: Integers over the indices of the settings' names
    variables = {v.name: v for v in CONTROLLER_MODEL.table.variables}
    for name, names in (("mode", ADAPTIVE_MODES), ("dummy_scaling", DUMMY_SCALINGS),
                        ("jerk_source", JERK_SOURCES)):
        code = variables[name]
        assert (code.type, code.minimum, code.maximum) == ("Integer", 0, len(names) - 1), name
    noise = {name: value for name, value in defaults.items() if name not in expected}
    assert noise and not any(noise.values())
    header = (CONTROLLER_MODEL.sources / "model.h").read_text()
    assert f"#define MAX_MEMORY_STEPS {MAX_MEMORY_STEPS}\n" in header


def test_an_fmu_state_taken_mid_run_continues_the_same():
    parameters = controller_parameters(load_scenario("fig2").with_noise_case("all_sensors"), True)
    controller = FmuController(parameters, controller_fmu_path())
    fmu = controller._fmu
    try:
        def steps(count):
            return [controller.step(0.1 + 1e-5 * k, 1e-3 * math.sin(k), 0.1 * math.cos(k), 2.3e6,
                                    4e6, 0.1, 0.0, 0.0, 10.0) for k in range(count)]
        steps(30)
        state = fmu.getFMUstate()
        first = steps(40)
        fmu.setFMUstate(state)
        controller._steps = 30  # (the wrapper's count of the communication points)
        assert steps(40) == first
        fmu.freeFMUstate(state)
    finally:
        controller.close()


def _steps_of(fmu_file, version: int, parameters: dict[str, float], inputs) -> list[list[float]]:
    """Every output after each step of the FMI ``version`` FMU, the inputs set before each."""
    md = fmpy.read_model_description(str(fmu_file))
    variables = {v.name: v for v in md.modelVariables}
    vr = {name: v.valueReference for name, v in variables.items()}
    slave = (FMU2Slave if version == 2 else FMU3Slave)(
        guid=md.guid, unzipDirectory=fmpy.extract(str(fmu_file)),
        modelIdentifier="AdaptiveController", instanceName="controller")
    get, set_ = ((slave.getReal, slave.setReal) if version == 2
                 else (slave.getFloat64, slave.setFloat64))
    slave.instantiate()
    if version == 2:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
    else:
        slave.enterInitializationMode(startTime=0.0)
    set_parameters(slave, variables, parameters)
    slave.exitInitializationMode()
    outputs = [vr[name] for name in OUTPUTS]
    rows = []
    for k, values in enumerate(inputs):
        set_([vr[name] for name in CONTROLLER_INPUTS], values)
        slave.doStep(k * 1e-3, 1e-3)
        rows.append(get(outputs))
    slave.terminate()
    slave.freeInstance()
    return rows


def test_the_fmi_3_fmu_steps_as_the_fmi_2_fmu_bit_for_bit(tmp_path):
    fmi3 = tmp_path / "AdaptiveController.fmu"
    with pytest.MonkeyPatch.context() as patch:  # linux64 only: the FMI 2.0 FMU has the others
        patch.setattr(builder, "available_targets", lambda: ())
        build_fmu3(fmi3, model=CONTROLLER_MODEL)
    assert validate_fmu(str(fmi3)) == []
    parameters = controller_parameters(load_scenario("fig2").with_noise_case("all_sensors"), True)
    inputs = [[0.1 + 1e-6 * k, 1e-3 * math.sin(k), 0.1 * math.cos(0.3 * k), 2.3e6 + 1e3 * k,
               4e6, 0.0, 0.1, 1e-4 * k, 0.0, 10.0] for k in range(60)]
    assert _steps_of(fmi3, 3, parameters, inputs) == _steps_of(controller_fmu_path(), 2,
                                                                parameters, inputs)


@pytest.mark.parametrize("settings", [
    {"controller.jerk_source": "analytic"},
    {"controller.dummy_scaling": "constant", "controller.lockup_by_dummy": True,
     "controller.dummy": 20.0},
    {"controller.memory": 0.005, "controller.A": 0.5, "controller.gamma": 0.3},
], ids=["analytic_jerk", "constant_dummy", "short_memory"])
def test_the_other_settings_run_the_python_controllers_loop(settings, monkeypatch):
    """bit for bit with libm's Gamma in Python (the one function they do not share)"""
    monkeypatch.setattr(fractional, "math", _LibmGamma())
    loaded = load_scenario("fig2", {"duration": DURATION} | settings)
    for mode in ("fixed", "varying"):
        python = simulate(loaded, mode=mode, noisy=True)
        in_c = simulate(loaded, mode=mode, noisy=True, controller_fmu=controller_fmu_path())
        result = compare(python, in_c)
        assert result.problems == [] and not any(result.differences.values()), (mode, result)


def test_a_code_outside_its_bounds_is_refused_at_initialization():
    parameters = controller_parameters(load_scenario("fig1"), noisy=False) | {"mode": 3}
    with pytest.raises(PlantError, match=r"(?s)refused its initialization.*mode = 3 must be an integer in \[0, 2\]"):
        FmuController(parameters, controller_fmu_path())
