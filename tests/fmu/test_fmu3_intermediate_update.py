"""FMI 3.0's intermediate update in co-simulation (providesIntermediateUpdate; FMI 3.0's
replacement of 2.0's input derivatives): inside fmi3DoStep the FMU calls the importer's
intermediateUpdate callback before it evaluates the equations at a new time, and the importer
may set the inputs U and F_d there (its requiredIntermediateVariables). A first-order hold given
that way is the 2.0 FMU's fmi2SetRealInputDerivatives bit for bit; the jerk output includes the
slope of F_d; only the required inputs can be set in Intermediate Update Mode, and nothing else
can be called there."""
from __future__ import annotations

import os
import shutil
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback

from hydrocyl.cosim.fmi3_plant import run_cosimulation_fmi3
from hydrocyl.cosim.plant import PlantError
from hydrocyl.fmu.fmi3 import DEFAULT_FMU3, build_fmu3
from hydrocyl.cosim.plant import set_parameters
from hydrocyl.models.parameters import input_names
from hydrocyl.paths import PLANT_IDENTIFIER
from support import OK, OUTPUTS, Plant

H, STEPS = 1e-3, 40
U_START, U_SLOPE = 0.1, 5.0          # 1, 1/s
F_START, F_SLOPE = 300.0, 2e4        # N, N/s


@pytest.fixture(scope="module")
def fmu3():
    """The FMI 3.0 FMU, or that of HYDROCYL_FUZZ_FMU3 (ci/fuzz.sh: the sanitizer build)."""
    if os.environ.get("HYDROCYL_FUZZ_FMU3"):
        return Path(os.environ["HYDROCYL_FUZZ_FMU3"])
    build_fmu3(DEFAULT_FMU3)
    return DEFAULT_FMU3


class Importer:
    """An FMI 3.0 co-simulation instance through fmpy with an intermediateUpdate callback that
    runs ``on_update(importer, time)``; ``times`` are the times the FMU asked for."""

    def __init__(self, fmu, required=("U", "F_d"), on_update=None, parameters=None):
        self.description = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.description.modelVariables}
        self.directory = extract(str(fmu))
        self.slave = FMU3Slave(guid=self.description.guid, unzipDirectory=self.directory,
                               modelIdentifier=PLANT_IDENTIFIER, instanceName="intermediate")
        self.on_update = on_update
        self.times: list[float] = []
        self.errors: list[str] = []
        self.failures: list[BaseException] = []
        self.slave.instantiate(
            loggingOn=True, logMessage=self._log,
            intermediateUpdate=self._update,
            requiredIntermediateVariables=[self.vr[name] for name in required])
        self.slave.enterInitializationMode(startTime=0.0)
        set_parameters(self.slave, {v.name: v for v in self.description.modelVariables},
                       parameters or {})
        self.slave.exitInitializationMode()
        self.time = 0.0

    def _log(self, environment, status, category, message):
        if status >= 3:
            self.errors.append(message.decode())

    def _update(self, environment, time, set_requested, get_allowed, step_finished,
                can_return_early, early_return_requested, early_return_time):
        self.times.append(time)
        assert set_requested and not get_allowed and not step_finished and not can_return_early
        if self.on_update:
            try:
                self.on_update(self, time)
            except FMICallException as failure:  # (raising cannot cross the C callback)
                self.failures.append(failure)

    def set(self, **values):
        if values:
            self.slave.setFloat64([self.vr[n] for n in values], list(values.values()))

    def get(self, *names):
        return self.slave.getFloat64([self.vr[n] for n in names])

    def step(self):
        self.slave.doStep(self.time, H)
        self.time += H

    def free(self):
        self.slave.freeInstance()
        shutil.rmtree(self.directory, ignore_errors=True)


def first_order_hold(importer: Importer, time: float) -> None:
    """The inputs of the current step's ramps at ``time``, computed as the 2.0 FMU interpolates
    them: the value at the step's start plus the slope times the time since."""
    elapsed = time - importer.time
    importer.set(U=importer.U + U_SLOPE * elapsed, F_d=importer.F_d + F_SLOPE * elapsed)


def test_the_inputs_and_only_they_are_intermediate_variables(fmu3):
    with zipfile.ZipFile(fmu3) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    assert root.find("CoSimulation").get("providesIntermediateUpdate") == "true"
    assert root.find("CoSimulation").get("canReturnEarlyAfterIntermediateUpdate") == "false"
    marked = [v.get("name") for v in root.find("ModelVariables")
              if v.get("intermediateUpdate") == "true"]
    assert marked == list(input_names())


