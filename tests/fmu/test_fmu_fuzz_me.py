"""Deterministic call-sequence fuzz of the plant FMU's model exchange state machine (FMI 2.0
section 3.2.3): seeded random sequences of model exchange calls, each checked against a model of
the states (instantiated, initializationMode, eventMode, continuousTimeMode, terminated, error)
and of which calls the standard allows in each; after every sequence the instance is freed and
every block it allocated through the callbacks must be back. ci/fuzz.sh runs it against the
AddressSanitizer + UndefinedBehaviorSanitizer build too (HYDROCYL_FUZZ_FMU).

Environment: HYDROCYL_FUZZ_FMU (the FMU, default the build's), HYDROCYL_FUZZ_ME_SEQUENCES
(default 200), HYDROCYL_FUZZ_STEPS (calls per sequence, default 40).
"""
from __future__ import annotations

import ctypes
import math
import os
import random
from collections import Counter
from ctypes import byref, c_double, c_int, c_size_t, c_void_p

from fmi2_state_machine import DISCARD, ERROR, MODEL_EXCHANGE, OK, STATUS_NAMES, WARNING
from fuzz_common import PLANT_FUZZ
from support import Environment


SEQUENCES = int(os.environ.get("HYDROCYL_FUZZ_ME_SEQUENCES", "200"))
STEPS = int(os.environ.get("HYDROCYL_FUZZ_STEPS", "40"))
SEED = 20260514
VR = PLANT_FUZZ.vr

INSTANTIATED, INITIALIZATION, EVENT, CONTINUOUS, TERMINATED, ERROR_STATE = (
    "instantiated", "initializationMode", "eventMode", "continuousTimeMode", "terminated", "error")
ALL = frozenset({INSTANTIATED, INITIALIZATION, EVENT, CONTINUOUS, TERMINATED, ERROR_STATE})
N_STATES, N_INDICATORS = 5, 3

# where the standard's table (FMI 2.0 section 3.2.3) allows each call, and the state it leads to
ALLOWED_IN = {
    "fmi2SetupExperiment": {INSTANTIATED},
    "fmi2EnterInitializationMode": {INSTANTIATED},
    "fmi2ExitInitializationMode": {INITIALIZATION},
    "fmi2EnterEventMode": {EVENT, CONTINUOUS},
    "fmi2NewDiscreteStates": {EVENT},
    "fmi2EnterContinuousTimeMode": {EVENT},
    "fmi2CompletedIntegratorStep": {CONTINUOUS},
    "fmi2SetTime": {EVENT, CONTINUOUS},
    "fmi2SetContinuousStates": {CONTINUOUS},
    "fmi2GetDerivatives": {EVENT, CONTINUOUS, TERMINATED, ERROR_STATE},
    "fmi2GetEventIndicators": {INITIALIZATION, EVENT, CONTINUOUS, TERMINATED, ERROR_STATE},
    "fmi2GetContinuousStates": {INITIALIZATION, EVENT, CONTINUOUS, TERMINATED, ERROR_STATE},
    "fmi2GetNominalsOfContinuousStates": {INSTANTIATED, EVENT, CONTINUOUS, TERMINATED,
                                          ERROR_STATE},
    "fmi2Terminate": {EVENT, CONTINUOUS},
    "fmi2Reset": ALL,
    "fmi2GetReal": {INITIALIZATION, EVENT, CONTINUOUS, TERMINATED, ERROR_STATE},
    "fmi2SetReal": {INSTANTIATED, INITIALIZATION, EVENT, CONTINUOUS},
    "fmi2DoStep": set(),   # co-simulation only
    "fmi2GetFMUstate": ALL,
    "fmi2SetFMUstate": ALL,
}
NEXT_STATE = {
    "fmi2EnterInitializationMode": INITIALIZATION, "fmi2ExitInitializationMode": EVENT,
    "fmi2EnterEventMode": EVENT, "fmi2EnterContinuousTimeMode": CONTINUOUS,
    "fmi2Terminate": TERMINATED, "fmi2Reset": INSTANTIATED,
}
P = c_void_p
ME_SIGNATURES = {
    "fmi2EnterEventMode": [P], "fmi2NewDiscreteStates": [P, P],
    "fmi2EnterContinuousTimeMode": [P], "fmi2CompletedIntegratorStep": [P, c_int, P, P],
    "fmi2SetTime": [P, c_double], "fmi2SetContinuousStates": [P, P, c_size_t],
    "fmi2GetDerivatives": [P, P, c_size_t], "fmi2GetEventIndicators": [P, P, c_size_t],
    "fmi2GetContinuousStates": [P, P, c_size_t],
    "fmi2GetNominalsOfContinuousStates": [P, P, c_size_t],
}


