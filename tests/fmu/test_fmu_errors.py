"""Bad input gets fmi2Error (or fmi2Discard) with a message, never a crash; the error state of the
FMI 2.0 state machine admits only the calls the standard allows there."""
from __future__ import annotations

import math
from ctypes import byref, c_double, c_int, c_uint

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2CoSimulation, fmi2LastSuccessfulTime, fmi2ModelExchange

from hydrocyl.models.parameters import default_parameters
from support import DISCARD, ERROR, Plant, model_description, value_references


def _raises_error(call, *args, **kwargs):
    with pytest.raises(FMICallException) as info:
        call(*args, **kwargs)
    assert info.value.status == ERROR


def _error_mentions(plant: Plant, *words: str) -> None:
    errors = plant.texts("logStatusError")
    assert errors, "no error message was logged"
    for word in words:
        assert word in errors[-1], errors[-1]


@pytest.mark.parametrize("name, value", [
    ("m", 0.0), ("m", -50.0), ("A_A", 0.0), ("phi", -2.0), ("H", 0.0), ("V_pipeA", 0.0),
    ("V_pipeB", -1e-4), ("E_oil", 0.0), ("K_v", 0.0), ("U_max", 0.0), ("sigma_0", 0.0),
    ("sigma_1", -1.0), ("F_C", 0.0), ("F_S", -1.0), ("F_v", -1.0), ("v_s", 0.0),
    ("k_stop", 0.0), ("d_stop", -1.0), ("rtol", 0.0), ("atol", -1e-8), ("p_r", -1.0),
    ("p_r", 3e7), ("p_0", 1e5), ("y_start", -0.01), ("y_start", 0.6),
])
def test_non_physical_parameters_fail_initialization_naming_the_variable(name, value):
    plant = Plant()
    plant.fmu.setupExperiment()
    plant.set(**{name: value})
    plant.fmu.enterInitializationMode()
    _raises_error(plant.fmu.exitInitializationMode)
    _error_mentions(plant, name, f"{value:g}")
    _raises_error(plant.fmu.doStep, 0.0, 1e-3)  # the error state accepts no step
    plant.free()


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_and_parameters_are_rejected(value):
    plant = Plant().start()
    _raises_error(plant.set, U=value)
    _error_mentions(plant, "U", "not finite")
    plant.free()
    plant = Plant()
    _raises_error(plant.set, E_oil=value)
    _error_mentions(plant, "E_oil")
    plant.free()


def test_a_rejected_set_changes_nothing():
    plant = Plant().start()
    vr = value_references()
    _raises_error(plant.fmu.setReal, [vr["U"], vr["F_d"]], [0.5, math.nan])
    assert plant.get("U", "F_d") == [0.0, 0.0]
    plant.free()


def test_unknown_value_references_outputs_and_fixed_parameters():
    plant = Plant().start()
    _raises_error(plant.fmu.getReal, [999])
    _error_mentions(plant, "unknown value reference 999")
    plant.free()
    for call, args, words in [
        ("setReal", ([999], [1.0]), ("999",)),
        ("setReal", ([value_references()["y"]], [0.1]), ("y", "output")),
        ("setReal", ([value_references()["m"]], [60.0]), ("m", "fixed")),
        ("getInteger", ([1],), ("fmi2GetInteger: y is a Real variable: use fmi2GetReal and "
                                "fmi2SetReal",)),
        ("setBoolean", ([999], [True]), ("unknown value reference 999",)),
        ("setBoolean", ([value_references()["solver"]], [True]),
         ("solver is an Enumeration variable: use fmi2GetInteger and fmi2SetInteger",)),
        ("getReal", ([value_references()["solver"]],),
         ("fmi2GetReal: solver is an Enumeration variable", "0 (Dormand-Prince) or 1 "
          "(Rosenbrock)")),
        ("setInteger", ([value_references()["friction_model"]], [1]),
         ("friction_model", "fixed", "fmi2ExitInitializationMode")),
    ]:
        plant = Plant().start()
        _raises_error(getattr(plant.fmu, call), *args)
        _error_mentions(plant, *words)
        plant.free()


