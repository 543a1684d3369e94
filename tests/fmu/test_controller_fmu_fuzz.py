"""A reduced property-based test of the controller FMU's C API (AdaptiveController, FMI 2.0
co-simulation): random sequences of its calls, good and bad arguments, each checked against the
FMI 2.0 state machine's table of fmi2_state_machine.py (a call not allowed in the current state
returns fmi2Error; every call returns a status the standard allows for it, never fmi2Fatal), with
every instance freed at the end and all the memory it got through the callbacks given back.

Reduced against the plant's fuzz (test_fmu_fuzz.py): one instance with good instantiation
arguments, no logging categories, no serialization; the values set are random (NaN, infinite,
huge, codes outside their bounds) and the step sizes too, but which of them the FMU refuses is
not predicted: whatever returned fmi2Error puts the model of the state machine in its error
state, as the plant's fuzz does, and the table is checked from there.
HYDROCYL_FUZZ_CONTROLLER_FMU selects the FMU (ci/fuzz.sh: the ASan+UBSan build),
HYDROCYL_FUZZ_CONTROLLER_SEQUENCES the budget (default 100 sequences of up to
HYDROCYL_FUZZ_STEPS calls); the sequences are the same in every run (derandomized).
"""
from __future__ import annotations

import ctypes
import math
import os
import shutil
import tempfile
from collections import Counter
from ctypes import c_double, c_int, c_uint, c_void_p
from pathlib import Path

import fmpy
import pytest
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, rule, run_state_machine_as_test

from fmi2_state_machine import (ALLOWED_IN, ERROR_STATE, INITIALIZATION, INSTANTIATED,
                                STEP_COMPLETE, STEP_FAILED, TERMINATED, standard_statuses)
from fuzz_common import DISCARD, ERROR, FUZZ_SETTINGS, OK, WARNING
from hydrocyl.fmu.header import value_references
from hydrocyl.fmu.model import CONTROLLER_MODEL
from hydrocyl.paths import CONTROLLER_IDENTIFIER
from support import Environment, controller_fmu_path, load_library

CO_SIMULATION = 1
SEQUENCES = int(os.environ.get("HYDROCYL_FUZZ_CONTROLLER_SEQUENCES", "100"))
VARIABLES = {v.name: v for v in CONTROLLER_MODEL.table.variables}
VR = value_references(CONTROLLER_MODEL.table)
REALS = sorted(VR[name] for name, v in VARIABLES.items() if not v.discrete)
SETTABLE_REALS = sorted(VR[name] for name, v in VARIABLES.items()
                        if not v.discrete and v.causality != "output")
INTEGERS = sorted(VR[name] for name, v in VARIABLES.items() if v.discrete)
UNKNOWN_VRS = (max(VR.values()) + 1, 999, 2**32 - 1)
DELTA = VARIABLES["delta"].start

reals = st.one_of(st.floats(-1e3, 1e3), st.sampled_from((0.0, -0.0, math.nan, math.inf,
                                                        -math.inf, 1e308, 1e-320)))
integers = st.sampled_from((-1, 0, 1, 2, 3, 5, 1000, 2**31 - 1, -2**31))
step_sizes = st.sampled_from((DELTA,) * 6 + (0.0, -DELTA, 2 * DELTA, 0.5 * DELTA, math.nan,
                                             math.inf))


@pytest.fixture(scope="module")
def library():
    fmu = Path(os.environ.get("HYDROCYL_FUZZ_CONTROLLER_FMU") or controller_fmu_path())
    directory = tempfile.mkdtemp(prefix="hydrocyl-controller-fuzz-")
    try:
        fmpy.extract(str(fmu), unzipdir=directory)
        guid = fmpy.read_model_description(directory).guid.encode()
        yield load_library(f"{directory}/binaries/linux64/{CONTROLLER_IDENTIFIER}.so"), guid
    finally:
        shutil.rmtree(directory, ignore_errors=True)