# each kind of call and the function it makes
CHOICES = {
    "setup": "fmi2SetupExperiment", "enter_init": "fmi2EnterInitializationMode",
    "exit_init": "fmi2ExitInitializationMode", "event": "fmi2EnterEventMode",
    "new_discrete": "fmi2NewDiscreteStates", "continuous": "fmi2EnterContinuousTimeMode",
    "completed": "fmi2CompletedIntegratorStep", "time": "fmi2SetTime",
    "states": "fmi2SetContinuousStates", "derivatives": "fmi2GetDerivatives",
    "indicators": "fmi2GetEventIndicators", "get_states": "fmi2GetContinuousStates",
    "nominals": "fmi2GetNominalsOfContinuousStates", "terminate": "fmi2Terminate",
    "reset": "fmi2Reset", "get_real": "fmi2GetReal", "set_real": "fmi2SetReal",
    "do_step": "fmi2DoStep", "get_state": "fmi2GetFMUstate", "set_state": "fmi2SetFMUstate",
    "wrong_count": "fmi2GetContinuousStates",
}


# what a normal run calls next in each state
NORMAL_RUN = {
    INSTANTIATED: ("setup", "enter_init"), INITIALIZATION: ("exit_init", "get_states"),
    EVENT: ("new_discrete", "continuous"),
    CONTINUOUS: ("states", "derivatives", "completed", "time", "set_real", "indicators"),
    TERMINATED: ("reset",), ERROR_STATE: ("reset", "set_state"),
}


class EventInfo(ctypes.Structure):
    _fields_ = [("newDiscreteStatesNeeded", c_int), ("terminateSimulation", c_int),
                ("nominalsOfContinuousStatesChanged", c_int),
                ("valuesOfContinuousStatesChanged", c_int), ("nextEventTimeDefined", c_int),
                ("nextEventTime", c_double)]


def _declare(lib) -> None:
    for name, argtypes in ME_SIGNATURES.items():
        function = getattr(lib, name)
        function.restype, function.argtypes = c_int, argtypes


