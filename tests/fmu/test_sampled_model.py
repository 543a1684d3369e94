"""The generic FMI layer hosts a second model with no change to its files: a sampled-data PI
controller (tests/fmu/sampled_model/: its table and its folder SampledPI/) without continuous
states or event indicators, whose output is computed from its input and its discrete state, which
each co-simulation step updates once. Both FMI versions are built by the same pipeline as the
plant's FMUs, pass fmpy's validation, and step as the controller's equations say, bit for bit,
with its Integer and Boolean parameters (the plant has Enumerations only)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import fmpy
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Model, FMU2Slave, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu

from hydrocyl.cosim.plant import set_parameters
from hydrocyl.fmu import build as builder
from hydrocyl.fmu.build import build_fmu
from hydrocyl.fmu.fmi3 import build_fmu3
from hydrocyl.fmu.header import generate_header
from hydrocyl.fmu.model import FmuModel
from hydrocyl.models.table import ModelTable
from hydrocyl.paths import FMU_SOURCES

FOLDER = Path(__file__).parent / "sampled_model"
MODEL = FmuModel(FOLDER / "SampledPI", ModelTable(FOLDER / "sampled_pi.toml", "SampledPI"))
STEP = 1e-3
ERRORS = [0.1, 0.25, -0.4, 0.0, 0.3] * 4   # the input e at each communication point


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """The model's FMI 2.0 and 3.0 FMUs, linux64 only (the cross binaries are the plant's
    tests')."""
    out = tmp_path_factory.mktemp("sampled")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(builder, "available_targets", lambda: ())
        build_fmu(out / "fmi2" / "SampledPI.fmu", model=MODEL)
        build_fmu3(out / "fmi3" / "SampledPI.fmu", model=MODEL)
    return {version: out / f"fmi{version}" / "SampledPI.fmu" for version in (2, 3)}


def expected_outputs(k_p=2.0, k_i=50.0, reverse=False, decimation=1):
    """u at each communication point, from the controller's equations in the FMU's order of
    operations: u = k_p e + k_i I there (negated when reverse), then at every decimation-th step
    I += e h decimation (h as the FMU computes it, the step's end minus its start)."""
    integral, t, outputs = 0.0, 0.0, []
    for k, e in enumerate(ERRORS, start=1):
        u = k_p * e + k_i * integral
        outputs.append(-u if reverse else u)
        t_end = t + STEP
        if k % decimation == 0:
            integral += e * (t_end - t) * decimation
        t = t_end
    return outputs


def run(fmu_file, version, start=None, read_back=None):
    """u at each communication point: e set there, u read, then one doStep. ``start``: the
    parameters, each set by its type (an Integer with fmi2SetInteger, fmi3SetInt32; a Boolean
    with fmi2SetBoolean, fmi3SetBoolean); ``read_back``: a dict that gets the discrete
    parameters' values as the FMU's getters return them after initialization."""
    md = fmpy.read_model_description(str(fmu_file))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave_class = FMU2Slave if version == 2 else FMU3Slave
    slave = slave_class(guid=md.guid, unzipDirectory=fmpy.extract(str(fmu_file)),
                        modelIdentifier="SampledPI", instanceName="pi")
    slave.instantiate()
    get, set_ = ((slave.getReal, slave.setReal) if version == 2
                 else (slave.getFloat64, slave.setFloat64))
    if version == 2:
        slave.setupExperiment(startTime=0.0)
    set_parameters(slave, {v.name: v for v in md.modelVariables}, start or {})
    slave.enterInitializationMode() if version == 2 else slave.enterInitializationMode(startTime=0.0)
    slave.exitInitializationMode()
    if read_back is not None:
        read_back["reverse"] = slave.getBoolean([vr["reverse"]])[0]
        read_back["decimation"] = (slave.getInteger if version == 2 else slave.getInt32)(
            [vr["decimation"]])[0]
    outputs, t = [], 0.0
    for e in ERRORS:
        set_([vr["e"]], [e])
        outputs.append(get([vr["u"]])[0])
        slave.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
        t += STEP
    slave.terminate()
    slave.freeInstance()
    return outputs


def test_both_descriptions_pass_fmpy_validation_and_say_what_the_model_is(fmus):
    for version, fmu_file in fmus.items():
        assert validate_fmu(str(fmu_file)) == [], version
        md = fmpy.read_model_description(str(fmu_file))
        assert md.modelExchange is None and md.coSimulation.modelIdentifier == "SampledPI"
        assert md.numberOfContinuousStates == 0 and md.numberOfEventIndicators == 0
        assert md.derivatives == [] and [v.name for v in md.modelVariables if v.derivative] == []
        # the output's direct feedthrough from the input, derived from the equations
        assert [(u.variable.name, [d.name for d in u.dependencies]) for u in md.outputs] == \
            [("u", ["e"])]


