"""A model of the FMI 3.0 state machine (FMI 3.0 section 2.3: the common states, model exchange's
Event and Continuous-Time Mode, co-simulation's Step Mode) and checked ctypes calls of the FMI 3.0
C API of an FMU of the generic FMI layer (any of fuzz_common.FUZZ_MODELS; the controller and
the scenario signals offer co-simulation only), for the random call sequences of
tests/fmu/test_fmu3_fuzz.py.

The FMU's model description decides which states exist (checked by the fixture): no structural
parameters, so no Configuration Mode; co-simulation with hasEventMode = false, so no Event Mode in
co-simulation and exitInitializationMode goes to Step Mode; doStep is synchronous. A
co-simulation instance may have the intermediate update (fmi3_library.IntermediateImporter: a
callback that sets the inputs, or makes a call the FMU must refuse there, which fails the step
with fmi3Error); half the co-simulation runs' first instances have it (the summary's outcomes
count the steps through it by kind; the refused calls are reached for certain by the fixed
tests of tests/fmu/test_fmu3_intermediate_update.py). Every checked call must return a status the standard allows in the model's
state for those arguments (not allowed there, or bad arguments: fmi3Error, which puts the instance
into the error state; never fmi3Fatal), and nothing may crash. Log messages must come only through
enabled categories with the category's status. FMI 3.0 has no memory callbacks: the FMU
allocates with its own malloc, so the fuzz cannot account for every block as the FMI 2.0 one
does. ci/fuzz.sh runs it under AddressSanitizer (bad frees, use after free, overflows); the leak
check of FMI 3.0 is ci/memcheck.sh's valgrind over tests/c/fmu3_loop.c (FMU states left for
fmi3FreeInstance included).

The calls of model exchange and of FMU states are in fmi3_calls.py and fmi3_fmu_states.py.
"""
from __future__ import annotations

import ctypes
import math
import os
from ctypes import c_char_p, c_double, c_uint32
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import read_model_description
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize

from fmi3_library import (INTERMEDIATE_UPDATE, LOG, NOT_OFFERED, OTHER_TYPES, SIGNATURES,
                          IntermediateImporter, fmu3_path, load_fmi3_library)
from fuzz_common import (CATEGORIES, DISCARD, ERROR, OK, SLOTS, STATUS_NAMES, WARNING, FuzzModel,
                         Snapshot, Statistics, arguments, category_lists, check_log, slot)
from hydrocyl.paths import BUILD_DIR
from support import controller_fmu_path, scenario_signals_fmu_path

SUMMARY = Path(os.environ.get("HYDROCYL_FUZZ3_SUMMARY", BUILD_DIR / "fmu3-fuzz-summary.json"))

# ---- states of the FMI 3.0 state machine this FMU has ----------------------------------------
INSTANTIATED, INITIALIZATION, EVENT, CONTINUOUS_TIME, STEP, TERMINATED, ERROR_STATE = (
    "Instantiated", "Initialization Mode", "Event Mode", "Continuous-Time Mode", "Step Mode",
    "Terminated", "error")
ALL_STATES = frozenset({INSTANTIATED, INITIALIZATION, EVENT, CONTINUOUS_TIME, STEP, TERMINATED,
                        ERROR_STATE})
ME_STATES = ALL_STATES - {STEP}
CS_STATES = ALL_STATES - {EVENT, CONTINUOUS_TIME}
# the getters also in the error state, "for diagnostic purposes" (section 2.2.4, fmi3Error)
GET_STATES = frozenset({INITIALIZATION, EVENT, CONTINUOUS_TIME, STEP, TERMINATED, ERROR_STATE})
SET_STATES = frozenset({INSTANTIATED, INITIALIZATION, EVENT, CONTINUOUS_TIME, STEP})
ME_GET_STATES = frozenset({INITIALIZATION, EVENT, CONTINUOUS_TIME, TERMINATED, ERROR_STATE})
FMU_STATE_FUNCTIONS = ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState",
                       "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState",
                       "fmi3DeserializeFMUState")