@pytest.mark.parametrize("point, step, words", [
    (0.0, -1e-3, ("communicationStepSize", "positive")),
    (0.0, 0.0, ("communicationStepSize", "positive")),
    (0.0, math.nan, ("finite",)),
    (0.5, 1e-3, ("currentCommunicationPoint", "does not match")),
])
def test_bad_steps(point, step, words):
    plant = Plant().start()
    _raises_error(plant.fmu.doStep, point, step)
    _error_mentions(plant, *words)
    plant.free()


def test_calls_in_the_wrong_state():
    for calls in [
        [("doStep", (0.0, 1e-3))],
        [("exitInitializationMode", ())],
        [("getReal", ([1],))],
        [("setupExperiment", ()), ("enterInitializationMode", ()), ("setupExperiment", ())],
        [("setupExperiment", ()), ("enterInitializationMode", ()),
         ("exitInitializationMode", ()), ("enterInitializationMode", ())],
    ]:
        plant = Plant()
        for name, args in calls[:-1]:
            getattr(plant.fmu, name)(*args)
        name, args = calls[-1]
        _raises_error(getattr(plant.fmu, name), *args)
        _error_mentions(plant, "not allowed in state")
        plant.free()


def test_bad_setup_experiment_arguments():
    for kwargs, words in [({"tolerance": -1e-6}, ("tolerance",)),
                          ({"startTime": math.inf}, ("startTime",)),
                          ({"startTime": 1.0, "stopTime": 0.5}, ("stopTime",))]:
        plant = Plant()
        _raises_error(plant.fmu.setupExperiment, **kwargs)
        _error_mentions(plant, *words)
        plant.free()


def test_null_pointers_are_errors_not_crashes():
    plant = Plant().start()
    _raises_error(plant.fmu.fmi2GetReal, plant.fmu.component, None, 1, None)
    _error_mentions(plant, "NULL")
    plant.free()
    for function, args in [
        ("fmi2GetFMUstate", (None,)),
        ("fmi2SetFMUstate", (None,)),
        ("fmi2SerializedFMUstateSize", (None, None)),
        ("fmi2DeSerializeFMUstate", (None, 10, None)),
        ("fmi2GetRealStatus", (fmi2LastSuccessfulTime, None)),
        ("fmi2SetDebugLogging", (1, 2, None)),
    ]:
        plant = Plant().start()
        # (through fmpy's wrappers, which declare the C argument types)
        _raises_error(getattr(plant.fmu, function), plant.fmu.component, *args)
        _error_mentions(plant, "NULL")
        if function == "fmi2SetDebugLogging":
            # no instance at all: nothing to log through, still no crash
            _raises_error(plant.fmu.fmi2DoStep, None, 0.0, 1e-3, 1)
            plant.fmu.fmi2FreeInstance(None)
        plant.free()


def test_instantiate_rejects_wrong_guid_type_and_missing_callbacks():
    plant = Plant()
    instantiate = plant.fmu.fmi2Instantiate
    guid = model_description().guid.encode()
    callbacks = byref(plant.callbacks)
    for name, fmu_type, fmu_guid, words in [
        (b"x", fmi2CoSimulation, b"{00000000-0000-0000-0000-000000000000}", "fmuGUID"),
        (b"x", fmi2ModelExchange + 7, guid, "fmuType must be fmi2ModelExchange or fmi2CoSimulation"),
        (b"", fmi2CoSimulation, guid, "instanceName"),
    ]:
        plant.messages.clear()
        assert instantiate(name, fmu_type, fmu_guid, b"", callbacks, 0, 1) is None
        assert words in plant.messages[-1][2]
    assert instantiate(b"x", fmi2CoSimulation, guid, b"", None, 0, 1) is None
    plant.free()