def test_both_versions_step_as_the_equations_say_bit_for_bit(fmus):
    assert run(fmus[2], 2) == expected_outputs()
    assert run(fmus[3], 3) == expected_outputs()
    assert run(fmus[2], 2, {"k_p": 0.5, "k_i": 3.0}) == expected_outputs(0.5, 3.0)


@pytest.mark.parametrize("version", [2, 3])
def test_its_integer_and_boolean_parameters_are_set_read_and_act(fmus, version):
    """The table's Integer (decimation, 1 to 1000) and Boolean (reverse) parameters: declared
    as FMI's Integer and Boolean (3.0: Int32, Boolean), set and read with their functions, and
    acting as the equations say, bit for bit; a value beyond the Integer's bounds is refused."""
    md = fmpy.read_model_description(str(fmus[version]))
    types = {v.name: (v.type, v.min, v.max, v.start) for v in md.modelVariables}
    assert types["decimation"] == ("Integer" if version == 2 else "Int32", "1", "1000", "1")
    assert types["reverse"][0] == "Boolean" and types["reverse"][3] in ("false", False)
    read_back = {}
    assert run(fmus[version], version, {"k_p": 0.5, "reverse": True, "decimation": 3},
               read_back) == expected_outputs(0.5, 50.0, True, 3)
    assert read_back == {"reverse": True, "decimation": 3}
    with pytest.raises(FMICallException):
        run(fmus[version], version, {"decimation": 0})


def test_the_discrete_state_is_part_of_the_fmu_state(fmus):
    md = fmpy.read_model_description(str(fmus[2]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(fmus[2])),
                      modelIdentifier="SampledPI", instanceName="pi")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.setReal([vr["e"]], [0.2])
    slave.doStep(0.0, STEP)
    state = slave.getFMUstate()
    serialized = slave.serializeFMUstate(state)
    slave.doStep(STEP, STEP)
    after_two = slave.getReal([vr["u"]])
    slave.setFMUstate(state)
    assert slave.getReal([vr["u"]]) == [2.0 * 0.2 + 50.0 * 0.2 * STEP]
    slave.doStep(STEP, STEP)
    assert slave.getReal([vr["u"]]) == after_two
    slave.setFMUstate(slave.deSerializeFMUstate(serialized))
    slave.doStep(STEP, STEP)
    assert slave.getReal([vr["u"]]) == after_two
    slave.freeFMUstate(state)
    slave.terminate()
    slave.freeInstance()


def test_its_observer_runs_once_per_step(fmus):
    """Without continuous states the whole step is the observer's step: doStep warns (once per
    excursion) when u leaves +-u_limit."""
    md = fmpy.read_model_description(str(fmus[2]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    warnings = []

    def log(environment, instance_name, status, category, message):
        if category == b"logStatusWarning":
            warnings.append(message.decode())

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(log)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(fmus[2])),
                      modelIdentifier="SampledPI", instanceName="pi")
    slave.instantiate(loggingOn=True, callbacks=callbacks)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.setReal([vr["e"]], [0.6])     # u = 1.2 + 50 I > u_limit = 1 from the start
    statuses = [slave.fmi2DoStep(slave.component, k * STEP, STEP, True) for k in range(3)]
    assert statuses == [1, 0, 0]        # fmi2Warning once, then fmi2OK while u stays beyond
    assert warnings == ["u = 1.23 beyond u_limit = 1 at t = 0.001 s"]
    slave.terminate()
    slave.freeInstance()


def test_model_exchange_is_refused(fmus):
    for version, model_class in ((2, FMU2Model), (3, FMU3Model)):
        md = fmpy.read_model_description(str(fmus[version]))
        model = model_class(guid=md.guid, unzipDirectory=fmpy.extract(str(fmus[version])),
                            modelIdentifier="SampledPI", instanceName="me")
        with pytest.raises(Exception, match="nstantiate"):
            model.instantiate()


def test_make_builds_the_model_from_its_folder(tmp_path):
    """fmu_src/Makefile takes the model's folder (with its committed header)."""
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    folder = tmp_path / "SampledPI"
    shutil.copytree(MODEL.sources, folder)
    (folder / "model_variables.h").write_text(generate_header(MODEL.table))
    result = subprocess.run(["make", "-C", str(FMU_SOURCES), f"MODEL_DIR={folder}",
                             f"FMI_HEADERS={builder.FMI_HEADERS}", f"OUT={tmp_path / 'out'}"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert (tmp_path / "out" / "SampledPI.so").is_file()
    assert (tmp_path / "out" / "fmi3" / "SampledPI.so").is_file()