# where the standard's tables (section 2.3 and the interfaces' state machines, read as the
# Reference FMUs read them) allow each call, for an instance of the interface that has it
ALLOWED_IN = {
    "fmi3SetDebugLogging": ALL_STATES,
    "fmi3EnterInitializationMode": {INSTANTIATED},
    "fmi3ExitInitializationMode": {INITIALIZATION},
    "fmi3Terminate": {EVENT, CONTINUOUS_TIME, STEP},
    "fmi3Reset": ALL_STATES,
    **{f"fmi3Get{t}": GET_STATES for t in ("Float64", "Binary", "Clock") + OTHER_TYPES},
    **{f"fmi3Set{t}": SET_STATES for t in ("Float64", "Binary", "Clock") + OTHER_TYPES},
    **{name: ALL_STATES for name in FMU_STATE_FUNCTIONS},
    **{name: set() for name in NOT_OFFERED},   # (declared not offered: always fmi3Error)
    "fmi3DoStep": {STEP},
    # model exchange
    "fmi3EnterEventMode": {CONTINUOUS_TIME},
    "fmi3EvaluateDiscreteStates": {EVENT},
    "fmi3UpdateDiscreteStates": {EVENT},
    "fmi3EnterContinuousTimeMode": {EVENT},
    "fmi3CompletedIntegratorStep": {CONTINUOUS_TIME},
    "fmi3SetTime": {EVENT, CONTINUOUS_TIME},
    "fmi3SetContinuousStates": {CONTINUOUS_TIME},
    **{name: ME_GET_STATES for name in (
        "fmi3GetContinuousStateDerivatives", "fmi3GetEventIndicators", "fmi3GetContinuousStates",
        "fmi3GetNominalsOfContinuousStates")},
    "fmi3GetNumberOfEventIndicators": ALL_STATES,
    "fmi3GetNumberOfContinuousStates": ALL_STATES,
}
MODEL_EXCHANGE_ONLY = frozenset({
    "fmi3EnterEventMode", "fmi3EvaluateDiscreteStates", "fmi3UpdateDiscreteStates",
    "fmi3EnterContinuousTimeMode", "fmi3CompletedIntegratorStep", "fmi3SetTime",
    "fmi3SetContinuousStates", "fmi3GetContinuousStateDerivatives", "fmi3GetEventIndicators",
    "fmi3GetContinuousStates", "fmi3GetNominalsOfContinuousStates",
    "fmi3GetNumberOfEventIndicators", "fmi3GetNumberOfContinuousStates"})
# fmi3Discard only where the standard defines it: doStep, and the evaluation of the model
# equations (a state outside the model's range: the integrator retries a smaller step)
DISCARDING = {"fmi3DoStep", "fmi3GetContinuousStateDerivatives", "fmi3GetEventIndicators"}

ENVIRONMENT = 0x5EED   # the instanceEnvironment passed: the logger must get it back


def fresh_snapshot(model: FuzzModel) -> Snapshot:
    return Snapshot(INSTANTIATED, 0.0, dict(model.start_values))


@dataclass
class Message:
    status: int
    category: str
    text: str


class Logger:
    """An fmi3LogMessageCallback that keeps the messages (and the environment it is given)."""

    def __init__(self):
        self.messages: list[Message] = []
        self.environments: set[int | None] = set()
        self.callback = LOG(self._log)

    def _log(self, environment, status, category, message):
        self.environments.add(environment)
        self.messages.append(Message(status, (category or b"").decode(),
                                     (message or b"").decode(errors="replace")))


@dataclass
class Instance:
    handle: int
    logger: Logger
    model_exchange: bool
    has_logger: bool
    snapshot: Snapshot
    logging_on: bool = False
    categories: set[str] = field(default_factory=lambda: set(CATEGORIES))
    # the importer's intermediateUpdate callback, when it gave one and required the inputs
    intermediate: IntermediateImporter | None = None
    # live FMU states by address, in the order they were made: a state is chosen by its place
    # in this order, never by its address (the FMU mallocs them: a freed state's address may be
    # a new state's, so no freed one is passed again)
    states: dict[int, Snapshot] = field(default_factory=dict)

    def enabled(self, category: str) -> bool:
        return self.logging_on and category in self.categories

    def states_of_interface(self) -> frozenset[str]:
        return ME_STATES if self.model_exchange else CS_STATES