class ControllerCalls(RuleBasedStateMachine):
    lib: ctypes.CDLL
    guid: bytes
    reached: Counter   # calls per state they were made in, over all sequences (reported)

    def __init__(self):
        super().__init__()
        self.handle, self.environment = None, None
        self.state = INSTANTIATED
        self.time = 0.0
        self.states: list[tuple[int, str]] = []  # live FMU states: address, state saved

    def check(self, function: str, status: int) -> bool:
        """Check ``status`` (an fmi2Error moves the instance to the error state, an
        fmi2Discard of doStep to stepFailed); True when the call succeeded."""
        assert status in standard_statuses(function), (function, status)
        self.reached[self.state] += 1
        if self.state not in ALLOWED_IN[function]:
            assert status == ERROR, (function, self.state, status)
        if status == ERROR:
            self.state = ERROR_STATE
        elif status == DISCARD:
            self.state = STEP_FAILED
        return status <= WARNING

    @initialize()
    def instantiate(self):
        self.environment = Environment()
        self.handle = self.lib.fmi2Instantiate(b"controller", CO_SIMULATION, self.guid,
                                               b"file:///nowhere",
                                               ctypes.addressof(self.environment.callbacks), 0, 0)
        assert self.handle is not None

    @rule(start=st.sampled_from((0.0, 0.0, 1.5, -1.0)))
    def setup_experiment(self, start):
        if self.check("fmi2SetupExperiment",
                      self.lib.fmi2SetupExperiment(self.handle, 0, 0.0, start, 0, 0.0)):
            self.time = start

    @rule()
    def enter_initialization(self):
        if self.check("fmi2EnterInitializationMode", self.lib.fmi2EnterInitializationMode(self.handle)):
            self.state = INITIALIZATION

    @rule()
    def exit_initialization(self):
        if self.check("fmi2ExitInitializationMode", self.lib.fmi2ExitInitializationMode(self.handle)):
            self.state = STEP_COMPLETE

    @rule(vr=st.one_of(st.sampled_from(SETTABLE_REALS), st.sampled_from(SETTABLE_REALS),
                       st.sampled_from(REALS), st.sampled_from(UNKNOWN_VRS)), value=reals)
    def set_real(self, vr, value):
        done = self.check("fmi2SetReal", self.lib.fmi2SetReal(
            self.handle, (c_uint * 1)(vr), 1, (c_double * 1)(value)))
        assert not (done and vr in UNKNOWN_VRS), vr   # an unknown value reference is refused

    @rule(vr=st.one_of(st.sampled_from(INTEGERS), st.sampled_from(UNKNOWN_VRS)), value=integers)
    def set_integer(self, vr, value):
        done = self.check("fmi2SetInteger", self.lib.fmi2SetInteger(
            self.handle, (c_uint * 1)(vr), 1, (c_int * 1)(value)))
        assert not (done and vr in UNKNOWN_VRS), vr

    @rule(vrs=st.lists(st.sampled_from(sorted(VR.values())), min_size=1, max_size=8))
    def get_values(self, vrs):
        reals_asked = [vr for vr in vrs if vr in REALS] or [REALS[0]]
        self.check("fmi2GetReal", self.lib.fmi2GetReal(
            self.handle, (c_uint * len(reals_asked))(*reals_asked), len(reals_asked),
            (c_double * len(reals_asked))()))
        self.check("fmi2GetInteger", self.lib.fmi2GetInteger(
            self.handle, (c_uint * len(INTEGERS))(*INTEGERS), len(INTEGERS),
            (c_int * len(INTEGERS))()))

    @rule(h=step_sizes, steps=st.integers(1, 30), inputs=st.lists(reals, min_size=3, max_size=3))
    def do_steps(self, h, steps, inputs):
        for _ in range(steps):
            for name, value in zip(("y", "a", "y_nom"), inputs):
                self.check("fmi2SetReal", self.lib.fmi2SetReal(
                    self.handle, (c_uint * 1)(VR[name]), 1, (c_double * 1)(value)))
            if not self.check("fmi2DoStep", self.lib.fmi2DoStep(self.handle, self.time, h, 1)):
                return
            self.time += h

    @rule()
    def terminate(self):
        if self.check("fmi2Terminate", self.lib.fmi2Terminate(self.handle)):
            self.state = TERMINATED

    @rule()
    def start(self):
        """what an importer does first: set up, enter and exit initialization (the first of the
        sequence, or after a reset, with the defaults: then it reaches stepComplete)"""
        self.setup_experiment(0.0)
        self.enter_initialization()
        self.exit_initialization()

    @rule()
    def start_after_reset(self):
        self.reset()
        self.start()

    @rule()
    def reset(self):
        assert self.lib.fmi2Reset(self.handle) == OK
        self.state, self.time = INSTANTIATED, 0.0

    @rule(restore=st.booleans())
    def fmu_state(self, restore):
        """get a state, maybe set the oldest back (which restores the state of the state
        machine it was got in), free the oldest of more than two"""
        state, mode = c_void_p(), self.state
        if self.check("fmi2GetFMUstate", self.lib.fmi2GetFMUstate(self.handle, ctypes.byref(state))):
            self.states.append((state.value, mode))
        if restore and self.states:
            saved, mode = self.states[0]
            if self.check("fmi2SetFMUstate", self.lib.fmi2SetFMUstate(self.handle, c_void_p(saved))):
                self.state = mode
        if len(self.states) > 2:
            doomed = c_void_p(self.states.pop(0)[0])
            self.check("fmi2FreeFMUstate",
                       self.lib.fmi2FreeFMUstate(self.handle, ctypes.byref(doomed)))

    def teardown(self):
        if self.handle is None:
            return
        self.lib.fmi2FreeInstance(self.handle)
        assert not self.environment.live, f"{len(self.environment.live)} blocks not freed"
        assert not self.environment.bad_frees
        self.environment.release()


def test_random_controller_call_sequences_keep_the_state_machine(library, without_local_constants):
    """What the sequences reached is printed, not asserted."""
    ControllerCalls.lib, ControllerCalls.guid = library
    ControllerCalls.reached = Counter()
    run_state_machine_as_test(ControllerCalls, settings=settings(FUZZ_SETTINGS,
                                                                 max_examples=SEQUENCES))
    print(f"\ncontroller FMU fuzz: {SEQUENCES} sequences, checked calls per state "
          f"{dict(sorted(ControllerCalls.reached.items()))}")