def test_unsupported_functions_return_error_with_a_message():
    vr = (c_uint * 1)(value_references()["y"])
    order = (c_int * 1)(1)
    value = (c_double * 1)(0.0)
    for function, args, words in [
        ("fmi2GetDirectionalDerivative", (vr, 1, vr, 1, value, value), "not supported"),
        ("fmi2SetRealInputDerivatives", (vr, 1, order, value), "not supported"),
        ("fmi2GetRealOutputDerivatives", (vr, 1, order, value), "not supported"),
        ("fmi2CancelStep", (), "not allowed"),
    ]:
        plant = Plant().start()
        _raises_error(getattr(plant.fmu, function), plant.fmu.component, *args)
        _error_mentions(plant, function, words)
        plant.free()


def test_error_state_admits_only_what_the_standard_allows():
    plant = Plant().start()
    plant.set(U=0.3)
    plant.step(0.01)
    saved = plant.fmu.getFMUstate()
    expected_after_restore = None
    _raises_error(plant.set, U=math.nan)  # -> error state
    # allowed in the error state: get values (for debugging), FMU states, logging, reset, free
    assert len(plant.get()) == 8
    extra = plant.fmu.getFMUstate()
    plant.fmu.freeFMUstate(extra)
    plant.fmu.setDebugLogging(True, [])
    # not allowed: anything that advances or sets up the simulation
    for name, args in [("doStep", (0.01, 1e-3)), ("setReal", ([value_references()["U"]], [0.1])),
                       ("terminate", ()), ("enterInitializationMode", ()),
                       ("getRealStatus", (fmi2LastSuccessfulTime,))]:
        _raises_error(getattr(plant.fmu, name), *args)
        _error_mentions(plant, "not allowed in state error")
    # a state stored before the error restarts the simulation
    plant.fmu.setFMUstate(saved)
    plant.fmu.doStep(0.01, 1e-3)
    expected_after_restore = plant.get("y")
    plant.fmu.freeFMUstate(saved)
    assert math.isfinite(expected_after_restore[0])
    # reset returns to instantiated with the defaults
    _raises_error(plant.set, U=math.inf)
    plant.fmu.reset()
    plant.start()
    assert plant.get("y", "U") == [default_parameters()["y_start"], 0.0]
    plant.free()


def test_solver_failure_discards_and_reports_the_last_successful_time():
    """Soft end stop and a pulling force: the piston leaves the cylinder until V_B = 0, where the
    model ends (non-finite derivatives)."""
    plant = Plant().start({"k_stop": 1e-3, "d_stop": 0.0})
    plant.set(U=1.0, F_d=-20000.0)
    statuses = []
    while DISCARD not in statuses and len(statuses) < 100:
        statuses.append(plant.step(0.01))
    assert statuses[-1] == DISCARD
    failed_at = len(statuses) - 1
    last = plant.fmu.getRealStatus(fmi2LastSuccessfulTime)
    assert failed_at * 0.01 <= last < (failed_at + 1) * 0.01
    y = plant.get("y")[0]
    p = default_parameters()
    assert y > p["H"] + 0.9 * p["V_pipeB"] / (p["A_A"] / p["phi"])  # close to V_B = 0
    assert "fmi2LastSuccessfulTime" in plant.texts("logStatusDiscard")[0]
    # after a discard: terminate is allowed, a further step is not
    saved = plant.fmu.getFMUstate()
    plant.fmu.terminate()
    plant.fmu.setFMUstate(saved)
    assert plant.step(0.01) == ERROR
    plant.fmu.freeFMUstate(saved)
    plant.free()


def test_impossible_tolerance_discards_with_step_size_underflow():
    plant = Plant().start({"rtol": 1e-300, "atol": 1e-300})
    plant.set(U=0.5)
    assert plant.step(1e-3) == DISCARD
    assert "step size underflow" in plant.texts("logStatusDiscard")[0]
    assert plant.fmu.getRealStatus(fmi2LastSuccessfulTime) < 1e-3
    plant.free()