class Fmi3Calls(RuleBasedStateMachine):
    """One sequence: up to SLOTS instances (model exchange or co-simulation) and the FMU states and
    serialized buffers made from them, driven by random calls, every call checked against the
    model. first_model_exchange: what the first instance of every sequence is instantiated
    for."""

    lib: ctypes.CDLL
    token: bytes
    model: FuzzModel
    stats: Statistics
    first_model_exchange: bool

    def __init__(self):
        super().__init__()
        self.instances: list[Instance | None] = [None] * SLOTS
        self.loggers: list[Logger] = []   # (kept alive until the sequence ends)
        self.blobs = []
        self.foreign: list = []   # buffers that are not FMU states
        self.latest_state: int | None = None
        self.stats.sequences += 1
        self.stats.digest.update(b"sequence;")

    # -- the checked call ----------------------------------------------------------------------

    def call(self, instance: Instance | None, function: str, *args):
        mode = instance.snapshot.mode if instance is not None else None
        before = len(instance.logger.messages) if instance is not None else 0
        result = getattr(self.lib, function)(instance.handle if instance else None, *args)
        if SIGNATURES[function][0] is None:
            self.stats.record(function, mode, None)
            return None
        assert result in (OK, WARNING, DISCARD, ERROR), \
            f"{function} returned {result}: not a status this FMU may return"
        self.stats.statuses[STATUS_NAMES[result]] += 1
        self.stats.record(function, mode, STATUS_NAMES[result])
        if instance is not None:
            check_log(instance.logger.messages[before:], instance.enabled, function, result,
                      printf_format=False)
        return result

    def expect(self, instance: Instance, function: str, status: int, allowed: set[int]) -> None:
        """status must be one the standard allows for the call in the model's state and one the
        FMU promises for these arguments; an error moves the model to the error state."""
        mode = instance.snapshot.mode
        if mode not in ALLOWED_IN[function] or (function in MODEL_EXCHANGE_ONLY
                                                 and not instance.model_exchange):
            allowed = {ERROR}   # refused: not allowed in this state or for this interface
        assert status != DISCARD or function in DISCARDING, \
            f"{function} in state {mode}: Discard is not a status it may return"
        assert status in allowed, (f"{function} in state {mode} returned {STATUS_NAMES[status]}, "
                                   f"expected one of {[STATUS_NAMES[s] for s in allowed]}")
        if status == ERROR:
            instance.snapshot.mode = ERROR_STATE

    def checked(self, instance: Instance, function: str, allowed: set[int], *args) -> int:
        status = self.call(instance, function, *args)
        self.expect(instance, function, status, allowed)
        return status

    def pick(self, slot_index: int) -> Instance | None:
        return self.instances[slot_index]

    def null_instance(self, function: str, *args) -> None:
        """Every function given no instance returns fmi3Error and touches nothing."""
        assert self.call(None, function, *args) == ERROR

    # -- instantiate and free --------------------------------------------------------------------

    # (a co-simulation run's first instance has the intermediate update in half its sequences:
    # reached by construction, not left to the rare random instantiation that has it)
    @initialize(logging_on=st.booleans(),
                intermediate=st.sampled_from((None,) * 5 + ("set",) * 2
                                             + IntermediateImporter.KINDS[1:]))
    def first_instance(self, logging_on, intermediate):
        self.instantiate(0, b"instance", self.first_model_exchange, "good", True, logging_on,
                         False, False, "inputs" if intermediate else "none", intermediate)

    @arguments(slot_index=slot,
               name=st.sampled_from((b"instance",) * 3 + (b"", None, b"%s%n", b"x" * 5000)),
               # (None: scheduled execution)
               model_exchange=st.sampled_from((False, True, False, True, None)),
               token=st.sampled_from(("good",) * 5 + ("wrong", "null", "prefix")),
               has_logger=st.sampled_from((True, True, True, False)), logging_on=st.booleans(),
               event_mode_used=st.sampled_from((False, False, False, True)),
               early_return_allowed=st.booleans(),
               required=st.sampled_from(("none",) * 4 + ("output", "inputs", "inputs")),
               intermediate=st.sampled_from((None, None) + IntermediateImporter.KINDS))
    def instantiate(self, slot_index, name, model_exchange, token, has_logger, logging_on,
                    event_mode_used, early_return_allowed, required, intermediate):
        """required: the requiredIntermediateVariables (none, an output, the model's step
        inputs, the plant's U and F_d; a model without inputs: none);
        intermediate: what the intermediateUpdate callback does (IntermediateImporter.KINDS;
        None: no callback). The FMU serves intermediate inputs only, through a callback."""
        if self.instances[slot_index] is not None:
            return
        logger = Logger()
        self.loggers.append(logger)
        token_text = {"good": self.token, "wrong": b"{00000000-0000-0000-0000-000000000000}",
                      "null": None, "prefix": self.token[:-1]}[token]
        callback = logger.callback if has_logger else LOG()
        model = self.model
        names = {"none": [], "output": [model.outputs[0]],
                 "inputs": list(model.step_inputs)}[required]   # (co-simulation's)
        if model_exchange is None:   # (no ScheduledExecution interface: never an instance)
            function = "fmi3InstantiateScheduledExecution"
            handle = self.lib.fmi3InstantiateScheduledExecution(
                name, token_text, None, False, logging_on, ENVIRONMENT, callback, None, None, None)
        elif model_exchange:
            function = "fmi3InstantiateModelExchange"
            handle = self.lib.fmi3InstantiateModelExchange(name, token_text, None, False,
                                                           logging_on, ENVIRONMENT, callback)
        else:
            function = "fmi3InstantiateCoSimulation"
            importer = None if intermediate is None else IntermediateImporter(
                self.lib, intermediate, {model.vr[n]: x for n, x in model.intermediate.items()},
                model.vr[model.a_parameter])
            handle = self.lib.fmi3InstantiateCoSimulation(
                name, token_text, None, False, logging_on, event_mode_used, early_return_allowed,
                (c_uint32 * max(1, len(names)))(*[model.vr[n] for n in names]), len(names),
                ENVIRONMENT, callback,
                importer.callback if importer else INTERMEDIATE_UPDATE())   # (NULL)
        self.stats.record(function, None, "NULL" if handle is None else "instance")
        intermediate_valid = not names or (required == "inputs" and intermediate is not None)
        valid = name is not None and token == "good" and model_exchange is not None and (
            (model_exchange and model.model_exchange)
            or (not model_exchange and not event_mode_used and intermediate_valid))
        assert (handle is not None) == valid, \
            f"{function} {name!r} {token} event mode {event_mode_used} {required} {intermediate}"
        assert logger.environments <= {ENVIRONMENT}, "logged with another instanceEnvironment"
        if not valid:   # (no instance to have categories: the error goes to the logger)
            if has_logger:
                assert [(m.status, m.category) for m in logger.messages] == \
                    [(ERROR, "logStatusError")], f"{function} refused: {logger.messages}"
            return
        assert not logger.messages, f"{function} logged although all was well"
        self.instances[slot_index] = Instance(handle, logger, model_exchange, has_logger,
                                              snapshot=fresh_snapshot(self.model),
                                              logging_on=logging_on and has_logger)
        if not model_exchange and names and required == "inputs":
            importer.handle = handle
            self.loggers.append(importer)   # (kept alive, as the loggers)
            self.instances[slot_index].intermediate = importer

    @arguments(slot_index=slot)
    def free_instance(self, slot_index):
        instance = self.pick(slot_index)
        self.call(instance, "fmi3FreeInstance")   # (NULL: a no-op)
        if instance is None:
            return
        self.instances[slot_index] = None
        assert instance.logger.environments <= {ENVIRONMENT}, \
            "logged with another instanceEnvironment"

    def teardown(self):
        for index in range(SLOTS):
            self.free_instance(index)

    # -- initialization, termination, reset ------------------------------------------------------

    @arguments(slot_index=slot, tolerance_defined=st.booleans(),
               tolerance=st.sampled_from((1e-6, 1e-8, 0.0, -1.0, math.nan, math.inf)),
               start=st.sampled_from((0.0, 0.0, 1.5, -2.0, 1e9, math.nan, math.inf)),
               stop_defined=st.booleans(),
               stop=st.sampled_from((10.0, 0.0, -5.0, 1e300, math.nan)))
    def enter_initialization(self, slot_index, tolerance_defined, tolerance, start, stop_defined,
                             stop):
        instance = self.pick(slot_index)
        args = (tolerance_defined, tolerance, start, stop_defined, stop)
        if instance is None:
            return self.null_instance("fmi3EnterInitializationMode", *args)
        valid = (math.isfinite(start) and (not tolerance_defined or (
            tolerance > 0 and math.isfinite(tolerance))) and (not stop_defined or stop >= start))
        if self.checked(instance, "fmi3EnterInitializationMode", {OK} if valid else {ERROR},
                        *args) == OK:
            instance.snapshot.mode, instance.snapshot.time = INITIALIZATION, start

    @arguments(slot_index=slot)
    def exit_initialization(self, slot_index):
        instance = self.pick(slot_index)
        if instance is None:
            return self.null_instance("fmi3ExitInitializationMode")
        valid = self.model.parameters_valid(instance.snapshot.values)
        if self.checked(instance, "fmi3ExitInitializationMode",
                        {OK, WARNING} if valid else {ERROR}) != ERROR:
            instance.snapshot.mode = EVENT if instance.model_exchange else STEP

    def simple_call(self, slot_index: int, function: str, allowed: set[int]) -> int | None:
        instance = self.pick(slot_index)
        if instance is None:
            return self.null_instance(function)
        return self.checked(instance, function, allowed)

    @arguments(slot_index=slot)
    def terminate(self, slot_index):
        if self.simple_call(slot_index, "fmi3Terminate", {OK}) == OK:
            self.pick(slot_index).snapshot.mode = TERMINATED

    @arguments(slot_index=slot)
    def reset(self, slot_index):
        if self.simple_call(slot_index, "fmi3Reset", {OK}) == OK:
            self.pick(slot_index).snapshot = fresh_snapshot(self.model)

    @arguments(slot_index=slot, logging_on=st.booleans(), categories=category_lists,
               null_array=st.booleans())
    def set_debug_logging(self, slot_index, logging_on, categories, null_array):
        instance = self.pick(slot_index)
        null_array = null_array and bool(categories)
        array = None if null_array else (c_char_p * max(1, len(categories)))(
            *[None if c is None else c.encode() for c in categories])
        args = (logging_on, len(categories), array)
        if instance is None:
            return self.null_instance("fmi3SetDebugLogging", *args)
        if not null_array:   # (the new settings apply before the warning about unknown ones)
            instance.logging_on = logging_on and instance.has_logger
            instance.categories = set(CATEGORIES) if not categories else \
                {c for c in categories if c in CATEGORIES}
        unknown = any(c not in CATEGORIES for c in categories)
        self.checked(instance, "fmi3SetDebugLogging",
                     {ERROR} if null_array else {WARNING} if unknown else {OK}, *args)

    @arguments(slot_index=slot)
    def not_offered(self, slot_index):
        """What the model description declares not offered: fmi3Error in every state (each
        function in turn)."""
        for function in sorted(NOT_OFFERED):
            instance = self.pick(slot_index)
            args = [0.0 if t is c_double else 0 if t in (c_uint32, ctypes.c_size_t) else None
                    for t in SIGNATURES[function][1][1:]]
            if instance is None:
                self.null_instance(function, *args)
            else:
                self.checked(instance, function, {ERROR}, *args)

    @arguments()
    def version(self):
        self.stats.record("fmi3GetVersion", None, None)
        assert self.lib.fmi3GetVersion() == b"3.0"