@pytest.mark.parametrize("solver", ["Dormand-Prince", "Rosenbrock"])
def test_a_first_order_hold_through_intermediate_update_is_the_fmi2_input_derivative(fmu3,
                                                                                       solver):
    """The same ramps of U and F_d: as 2.0 input derivatives and as intermediate values that the
    importer computes as the 2.0 FMU interpolates. The states, and every output but the jerk,
    are equal bit for bit; the jerk's -dF_d/dt / m comes from the slope between the last two
    intermediate values (rounding of a difference quotient)."""
    ramped = Importer(fmu3, on_update=first_order_hold, parameters={"solver": solver})
    fmi2 = Plant().start({"solver": solver})
    for k in range(STEPS):
        ramped.U, ramped.F_d = U_START + U_SLOPE * k * H, F_START + F_SLOPE * k * H
        ramped.set(U=ramped.U, F_d=ramped.F_d)
        ramped.step()
        fmi2.set(U=ramped.U, F_d=ramped.F_d)
        fmi2.fmu.setRealInputDerivatives([fmi2.vr["U"], fmi2.vr["F_d"]], [1, 1],
                                         [U_SLOPE, F_SLOPE])
        assert fmi2.step(H) == OK
        by_fmi2 = dict(zip(OUTPUTS, fmi2.get(*OUTPUTS)))
        by_fmi3 = dict(zip(OUTPUTS, ramped.get(*OUTPUTS)))
        assert by_fmi3.pop("jerk") == pytest.approx(by_fmi2.pop("jerk"), rel=1e-9)
        assert by_fmi3 == by_fmi2
        assert ramped.get(*input_names()) == fmi2.get(*input_names())
    assert not ramped.failures and not ramped.errors
    fmi2.free()
    ramped.free()


def test_the_input_slopes_are_part_of_the_fmu_state(fmu3):
    ramped = Importer(fmu3, on_update=first_order_hold)
    ramped.U, ramped.F_d = 0.2, 400.0
    ramped.set(U=ramped.U, F_d=ramped.F_d)
    ramped.step()
    after_ramp = ramped.get(*OUTPUTS)
    state = ramped.slave.getFMUState()
    ramped.set(U=0.0, F_d=0.0)
    ramped.slave.doStep(ramped.time, H)   # (held now: first_order_hold sets the same values)
    ramped.slave.setFMUState(state)
    assert ramped.get(*OUTPUTS) == after_ramp
    # and into another instance, one without intermediate update, through the serialized form
    other = Importer(fmu3, required=())
    other.slave.setFMUState(other.slave.deserializeFMUState(
        ramped.slave.serializeFMUState(state)))
    assert other.get(*OUTPUTS) == after_ramp
    ramped.slave.freeFMUState(state)
    ramped.free()
    other.free()


def test_an_importer_that_sets_nothing_holds_the_inputs(fmu3):
    """The values set last remain (FMI 3.0, section 4.2.4.3): asked but given nothing, the FMU
    runs as with held inputs, bit for bit."""
    asked, held = Importer(fmu3), Importer(fmu3, required=())
    for importer in (asked, held):
        for k in range(STEPS):
            importer.set(U=U_START + U_SLOPE * k * H, F_d=F_START + F_SLOPE * k * H)
            importer.step()
    assert asked.get(*OUTPUTS) == held.get(*OUTPUTS)
    assert len(asked.times) > STEPS and not held.times
    asked.free()
    held.free()


def test_the_times_asked_for_lie_in_the_step_and_the_last_is_its_end(fmu3):
    importer = Importer(fmu3, on_update=first_order_hold)
    for k in range(STEPS):
        importer.U, importer.F_d = U_START, F_START
        start, first = importer.time, len(importer.times)
        importer.step()
        asked = importer.times[first:]
        assert all(start <= t <= start + H for t in asked)
        assert asked[-1] == start + H and len(asked) == len(set(asked))
    importer.free()