class Sequence:
    """One instance driven by one seeded random sequence, with the model's state beside it."""

    def __init__(self, lib, guid: bytes, rng: random.Random, outcomes: Counter):
        self.lib, self.rng, self.outcomes = lib, rng, outcomes
        self.environment = Environment()
        self.c = lib.fmi2Instantiate(b"me", MODEL_EXCHANGE, guid, b"", ctypes.addressof(
            self.environment.callbacks), 0, int(rng.random() < 0.5))
        assert self.c, "fmi2Instantiate(fmi2ModelExchange) refused"
        self.state = INSTANTIATED
        # FMU state handle -> the mode it holds, in the order the states were made: a state is
        # chosen by that order, never by its address (which differs from run to run)
        self.stored: dict[int, str] = {}

    def expect(self, function: str, status: int, ok_statuses=frozenset({OK})) -> None:
        allowed = self.state in ALLOWED_IN[function]
        self.outcomes[f"{function} {STATUS_NAMES[status]}"] += 1
        if allowed and status in ok_statuses:
            self.state = NEXT_STATE.get(function, self.state)
        else:
            assert status == ERROR, (f"{function} in {self.state} returned "
                                     f"{STATUS_NAMES[status]}, allowed: {allowed}")
            self.state = ERROR_STATE

    def array(self, n: int, values=None):
        return (c_double * n)(*(values or [0.0] * n))

    def call(self) -> None:
        """One random call: half the time one of a normal run's in the current state, else
        mostly one the state allows (one in twelve any call)."""
        lib, rng = self.lib, self.rng
        draw = rng.random()
        if draw < 0.5:
            choice = rng.choice(NORMAL_RUN[self.state])
        else:
            allowed = [choice for choice, function in CHOICES.items()
                       if self.state in ALLOWED_IN[function]]
            choice = rng.choice(allowed if draw > 0.5 + 1 / 12 else list(CHOICES))
        if choice == "setup":
            self.expect("fmi2SetupExperiment", lib.fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 0, 0.0))
        elif choice == "enter_init":
            self.expect("fmi2EnterInitializationMode", lib.fmi2EnterInitializationMode(self.c))
        elif choice == "exit_init":
            self.expect("fmi2ExitInitializationMode", lib.fmi2ExitInitializationMode(self.c))
        elif choice == "event":
            self.expect("fmi2EnterEventMode", lib.fmi2EnterEventMode(self.c))
        elif choice == "new_discrete":
            info = EventInfo(1, 1, 1, 1, 1, 1.0)
            self.expect("fmi2NewDiscreteStates", lib.fmi2NewDiscreteStates(self.c, byref(info)))
            if self.state != ERROR_STATE:
                assert (info.newDiscreteStatesNeeded, info.nextEventTimeDefined) == (0, 0)
        elif choice == "continuous":
            self.expect("fmi2EnterContinuousTimeMode", lib.fmi2EnterContinuousTimeMode(self.c))
        elif choice == "completed":
            enter, stop = c_int(7), c_int(7)
            status = lib.fmi2CompletedIntegratorStep(self.c, 1, byref(enter), byref(stop))
            self.expect("fmi2CompletedIntegratorStep", status, {OK, WARNING})
            if self.state != ERROR_STATE:
                assert (enter.value, stop.value) == (0, 0)
        elif choice == "time":
            time = rng.choice((rng.uniform(0.0, 2.0), math.nan))
            status = lib.fmi2SetTime(self.c, time)
            if math.isnan(time) and self.state in ALLOWED_IN["fmi2SetTime"]:
                assert status == ERROR
                self.state = ERROR_STATE
            else:
                self.expect("fmi2SetTime", status)
        elif choice == "states":
            # (y beyond -0.1 m or 0.7 m leaves a chamber volume not positive: out of range)
            x = [rng.uniform(-0.3, 0.8), rng.uniform(-1, 1), rng.uniform(-1e6, 2.5e7),
                 rng.uniform(-1e6, 2.5e7), rng.uniform(-1e-3, 1e-3)]
            if rng.random() < 0.1:
                x[rng.randrange(N_STATES)] = math.inf
            status = lib.fmi2SetContinuousStates(self.c, self.array(N_STATES, x), N_STATES)
            if not all(map(math.isfinite, x)) and self.state == CONTINUOUS:
                assert status == ERROR
                self.state = ERROR_STATE
            else:
                self.expect("fmi2SetContinuousStates", status)
        elif choice == "derivatives":
            dx = self.array(N_STATES)
            status = lib.fmi2GetDerivatives(self.c, dx, N_STATES)
            # (discard: the state is outside the model's range, a chamber volume not positive)
            self.expect("fmi2GetDerivatives", status, {OK, DISCARD})
        elif choice == "indicators":
            self.expect("fmi2GetEventIndicators", lib.fmi2GetEventIndicators(
                self.c, self.array(N_INDICATORS), N_INDICATORS))
        elif choice == "get_states":
            self.expect("fmi2GetContinuousStates", lib.fmi2GetContinuousStates(
                self.c, self.array(N_STATES), N_STATES))
        elif choice == "nominals":
            nominals = self.array(N_STATES)
            status = lib.fmi2GetNominalsOfContinuousStates(self.c, nominals, N_STATES)
            self.expect("fmi2GetNominalsOfContinuousStates", status)
            if self.state != ERROR_STATE:
                assert all(v > 0 for v in nominals)
        elif choice == "wrong_count":
            status = lib.fmi2GetContinuousStates(self.c, self.array(6), rng.choice((4, 6)))
            if self.state in ALLOWED_IN["fmi2GetContinuousStates"]:
                assert status == ERROR, "a wrong number of states was accepted"
            self.state = ERROR_STATE if status == ERROR else self.state
            self.outcomes[f"wrong count {STATUS_NAMES[status]}"] += 1
        elif choice == "terminate":
            self.expect("fmi2Terminate", lib.fmi2Terminate(self.c))
        elif choice == "reset":
            self.expect("fmi2Reset", lib.fmi2Reset(self.c))
        elif choice == "get_real":
            vrs = (ctypes.c_uint * 3)(VR["y"], VR["jerk"], VR["der(y)"])
            self.expect("fmi2GetReal", lib.fmi2GetReal(self.c, vrs, 3, self.array(3)))
        elif choice == "set_real":
            vrs = (ctypes.c_uint * 2)(VR["U"], VR["F_d"])
            values = self.array(2, [rng.uniform(-1.5, 1.5), rng.uniform(-3e4, 3e4)])
            self.expect("fmi2SetReal", lib.fmi2SetReal(self.c, vrs, 2, values))
        elif choice == "do_step":
            self.expect("fmi2DoStep", lib.fmi2DoStep(self.c, 0.0, 1e-3, 1))
        elif choice == "get_state":
            handle = c_void_p()
            status = lib.fmi2GetFMUstate(self.c, byref(handle))
            mode = self.state
            self.expect("fmi2GetFMUstate", status)
            if status == OK:
                self.stored[handle.value] = mode
        elif choice == "set_state" and self.stored:
            handle = rng.choice(list(self.stored))
            status = lib.fmi2SetFMUstate(self.c, c_void_p(handle))
            self.expect("fmi2SetFMUstate", status)
            self.state = self.stored[handle]

    def free(self) -> None:
        self.lib.fmi2FreeInstance(self.c)   # frees the FMU states left too
        assert not self.environment.live, f"{len(self.environment.live)} blocks leaked"
        assert not self.environment.bad_frees, "freed memory it never allocated"