# the FMI 3.0 FMU each model's fuzz drives by default (the variable of its FuzzModel selects
# another)
DEFAULT_FMU3S = {"HydraulicCylinderLuGre": fmu3_path,
                 "AdaptiveController": lambda: controller_fmu_path(3),
                 "ScenarioSignals": lambda: scenario_signals_fmu_path(3)}


def opened_fmi3_library(model: FuzzModel):
    """The model's FMI 3.0 library (its variable's FMU, as in tests/fmu/test_fmu3.py, else the
    build's), its instantiation token and the FMU's path; the description must declare what the
    state machine assumes and the variables of the model's table."""
    fmu = Path(os.environ.get(model.fmu3_variable) or DEFAULT_FMU3S[model.identifier]())
    description = read_model_description(str(fmu))
    assert not [v for v in description.modelVariables if v.causality == "structuralParameter"], \
        "structural parameters: the model has no Configuration Mode"
    assert not description.coSimulation.hasEventMode, "the model has no co-simulation Event Mode"
    assert (description.modelExchange is not None) == model.model_exchange
    assert description.numberOfEventIndicators == model.n_indicators
    described = {v.name: v.valueReference for v in description.modelVariables}
    assert all(described.get(name) == vr for name, vr in model.vr.items()), \
        f"{fmu}: the model description's variables are not those of {model.table}"
    return load_fmi3_library(fmu, model.identifier), description.guid, fmu