def test_only_the_required_inputs_can_be_set_in_intermediate_update_mode(fmu3):
    def set_F_d(importer, time):
        importer.set(F_d=500.0)

    importer = Importer(fmu3, required=("U",), on_update=set_F_d)
    with pytest.raises(FMICallException):
        importer.step()
    assert importer.failures and "not among the requiredIntermediateVariables" in \
        importer.errors[0]
    assert "a call inside the intermediateUpdate callback failed" in importer.errors[-1]
    with pytest.raises(FMICallException):   # the instance is in the Error state
        importer.step()
    importer.free()


@pytest.mark.parametrize("call", ["getFloat64", "doStep", "getFMUState", "terminate",
                                  "setParameter"])
def test_no_other_call_is_allowed_in_intermediate_update_mode(fmu3, call):
    def misbehave(importer, time):
        slave = importer.slave
        {"getFloat64": lambda: slave.getFloat64([importer.vr["y"]]),
         "doStep": lambda: slave.doStep(time, H),
         "getFMUState": slave.getFMUState,
         "terminate": slave.terminate,
         "setParameter": lambda: importer.set(m=10.0)}[call]()

    importer = Importer(fmu3, on_update=misbehave)
    with pytest.raises(FMICallException):
        importer.step()
    assert len(importer.failures) == 1
    assert importer.errors[0].startswith("fmi3")
    assert "Intermediate Update Mode" in importer.errors[0] or \
        "requiredIntermediateVariables" in importer.errors[0]
    importer.free()


def test_instantiation_refuses_intermediate_variables_it_cannot_serve(fmu3):
    description = read_model_description(str(fmu3))
    vr = {v.name: v.valueReference for v in description.modelVariables}
    directory = extract(str(fmu3))
    slave = FMU3Slave(guid=description.guid, unzipDirectory=directory,
                      modelIdentifier=PLANT_IDENTIFIER, instanceName="refused")
    messages = []

    def log(environment, status, category, message):
        messages.append(message.decode())

    def nothing(*arguments):
        pass

    for required, callback, words in (([vr["y"]], nothing, "only the inputs"),
                                      ([vr["m"]], nothing, "only the inputs"),
                                      ([vr["U"]], None, "without an intermediateUpdate")):
        with pytest.raises(Exception, match="Failed to instantiate"):
            slave.instantiate(logMessage=log, intermediateUpdate=callback,
                              requiredIntermediateVariables=required)
        assert words in messages[-1]
    keep = fmi3IntermediateUpdateCallback(nothing)
    assert not slave.fmi3InstantiateCoSimulation(
        b"refused", description.guid.encode(), b"", False, False, False, False, None, 1, None,
        slave.logMessage, keep)
    assert "requiredIntermediateVariables is NULL" in messages[-1]
    slave.freeLibrary()
    shutil.rmtree(directory, ignore_errors=True)


def test_the_plant_runner_gives_the_inputs_between_communication_points(fmu3):
    """hydrocyl.cosim.fmi3_plant: with a function as the hold the FMU follows it;
    an exception in them comes out of the run; a value the FMU refuses is a PlantError."""
    U = np.full(STEPS, 0.1)
    F_d = F_START + F_SLOPE * H * np.arange(STEPS)
    held = run_cosimulation_fmi3(fmu3, {}, H, U, F_d, hold="zero")
    ramped = run_cosimulation_fmi3(fmu3, {}, H, U, F_d,
                                   hold=lambda t, t_k: (0.1, F_START + F_SLOPE * t))
    by_hand = Importer(fmu3, on_update=lambda importer, t: importer.set(
        U=0.1, F_d=F_START + F_SLOPE * t))
    for k in range(STEPS):
        by_hand.set(U=0.1, F_d=F_d[k])
        by_hand.step()
    final = dict(zip(OUTPUTS, by_hand.get(*OUTPUTS)))
    by_hand.free()
    # (equal but for rounding: the runner's clock is k h, the Importer's a sum of h)
    assert {name: ramped[name][-1] for name in OUTPUTS} == pytest.approx(final, rel=1e-12)
    assert abs(ramped["y"][-1] - held["y"][-1]) > 1e-3 * abs(held["y"][-1] - held["y"][0])

    def broken(t, t_k):
        raise ZeroDivisionError("the importer's own error")

    with pytest.raises(ZeroDivisionError, match="the importer's own error"):
        run_cosimulation_fmi3(fmu3, {}, H, U, F_d, hold=broken)
    with pytest.raises(PlantError, match="not finite"):
        run_cosimulation_fmi3(fmu3, {}, H, U, F_d, hold=lambda t, t_k: (0.1, np.nan))