def test_model_exchange_call_sequences_keep_the_state_machine(library):
    lib, guid, _ = library
    _declare(lib)
    outcomes: Counter[str] = Counter()
    states_seen: Counter[str] = Counter()
    for sequence_number in range(SEQUENCES):
        rng = random.Random(SEED + sequence_number)
        sequence = Sequence(lib, guid.encode(), rng, outcomes)
        for _ in range(STEPS):
            states_seen[sequence.state] += 1
            sequence.call()
        sequence.free()
    print(f"\nFMU model exchange fuzz: {SEQUENCES} sequences of {STEPS} calls, states "
          f"{dict(states_seen)}, outcomes {dict(sorted(outcomes.items()))}")
    # the sequences reached every state and got past the checks where it matters
    assert set(states_seen) == ALL
    for outcome in ("fmi2ExitInitializationMode OK", "fmi2EnterContinuousTimeMode OK",
                    "fmi2GetDerivatives OK", "fmi2GetDerivatives Discard",
                    "fmi2CompletedIntegratorStep OK", "fmi2CompletedIntegratorStep Warning",
                    "fmi2SetFMUstate OK", "fmi2Terminate OK", "fmi2DoStep Error"):
        assert outcomes[outcome] > 0, f"no {outcome} in {SEQUENCES} sequences"
