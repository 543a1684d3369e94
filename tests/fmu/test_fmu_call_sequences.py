"""Fixed FMI call sequences through the fuzz's checked calls (tests/fmu/fmi2_state_machine.py): each reaches
one outcome the random sequences must not be relied on to find (a cavitation warning, a discarded
step, a restore after an error, ...). Every call is checked against the model of the state
machine as in the fuzz, and each test asserts that its outcome was reached."""
from __future__ import annotations

from ctypes import c_int
from ctypes import c_void_p as P

import pytest

from fmi2_state_machine import (ALL_STATES, CATEGORIES, ERROR_STATE, INSTANTIATED, STEP_COMPLETE,
                                STEP_FAILED, TERMINATED, WARNING)
from support import SIGNATURES

CAVITATING_FORCE = -2e4   # N: pulls the piston so hard that a chamber's pressure falls below 0
UNSOLVABLE_FORCE = 1e12   # N: the solver gives up within the first step


@pytest.fixture
def calls(machine):
    """One sequence: the first instance made (logging on), torn down (leaks checked) after."""
    sequence = machine()
    sequence.first_instance(logging_on=True)
    yield sequence
    sequence.teardown()


def mode(sequence) -> str:
    return sequence.instances[0].snapshot.mode


def test_a_normal_start_exits_initialization_ok(calls):
    assert mode(calls) == INSTANTIATED
    calls.start_normally(0, {"F_C": 1.1})
    assert calls.outcomes["fmi2EnterInitializationMode OK"] == 1
    assert calls.outcomes["fmi2ExitInitializationMode OK"] == 1
    assert mode(calls) == STEP_COMPLETE


def test_a_chamber_pressure_below_zero_warns_once(calls):
    calls.start_normally(0, {})
    calls.run_steps(0, 20, (1.0, CAVITATING_FORCE), "continue")
    assert calls.outcomes["fmi2DoStep Warning"] == 1
    assert calls.outcomes["fmi2DoStep OK"] == 19
    warnings = [m for m in calls.instances[0].environment.messages if m.status == WARNING]
    assert len(warnings) == 1 and "cavitation" in warnings[0].text
    assert mode(calls) == STEP_COMPLETE


def test_a_step_the_solver_cannot_finish_is_discarded_and_the_run_can_end(calls):
    calls.start_normally(0, {})
    calls.run_steps(0, 5, (0.0, UNSOLVABLE_FORCE), "terminate")
    assert calls.outcomes["fmi2DoStep Discard"] == 1
    assert calls.outcomes["fmi2GetRealStatus OK"] == 1   # (the last successful time)
    assert calls.outcomes["fmi2Terminate OK"] == 1
    assert mode(calls) == TERMINATED


@pytest.mark.parametrize("failure", ["error", "discard"])
def test_a_state_stored_before_a_failure_restores_the_run(calls, failure):
    calls.start_normally(0, {})
    calls.run_steps(0, 3, (0.5, 0.0), "continue")
    calls.get_state(0, "new", 0)
    if failure == "error":
        calls.do_step(0, "behind", 1e-3, True)   # a communication point that is not the FMU's
        assert mode(calls) == ERROR_STATE
    else:
        calls.run_steps(0, 1, (0.5, UNSOLVABLE_FORCE), "continue")
        assert mode(calls) == STEP_FAILED
    calls.set_state(0, "latest", 0)
    assert calls.outcomes["fmi2SetFMUstate OK"] == 1
    assert mode(calls) == STEP_COMPLETE
    calls.run_steps(0, 3, (0.5, 0.0), "continue")
    assert calls.outcomes["fmi2DoStep OK"] == 6
    calls.free_state(0, "latest", 0)
    assert calls.outcomes["fmi2FreeFMUstate OK"] == 1


def test_a_serialized_state_deserializes_and_restores(calls):
    calls.start_normally(0, {"m": 0.9})
    calls.run_steps(0, 4, (-0.3, 500.0), "continue")
    calls.state_round_trip(0, "exact", "none", 0, 5, True)
    for outcome in ("fmi2GetFMUstate OK", "fmi2SerializedFMUstateSize OK",
                    "fmi2SerializeFMUstate OK", "fmi2DeSerializeFMUstate OK",
                    "fmi2SetFMUstate OK", "fmi2FreeFMUstate OK"):
        assert calls.outcomes[outcome] == 1, outcome
    calls.deserialize(0, 0, "flip", 12345, "new")   # a damaged copy of the same bytes
    assert calls.outcomes["fmi2DeSerializeFMUstate Error"] == 1


def test_unknown_log_categories_warn_and_the_known_ones_apply(calls):
    calls.set_debug_logging(0, True, ["logStatusError", "logFoo"], False)
    assert calls.outcomes["fmi2SetDebugLogging Warning"] == 1
    assert calls.instances[0].categories == {"logStatusError"}
    calls.set_debug_logging(0, True, [], False)   # all categories again
    assert calls.outcomes["fmi2SetDebugLogging OK"] == 1
    assert calls.instances[0].categories == set(CATEGORIES)


def test_these_sequences_reach_every_state_of_the_machine(calls):
    calls.enter_initialization(0)
    calls.exit_initialization(0)
    calls.run_steps(0, 1, (0.0, UNSOLVABLE_FORCE), "terminate")
    calls.reset(0)
    calls.terminate(0)   # not allowed in instantiated: error
    assert mode(calls) == ERROR_STATE
    calls.reset(0)
    assert set(calls.stats.states_seen) == ALL_STATES
    assert mode(calls) == INSTANTIATED


def test_every_function_given_no_instance_returns_error(calls):
    """Each fmi2 function taking a component, called with NULL (and NULL or zero arguments)."""
    with_component = [name for name, (restype, argtypes) in SIGNATURES.items()
                      if restype is c_int and argtypes[:1] == [P]]
    for name in with_component:
        calls.null_component(name, *[None if t is P else 0 for t in SIGNATURES[name][1][1:]])
    assert {name: calls.outcomes[f"{name} Error"] for name in with_component} == \
        dict.fromkeys(with_component, 1)
