"""A model of the FMI 2.0 co-simulation state machine and checked ctypes calls of the C API of an
FMU of the generic FMI layer (any of fuzz_common.FUZZ_MODELS: the plant, the controller, the
scenario signals; the variables from the model's table, checked against the FMU's
modelDescription.xml), shared by the call-sequence tests (test_fmu_fuzz.py,
test_fmu_call_sequences.py, test_fmu_fuzz_me.py; their fixtures reach them through
tests/fmu/conftest.py).

The model is the standard's table of the calls allowed in each state (section 4.2.4; read as the
Reference FMUs read it). Every checked call must return a status the standard allows for that
function and the FMU's promise for that state and those arguments (a call not allowed in the
current state, or with bad arguments, returns fmi2Error; a good call OK or Warning; only doStep
and the status queries discard; never fmi2Fatal or fmi2Pending), nothing may crash, and every
instance must be freeable afterwards with all the memory its calls allocated through the
callbacks given back (FMU states the importer never freed included). Log messages must come only
through enabled standard categories, with a status that matches the category, and be safe to
read as a printf format. ctypes calls the library directly (fmpy's FMU2Slave raises on errors
and hides NULL arguments).
"""
from __future__ import annotations

import ctypes
import math
import os
import shutil
import tempfile
from collections import Counter
from ctypes import c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p
from dataclasses import dataclass, field
from pathlib import Path

import fmpy
import pytest
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, rule

from fuzz_common import (CATEGORIES, CATEGORY_STATUS, DISCARD, ERROR, OK, PLANT_FUZZ, SLOTS,
                         STATUS_NAMES, WARNING, FuzzModel, Snapshot, Statistics, arguments,
                         category_lists, damages, discrete_values, point_offsets, run_one_of,
                         serial_sizes, slot, state_refs, step_counts, step_sizes, then_actions)
from hydrocyl.paths import BUILD_DIR
from support import (SIGNATURES, Environment, Message, controller_fmu_path, fmu_path, libc,
                     load_library, scenario_signals_fmu_path)

CO_SIMULATION, MODEL_EXCHANGE = 1, 0
LAST_SUCCESSFUL_TIME, TERMINATED_KIND = 2, 3   # fmi2StatusKind: fmi2LastSuccessfulTime, ...

SUMMARY = Path(os.environ.get("HYDROCYL_FUZZ_SUMMARY", BUILD_DIR / "fmu-fuzz-summary.json"))

# ---- states of the FMI 2.0 co-simulation state machine -------------------------------------
# (stepInProgress and stepCanceled need an asynchronous doStep, which this FMU does not have:
# canRunAsynchronuously = false; fatal is never entered since the FMU never returns fmi2Fatal)
INSTANTIATED, INITIALIZATION, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR_STATE = (
    "instantiated", "initializationMode", "stepComplete", "stepFailed", "terminated", "error")
ALL_STATES = frozenset({INSTANTIATED, INITIALIZATION, STEP_COMPLETE, STEP_FAILED, TERMINATED,
                        ERROR_STATE})
GET_STATES = ALL_STATES - {INSTANTIATED}
SET_STATES = frozenset({INSTANTIATED, INITIALIZATION, STEP_COMPLETE})
STATUS_QUERY_STATES = frozenset({STEP_COMPLETE, STEP_FAILED, TERMINATED})

# where the standard's table allows each call
ALLOWED_IN = {
    "fmi2SetDebugLogging": ALL_STATES,
    "fmi2SetupExperiment": {INSTANTIATED},
    "fmi2EnterInitializationMode": {INSTANTIATED},
    "fmi2ExitInitializationMode": {INITIALIZATION},
    "fmi2Terminate": {STEP_COMPLETE, STEP_FAILED},
    "fmi2Reset": ALL_STATES,
    **{f"fmi2Get{t}": GET_STATES for t in ("Real", "Integer", "Boolean", "String")},
    **{f"fmi2Set{t}": SET_STATES for t in ("Real", "Integer", "Boolean", "String")},
    **{name: ALL_STATES for name in ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
                                     "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
                                     "fmi2DeSerializeFMUstate")},
    "fmi2GetDirectionalDerivative": GET_STATES,
    "fmi2SetRealInputDerivatives": SET_STATES,
    "fmi2GetRealOutputDerivatives": {STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR_STATE},
    "fmi2DoStep": {STEP_COMPLETE},
    "fmi2CancelStep": set(),   # stepInProgress only
    **{f"fmi2Get{t}Status": STATUS_QUERY_STATES
       for t in ("", "Real", "Integer", "Boolean", "String")},
}
# fmi2Discard "is only possible if explicitly defined for the corresponding function"
# (FMI 2.0.x section 2.1.3): for co-simulation the setters, doStep and the status queries.
DISCARDING = {"fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2DoStep",
              "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
              "fmi2GetBooleanStatus", "fmi2GetStringStatus"}


def standard_statuses(function: str) -> set[int]:
    """What the standard lets `function` return (fmi2Fatal aside: this FMU promises never to)."""
    return {OK, WARNING, ERROR} | ({DISCARD} if function in DISCARDING else set())




def fresh_snapshot(model: FuzzModel) -> Snapshot:
    return Snapshot(INSTANTIATED, 0.0, dict(model.start_values))


@dataclass
class Instance:
    handle: int
    environment: Environment
    logger: bool
    snapshot: Snapshot
    logging_on: bool = False
    categories: set[str] = field(default_factory=lambda: set(CATEGORIES))
    # live FMU states by address, in the order they were made: a state is chosen by its place
    # in this order, never by its address
    states: dict[int, Snapshot] = field(default_factory=dict)
    freed_states: list[int] = field(default_factory=list)

    def enabled(self, category: str) -> bool:
        return self.logging_on and (category in self.categories or "logAll" in self.categories)


@dataclass
class Blob:
    data: bytes
    snapshot: Snapshot | None   # None: not a valid serialized state


# the FMU each model's fuzz drives by default (the variable of its FuzzModel selects another)
DEFAULT_FMUS = {"HydraulicCylinderLuGre": fmu_path, "AdaptiveController": controller_fmu_path,
                "ScenarioSignals": scenario_signals_fmu_path}


def opened_library(model: FuzzModel):
    """The model's FMU (its variable, else the build's) extracted: its library, GUID and path;
    its model description must have the variables of the model's table."""
    fmu = Path(os.environ.get(model.fmu_variable) or DEFAULT_FMUS[model.identifier]())
    directory = tempfile.mkdtemp(prefix="hydrocyl-fuzz-")
    try:
        fmpy.extract(str(fmu), unzipdir=directory)
        description = fmpy.read_model_description(directory)
        described = {v.name: (v.valueReference, v.type) for v in description.modelVariables}
        assert described == {name: (vr, model.type_of[vr]) for name, vr in model.vr.items()}, \
            f"{fmu}: the model description's variables are not those of {model.table}"
        yield (load_library(f"{directory}/binaries/linux64/{model.identifier}.so"),
               description.guid, fmu)
    finally:
        shutil.rmtree(directory, ignore_errors=True)


@pytest.fixture(scope="module")
def library():
    """The plant's library (opened_library)."""
    yield from opened_library(PLANT_FUZZ)


class FmiCalls(RuleBasedStateMachine):
    """One sequence: up to SLOTS instances of the FMU and the FMU states and serialized buffers
    made from them, driven by random calls; every call checked against the model."""

    lib: ctypes.CDLL
    guid: bytes
    model: FuzzModel
    stats: Statistics   # of the whole run (set with lib, guid and model)

    def __init__(self):
        super().__init__()
        self.outcomes: Counter[str] = Counter()   # of this sequence alone
        self.instances: list[Instance | None] = [None] * SLOTS
        self.blobs: list[Blob] = []
        self.foreign: list[int] = []   # buffers that are not FMU states (libc memory)
        self.dead_environments: list[Environment] = []
        self.latest_state: int | None = None   # the FMU state made last
        self.stats.sequences += 1
        self.stats.digest.update(b"sequence;")

    # -- the checked call ----------------------------------------------------------------------

    def record(self, function: str, mode: str | None, result: str | None) -> None:
        self.stats.record(function, mode, result)
        if result is not None:
            self.outcomes[f"{function} {result}"] += 1

    def call(self, instance: Instance | None, function: str, *args):
        mode = instance.snapshot.mode if instance is not None else None
        if instance is not None:
            before = len(instance.environment.messages)
        result = getattr(self.lib, function)(instance.handle if instance else None, *args)
        if SIGNATURES[function][0] is c_int:
            assert result in (OK, WARNING, DISCARD, ERROR), \
                f"{function} returned {result}: not a status this FMU may return"
            self.stats.statuses[STATUS_NAMES[result]] += 1
            self.record(function, mode, STATUS_NAMES[result])
        else:
            self.record(function, mode, None)
        if instance is not None:
            self.check_messages(instance, instance.environment.messages[before:], function,
                                result if SIGNATURES[function][0] is c_int else None)
        return result

    def check_messages(self, instance: Instance, messages: list[Message], function: str,
                       status: int | None) -> None:
        for m in messages:
            assert m.category in CATEGORIES, f"{function} logged in unknown category {m}"
            assert instance.enabled(m.category), f"{function} logged in disabled category {m}"
            if m.category != "logAll":
                assert m.status == CATEGORY_STATUS[m.category], f"{function}: {m}"
            # a logger may pass the message to printf: only escaped '%' may appear in it
            assert "%" not in m.text.replace("%%", ""), f"{function}: message is no safe " \
                f"printf format: {m.text!r}"
        for code, category in ((ERROR, "logStatusError"), (WARNING, "logStatusWarning"),
                               (DISCARD, "logStatusDiscard")):
            if status == code and instance.enabled(category):
                assert any(m.status == code for m in messages), \
                    f"{function} returned {STATUS_NAMES[code]} without a message"

    def expect(self, instance: Instance, function: str, status: int, allowed: set[int]) -> None:
        """status must be one the standard allows for the call and one the FMU promises for
        the model's state and these arguments; an error moves the model to the error state."""
        mode = instance.snapshot.mode
        if mode not in ALLOWED_IN[function]:
            allowed = {ERROR}   # refused: not allowed in this state
        assert status in standard_statuses(function), \
            f"{function} in state {mode}: {STATUS_NAMES[status]} is not a status it may return"
        assert status in allowed, (f"{function} in state {mode} returned {STATUS_NAMES[status]}, "
                                   f"expected one of {[STATUS_NAMES[s] for s in allowed]}")
        if status == ERROR:
            instance.snapshot.mode = ERROR_STATE

    def pick(self, slot_index: int) -> Instance | None:
        return self.instances[slot_index]

    def null_component(self, function: str, *args) -> None:
        """Every function given no instance returns fmi2Error and touches nothing."""
        assert self.call(None, function, *args) == ERROR

    # -- the rules ------------------------------------------------------------------------------
    # Hypothesis picks its rules uniformly; the calls are grouped into rules so that the ones that
    # reach the deeper states (a normal start, stretches of steps) come up often enough.

    @rule(data=st.data())
    def lifecycle_call(self, data):
        run_one_of(data, (self.instantiate, self.free_instance, self.setup_experiment,
                          self.enter_initialization, self.exit_initialization, self.terminate,
                          self.reset), self.model)

    @rule(data=st.data())
    def lifecycle_call_too(self, data):
        self.lifecycle_call(data)

    @rule(data=st.data())
    def fmu_state_call(self, data):
        run_one_of(data, (self.get_state, self.set_state, self.free_state, self.serialize,
                          self.deserialize), self.model)

    @rule(data=st.data())
    def fmu_state_call_too(self, data):
        self.fmu_state_call(data)

    @rule(data=st.data())
    def other_call(self, data):
        run_one_of(data, (self.cancel_step, self.get_status, self.unsupported, self.other_types,
                          self.discrete_call, self.version, self.set_debug_logging), self.model)

    @rule(slot_index=slot, size=serial_sizes, damage=damages, position=st.integers(0, 10**6),
          steps=step_counts, free=st.booleans())
    def state_round_trip(self, slot_index, size, damage, position, steps, free):
        """What an importer does with FMU states: store one, serialize it, deserialize the
        (maybe damaged) bytes, step on, restore, maybe free."""
        self.get_state(slot_index, "new", 0)
        self.serialize(slot_index, "latest", 0, size, False, False)
        self.deserialize(slot_index, -1, damage, position, "new")
        self.run_steps(slot_index, steps, self.model.round_trip, "continue")
        self.set_state(slot_index, "latest", 0)
        if free:
            self.free_state(slot_index, "latest", 0)

    @rule(slot_index=slot, data=st.data())
    def start_normally_rule(self, slot_index, data):
        self.start_normally(slot_index, data.draw(self.model.start_parameters),
                            data.draw(self.model.start_discrete))

    @rule(slot_index=slot, data=st.data())
    def start_normally_too(self, slot_index, data):
        self.start_normally_rule(slot_index, data)

    @rule(slot_index=slot, steps=step_counts, data=st.data(), then=then_actions)
    def run_steps_rule(self, slot_index, steps, data, then):
        self.run_steps(slot_index, steps, data.draw(self.model.step_values), then)

    @rule(slot_index=slot, steps=step_counts, data=st.data(), then=then_actions)
    def run_steps_too(self, slot_index, steps, data, then):
        self.run_steps_rule(slot_index, steps, data, then)

    @rule(slot_index=slot, steps=step_counts, data=st.data(), then=then_actions)
    def run_steps_again(self, slot_index, steps, data, then):
        self.run_steps_rule(slot_index, steps, data, then)

    # -- instantiate and free --------------------------------------------------------------------

    @initialize(logging_on=st.booleans())
    def first_instance(self, logging_on):
        self.instantiate(0, b"instance", CO_SIMULATION, "good", "full", logging_on)

    @arguments(slot_index=slot,
          name=st.sampled_from((b"instance",) * 3 + (b"", None, b"%s%n%s", b"x" * 5000)),
          fmu_type=st.sampled_from((CO_SIMULATION,) * 4 + (MODEL_EXCHANGE, 7)),
          guid=st.sampled_from(("good",) * 5 + ("wrong", "null", "prefix")),
          callbacks=st.sampled_from(("full",) * 5 + ("no_logger", "no_allocate", "no_free",
                                                     "null")),
          logging_on=st.booleans())
    def instantiate(self, slot_index, name, fmu_type, guid, callbacks, logging_on):
        if self.instances[slot_index] is not None:
            return
        environment = Environment(logger=callbacks != "no_logger",
                                  allocate=callbacks != "no_allocate",
                                  free=callbacks != "no_free")
        guid_text = {"good": self.guid, "wrong": b"{00000000-0000-0000-0000-000000000000}",
                     "null": None, "prefix": self.guid[:-1]}[guid]
        pointer = None if callbacks == "null" else ctypes.addressof(environment.callbacks)
        handle = self.lib.fmi2Instantiate(name, fmu_type, guid_text, b"file:///nowhere",
                                          pointer, 0, int(logging_on))
        self.record("fmi2Instantiate", None, "NULL" if handle is None else "instance")
        valid = (name not in (b"", None) and (fmu_type == CO_SIMULATION or (
            fmu_type == MODEL_EXCHANGE and self.model.model_exchange))
                 and guid == "good" and callbacks in ("full", "no_logger"))
        assert (handle is not None) == valid, f"instantiate {name!r} {fmu_type} {guid} {callbacks}"
        if valid and fmu_type == MODEL_EXCHANGE:
            # (model exchange's state machine is fuzzed in test_fmu_fuzz_me.py)
            self.record("fmi2FreeInstance", None, None)
            self.lib.fmi2FreeInstance(handle)
            assert not environment.live, "fmi2FreeInstance left memory"
            self.dead_environments.append(environment)
            return
        if not valid:
            assert not environment.live, "a refused instantiate kept memory"
            if logging_on and callbacks in ("full", "no_allocate", "no_free"):
                assert environment.messages and environment.messages[-1].status == ERROR
            self.dead_environments.append(environment)
            return
        assert not environment.messages, "instantiate logged although all was well"
        self.instances[slot_index] = Instance(handle, environment, logger=callbacks == "full",
                                              snapshot=fresh_snapshot(self.model),
                                              logging_on=logging_on and callbacks == "full")

    @arguments(slot_index=slot)
    def free_instance(self, slot_index):
        instance = self.pick(slot_index)
        self.call(instance, "fmi2FreeInstance")   # (NULL: a no-op)
        if instance is None:
            return
        self.instances[slot_index] = None
        environment = instance.environment
        assert not environment.bad_frees, "freed memory the instance never allocated"
        assert not environment.live, (f"fmi2FreeInstance left {len(environment.live)} "
                                      f"allocations ({sum(environment.live.values())} bytes)")
        self.dead_environments.append(environment)
        # an FMU state of a freed instance is now just foreign memory to everybody
        for other in self.instances:
            if other is not None:
                other.freed_states.extend(instance.states)

    def teardown(self):
        for index in range(SLOTS):
            self.free_instance(index)
        for environment in self.dead_environments:
            environment.release()
        for address in self.foreign:
            libc.free(address)

    # -- set-up, initialization, termination ---------------------------------------------------

    @arguments(slot_index=slot, tolerance_defined=st.booleans(),
          tolerance=st.sampled_from((1e-6, 1e-8, 1e-3, 0.0, -1.0, 1e-300, math.nan, math.inf)),
          start=st.sampled_from((0.0, 0.0, 1.5, -2.0, 1e9, math.nan, math.inf)),
          stop_defined=st.booleans(), stop=st.sampled_from((10.0, 0.0, -5.0, 1e300, math.nan)))
    def setup_experiment(self, slot_index, tolerance_defined, tolerance, start, stop_defined,
                         stop):
        instance = self.pick(slot_index)
        args = (int(tolerance_defined), tolerance, start, int(stop_defined), stop)
        if instance is None:
            return self.null_component("fmi2SetupExperiment", *args)
        valid = (math.isfinite(start) and (not tolerance_defined or (
            tolerance > 0 and math.isfinite(tolerance))) and (not stop_defined or stop >= start))
        status = self.call(instance, "fmi2SetupExperiment", *args)
        self.expect(instance, "fmi2SetupExperiment", status, {OK} if valid else {ERROR})
        if status == OK:
            instance.snapshot.time = start

    @arguments(slot_index=slot)
    def enter_initialization(self, slot_index):
        instance = self.pick(slot_index)
        if instance is None:
            return self.null_component("fmi2EnterInitializationMode")
        status = self.call(instance, "fmi2EnterInitializationMode")
        self.expect(instance, "fmi2EnterInitializationMode", status, {OK})
        if status == OK:
            instance.snapshot.mode = INITIALIZATION

    @arguments(slot_index=slot)
    def exit_initialization(self, slot_index):
        instance = self.pick(slot_index)
        if instance is None:
            return self.null_component("fmi2ExitInitializationMode")
        valid = self.model.parameters_valid(instance.snapshot.values)
        status = self.call(instance, "fmi2ExitInitializationMode")
        self.expect(instance, "fmi2ExitInitializationMode", status,
                    {OK, WARNING} if valid else {ERROR})
        if status in (OK, WARNING):
            instance.snapshot.mode = STEP_COMPLETE

    def start_normally(self, slot_index, parameters, discrete=None):
        """What an importer does to (re)start a run: reset, set-up, parameters (parameters:
        factors on the defaults of settable Reals, discrete: values of discrete ones),
        initialization (each call checked like any other)."""
        if self.pick(slot_index) is not None:
            self.reset(slot_index)
        self.setup_experiment(slot_index, False, 0.0, 0.0, False, 0.0)
        instance = self.pick(slot_index)
        if instance is not None and parameters:
            values = self.model.start_values_of(parameters)
            self.set_real_values(instance, list(values), list(values.values()))
        for name, value in (discrete or {}).items():
            self.discrete_call(slot_index, [self.model.vr[name]], value, "Set")
        self.enter_initialization(slot_index)
        self.exit_initialization(slot_index)

    @arguments(slot_index=slot)
    def terminate(self, slot_index):
        instance = self.pick(slot_index)
        if instance is None:
            return self.null_component("fmi2Terminate")
        status = self.call(instance, "fmi2Terminate")
        self.expect(instance, "fmi2Terminate", status, {OK})
        if status == OK:
            instance.snapshot.mode = TERMINATED

    @arguments(slot_index=slot)
    def reset(self, slot_index):
        instance = self.pick(slot_index)
        if instance is None:
            return self.null_component("fmi2Reset")
        status = self.call(instance, "fmi2Reset")
        self.expect(instance, "fmi2Reset", status, {OK})
        if status == OK:
            instance.snapshot = fresh_snapshot(self.model)

    @arguments(slot_index=slot, logging_on=st.booleans(), categories=category_lists,
          null_array=st.booleans())
    def set_debug_logging(self, slot_index, logging_on, categories, null_array):
        instance = self.pick(slot_index)
        null_array = null_array and bool(categories)
        array = None if null_array else (c_char_p * max(1, len(categories)))(
            *[None if c is None else c.encode() for c in categories])
        args = (int(logging_on), len(categories), array)
        if instance is None:
            return self.null_component("fmi2SetDebugLogging", *args)
        unknown = any(c not in CATEGORIES for c in categories)
        if not null_array and instance.snapshot.mode in ALLOWED_IN["fmi2SetDebugLogging"]:
            # the new settings apply before the warning about unknown categories is logged
            if not categories:
                instance.logging_on = logging_on and instance.logger
                instance.categories = set(CATEGORIES)
            else:
                if logging_on:
                    instance.logging_on = instance.logger
                    instance.categories = set()
                for c in categories:
                    if c in CATEGORIES:
                        (instance.categories.add if logging_on else instance.categories.discard)(c)
        status = self.call(instance, "fmi2SetDebugLogging", *args)
        expected = {ERROR} if null_array else {WARNING} if unknown else {OK}
        self.expect(instance, "fmi2SetDebugLogging", status, expected)

    # -- get and set ------------------------------------------------------------------------

    def set_real_values(self, instance: Instance, names: list[str], values: list[float],
                        extra_vrs: tuple[int, ...] = ()) -> int:
        vrs = [self.model.vr[n] for n in names] + list(extra_vrs)
        all_values = list(values) + [1.0] * len(extra_vrs)
        mode = instance.snapshot.mode
        valid = not extra_vrs and all(
            math.isfinite(x) and (n not in self.model.parameters
                                  or mode in (INSTANTIATED, INITIALIZATION))
            for n, x in zip(names, values))
        status = self.call(instance, "fmi2SetReal", (c_uint * max(1, len(vrs)))(*vrs), len(vrs),
                           (c_double * max(1, len(vrs)))(*all_values))
        self.expect(instance, "fmi2SetReal", status, {OK} if valid else {ERROR})
        if status == OK:
            instance.snapshot.values.update(zip(names, values))
        return status

    @rule(slot_index=slot, data=st.data())
    def set_real(self, slot_index, data):
        instance = self.pick(slot_index)
        model = self.model
        names = data.draw(st.lists(model.settable_names, min_size=1, max_size=3, unique=True))
        values = [data.draw(model.value_for(n)) for n in names]
        extra = data.draw(st.sampled_from(((),) * 6 + tuple((vr,) for vr in model.not_settable)))
        if instance is None:
            vr = (c_uint * 1)(model.vr[names[0]])
            return self.null_component("fmi2SetReal", vr, 1, (c_double * 1)(values[0]))
        self.set_real_values(instance, names, values, extra)

    @rule(slot_index=slot, data=st.data(), null_arrays=st.booleans())
    def get_real(self, slot_index, data, null_arrays):
        instance = self.pick(slot_index)
        model = self.model
        vrs = data.draw(st.lists(model.any_vr, max_size=10))
        n = len(vrs)
        vr_array = None if null_arrays else (c_uint * max(1, n))(*vrs)
        values = None if null_arrays else (c_double * max(1, n))()
        if instance is None:
            return self.null_component("fmi2GetReal", vr_array, n, values)
        valid = not (null_arrays and n) and all(model.type_of.get(vr) == "Real" for vr in vrs)
        status = self.call(instance, "fmi2GetReal", vr_array, n, values)
        self.expect(instance, "fmi2GetReal", status, {OK} if valid else {ERROR})
        if status != OK or n == 0:
            return
        for vr, x in zip(vrs, values):
            name = model.name_of[vr]
            if name in model.settable:
                expected = instance.snapshot.values[name]
                assert x == expected, f"fmi2GetReal({name}) = {x!r}, set {expected!r}"
            elif name in model.state_outputs:
                assert math.isfinite(x), f"state {name} = {x!r}"
                if instance.snapshot.mode == INITIALIZATION:
                    assert x == instance.snapshot.values[f"{name}_start"]

    @arguments(slot_index=slot, vrs=lambda model: st.lists(model.any_vr, max_size=3),
               null_arrays=st.booleans(), value=discrete_values)
    def other_types(self, slot_index, vrs, null_arrays, value):
        """The getters and setters of the other types, each of the six in turn with the same
        value references (a setter with the same value for each): fmi2GetInteger and
        fmi2SetInteger serve the Integer and Enumeration parameters, fmi2GetBoolean and
        fmi2SetBoolean the Boolean ones, and the FMU has no String variables. Any other
        reference is refused (unknown, or of another type), and so is a parameter's value outside
        initialization or one it does not take; each refusal moves the model to the error
        state."""
        for function in [f"fmi2{io}{t}" for io in ("Get", "Set")
                         for t in ("Integer", "Boolean", "String")]:
            self.other_type_call(slot_index, function, vrs, null_arrays, value)

    @arguments(slot_index=slot, vrs=lambda model: model.discrete_vrs, value=discrete_values,
               io=st.sampled_from(("Set", "Set", "Get")))
    def discrete_call(self, slot_index, vrs, value, io):
        """The getter or setter that serves the discrete parameters vrs (other_types, which
        calls all six in turn, seldom sets one)."""
        kind = "Boolean" if self.model.type_of[vrs[0]] == "Boolean" else "Integer"
        self.other_type_call(slot_index, f"fmi2{io}{kind}", vrs, False, value)

    def other_type_call(self, slot_index, function, vrs, null_arrays, value):
        n = len(vrs)
        instance = self.pick(slot_index)
        kind = function[len("fmi2Get"):]
        element = c_char_p if kind == "String" else c_int
        vr_array = None if null_arrays else (c_uint * max(1, n))(*vrs)
        values = None if null_arrays else (element * max(1, n))(
            *([b"text"] * n if element is c_char_p else [value] * n))
        if instance is None:
            return self.null_component(function, vr_array, n, values)
        served = {"Integer": ("Integer", "Enumeration"), "Boolean": ("Boolean",),
                  "String": ()}[kind]
        model = self.model
        valid = not (null_arrays and n) and all(model.type_of.get(vr) in served for vr in vrs)
        if function.startswith("fmi2Set") and n:
            valid = valid and instance.snapshot.mode in (INSTANTIATED, INITIALIZATION) \
                and all(model.discrete_allowed(model.name_of[vr], value) for vr in vrs)
        status = self.call(instance, function, vr_array, n, values)
        self.expect(instance, function, status, {OK} if valid else {ERROR})
        if status != OK:
            return
        for i, vr in enumerate(vrs):
            name = model.name_of[vr]
            if function.startswith("fmi2Set"):
                instance.snapshot.values[name] = model.discrete_stored(name, value)
            else:
                assert values[i] == instance.snapshot.values[name], \
                    f"{function}({name}) = {values[i]}, set {instance.snapshot.values[name]}"

    # -- stepping ----------------------------------------------------------------------------

    @rule(slot_index=slot, offset=point_offsets, h=step_sizes, no_set_prior=st.booleans())
    def do_step(self, slot_index, offset, h, no_set_prior):
        instance = self.pick(slot_index)
        snapshot = instance.snapshot if instance else None
        time = snapshot.time if snapshot else 0.0
        point = {"match": time, "rounding": time + 1e-12 * max(1.0, abs(time)),
                 "ahead": time + 1e-3, "behind": time - 1.0, "nan": math.nan,
                 "inf": math.inf}[offset]
        args = (point, h, int(no_set_prior))
        if instance is None:
            return self.null_component("fmi2DoStep", *args)
        # (the master's clock may differ from the FMU's by rounding)
        valid = (math.isfinite(point) and math.isfinite(h) and h > 0
                 and abs(point - time) <= 1e-9 * max(1.0, abs(time)))
        status = self.call(instance, "fmi2DoStep", *args)
        self.expect(instance, "fmi2DoStep", status, {OK, WARNING, DISCARD} if valid else {ERROR})
        if status in (OK, WARNING):
            snapshot.time = point + h
        elif status == DISCARD:
            snapshot.mode = STEP_FAILED
            last = c_double(math.nan)
            status = self.call(instance, "fmi2GetRealStatus", LAST_SUCCESSFUL_TIME,
                               ctypes.byref(last))
            self.expect(instance, "fmi2GetRealStatus", status, {OK})
            assert point <= last.value <= point + h, f"last successful time {last.value}"
            snapshot.time = last.value

    def run_steps(self, slot_index, steps, inputs, then):
        """A stretch of ordinary 1 ms steps with constant inputs (the values of the model's
        step_inputs; the plant: a force too large for it makes the solver give up, fmi2Discard),
        then maybe terminate."""
        instance = self.pick(slot_index)
        if instance is None or instance.snapshot.mode != STEP_COMPLETE:
            return
        if inputs and self.set_real_values(instance, list(self.model.step_inputs),
                                           list(inputs)) != OK:
            return
        for _ in range(steps):
            self.do_step(slot_index, "match", 1e-3, True)
            if instance.snapshot.mode != STEP_COMPLETE:
                break
        if then == "terminate":
            self.terminate(slot_index)

    @arguments(slot_index=slot)
    def cancel_step(self, slot_index):
        instance = self.pick(slot_index)
        if instance is None:
            return self.null_component("fmi2CancelStep")
        self.expect(instance, "fmi2CancelStep", self.call(instance, "fmi2CancelStep"), {ERROR})

    @arguments(slot_index=slot, kind_type=st.sampled_from(("", "Real", "Integer", "Boolean",
                                                      "String")),
          kind=st.sampled_from((0, 1, 2, 3, -1, 99)), null_value=st.booleans())
    def get_status(self, slot_index, kind_type, kind, null_value):
        instance = self.pick(slot_index)
        function = f"fmi2Get{kind_type}Status"
        element = {"": c_int, "Real": c_double, "Integer": c_int, "Boolean": c_int,
                   "String": c_char_p}[kind_type]
        value = element()
        pointer = None if null_value else ctypes.byref(value)
        if instance is None:
            return self.null_component(function, kind, pointer)
        provided = (kind_type, kind) in (("Real", LAST_SUCCESSFUL_TIME),
                                         ("Boolean", TERMINATED_KIND))
        expected = {ERROR} if null_value else {OK} if provided else {DISCARD}
        status = self.call(instance, function, kind, pointer)
        self.expect(instance, function, status, expected)
        if status == OK and kind_type == "Real":
            assert value.value == instance.snapshot.time
        if status == OK and kind_type == "Boolean":
            assert value.value == 0   # the FMU never asks to end the simulation

    @arguments(slot_index=slot, function=st.sampled_from(("fmi2GetDirectionalDerivative",
                                                     "fmi2SetRealInputDerivatives",
                                                     "fmi2GetRealOutputDerivatives")))
    def unsupported(self, slot_index, function):
        instance = self.pick(slot_index)
        vr = (c_uint * 1)(self.model.vr[self.model.outputs[0]])
        order, value = (c_int * 1)(1), (c_double * 1)(0.0)
        args = {"fmi2GetDirectionalDerivative": (vr, 1, vr, 1, value, value),
                "fmi2SetRealInputDerivatives": (vr, 1, order, value),
                "fmi2GetRealOutputDerivatives": (vr, 1, order, value)}[function]
        if instance is None:
            return self.null_component(function, *args)
        self.expect(instance, function, self.call(instance, function, *args), {ERROR})

    @arguments()
    def version(self):
        self.record("fmi2GetVersion", None, None)
        self.record("fmi2GetTypesPlatform", None, None)
        assert self.lib.fmi2GetVersion() == b"2.0"
        assert self.lib.fmi2GetTypesPlatform() == b"default"

    # -- FMU states --------------------------------------------------------------------------

    def state_pointer(self, instance: Instance, ref: str, index: int) -> tuple[int | None, bool]:
        """An FMU state argument of kind ref, and whether it is one of instance's live states."""
        if ref == "latest" and self.latest_state in instance.states:
            return self.latest_state, True
        if ref == "own" and instance.states:
            return list(instance.states)[index % len(instance.states)], True
        if ref == "freed" and instance.freed_states:
            return instance.freed_states[index % len(instance.freed_states)], False
        if ref == "other_instance":
            for other in self.instances:
                if other is not None and other is not instance and other.states:
                    return list(other.states)[index % len(other.states)], False
        if ref in ("foreign", "magic"):
            address = libc.calloc(1, 16)
            self.foreign.append(address)
            if ref == "magic":   # starts like this FMU's stored state, and is far too short
                ctypes.memmove(address, b"TATSGLCH", 8)
            return address, False
        return None, False

    @arguments(slot_index=slot, into=st.sampled_from(("new", "new", "new", "own", "freed", "foreign",
                                                 "magic", "null_pointer")),
          index=st.integers(0, 3))
    def get_state(self, slot_index, into, index):
        instance = self.pick(slot_index)
        target = c_void_p(None)
        if instance is None:
            return self.null_component("fmi2GetFMUstate", ctypes.byref(target))
        live = into != "null_pointer"
        if into not in ("new", "null_pointer"):
            target.value, live = self.state_pointer(instance, into, index)
            live = live or target.value is None   # (NULL: a new state)
        pointer = None if into == "null_pointer" else ctypes.byref(target)
        snapshot = Snapshot(instance.snapshot.mode, instance.snapshot.time,
                            dict(instance.snapshot.values))
        status = self.call(instance, "fmi2GetFMUstate", pointer)
        self.expect(instance, "fmi2GetFMUstate", status, {OK} if live else {ERROR})
        if status == OK:
            assert target.value, "fmi2GetFMUstate returned OK and no state"
            instance.states[target.value] = snapshot
            self.latest_state = target.value
            assert target.value not in instance.freed_states, "a new FMU state at a stale address"

    @arguments(slot_index=slot, ref=state_refs, index=st.integers(0, 3))
    def set_state(self, slot_index, ref, index):
        instance = self.pick(slot_index)
        if instance is None:
            return self.null_component("fmi2SetFMUstate", None)
        address, live = self.state_pointer(instance, ref, index)
        status = self.call(instance, "fmi2SetFMUstate", address)
        self.expect(instance, "fmi2SetFMUstate", status, {OK} if live else {ERROR})
        if status == OK:
            stored = instance.states[address]
            instance.snapshot = Snapshot(stored.mode, stored.time, dict(stored.values))

    @arguments(slot_index=slot, ref=st.sampled_from(("null", "own", "own", "freed", "foreign", "magic",
                                                "other_instance", "null_pointer")),
          index=st.integers(0, 3))
    def free_state(self, slot_index, ref, index):
        instance = self.pick(slot_index)
        if instance is None:
            return self.null_component("fmi2FreeFMUstate", None)
        address, live = (None, False) if ref == "null_pointer" else \
            self.state_pointer(instance, ref, index)
        target = c_void_p(address)
        pointer = None if ref == "null_pointer" else ctypes.byref(target)
        valid = live or (ref != "null_pointer" and address is None)
        status = self.call(instance, "fmi2FreeFMUstate", pointer)
        self.expect(instance, "fmi2FreeFMUstate", status, {OK} if valid else {ERROR})
        if status == OK and live:
            assert target.value is None, "fmi2FreeFMUstate did not set the state to NULL"
            del instance.states[address]
            instance.freed_states.append(address)

    @arguments(slot_index=slot, ref=state_refs, index=st.integers(0, 3),
          size=serial_sizes,
          null_buffer=st.booleans(), null_size=st.booleans())
    def serialize(self, slot_index, ref, index, size, null_buffer, null_size):
        instance = self.pick(slot_index)
        needed = c_size_t(0)
        if instance is None:
            return self.null_component("fmi2SerializedFMUstateSize", None, ctypes.byref(needed))
        address, live = self.state_pointer(instance, ref, index)
        status = self.call(instance, "fmi2SerializedFMUstateSize", address,
                           None if null_size else ctypes.byref(needed))
        self.expect(instance, "fmi2SerializedFMUstateSize", status,
                    {OK} if live and not null_size else {ERROR})
        if status != OK:
            return
        n = {"exact": needed.value, "short": needed.value - 1, "long": needed.value + 64,
             "zero": 0}[size]
        buffer = (ctypes.c_char * max(1, n))()
        status = self.call(instance, "fmi2SerializeFMUstate", address,
                           None if null_buffer else buffer, n)
        valid = live and not null_buffer and n >= needed.value
        self.expect(instance, "fmi2SerializeFMUstate", status, {OK} if valid else {ERROR})
        if status == OK:
            stored = instance.states[address]
            self.blobs.append(Blob(bytes(buffer)[:needed.value], Snapshot(
                stored.mode, stored.time, dict(stored.values))))

    @arguments(slot_index=slot, index=st.integers(0, 7),
          damage=damages,
          position=st.integers(0, 10**6), into=st.sampled_from(("new", "new", "own", "foreign",
                                                                "null_pointer")))
    def deserialize(self, slot_index, index, damage, position, into):
        instance = self.pick(slot_index)
        if instance is None:
            return self.null_component("fmi2DeSerializeFMUstate", b"x", 1, None)
        if self.blobs:
            blob = self.blobs[index % len(self.blobs)]
            data, snapshot = blob.data, blob.snapshot
        else:
            data, snapshot = bytes(200), None
        if damage == "truncate":
            data, snapshot = data[:position % max(1, len(data))], None
        elif damage == "extend":
            data, snapshot = data + b"\0" * (1 + position % 16), None
        elif damage == "flip":
            i = position % len(data)
            data, snapshot = data[:i] + bytes([data[i] ^ (1 << position % 8)]) + data[i + 1:], None
        elif damage == "random":
            data, snapshot = bytes((position * 7919 + 13 * i) % 251 for i in range(len(data))), None
        elif damage == "empty":
            data, snapshot = b"", None
        buffer = None if damage == "null" else (ctypes.c_char * max(1, len(data))).from_buffer_copy(
            data + b"\0" * (len(data) == 0))
        target = c_void_p(None)
        live_target = False
        if into in ("own", "foreign"):
            target.value, live_target = self.state_pointer(instance, into, index)
        pointer = None if into == "null_pointer" else ctypes.byref(target)
        valid = snapshot is not None and damage != "null" and into != "null_pointer" and (
            live_target or target.value is None)
        status = self.call(instance, "fmi2DeSerializeFMUstate", buffer, len(data), pointer)
        self.expect(instance, "fmi2DeSerializeFMUstate", status, {OK} if valid else {ERROR})
        if status == OK:
            instance.states[target.value] = Snapshot(snapshot.mode, snapshot.time,
                                                     dict(snapshot.values))
            self.latest_state = target.value
            assert target.value not in instance.freed_states, "a new FMU state at a stale address"


@pytest.fixture
def machine(library):
    """FmiCalls bound to the plant's library (bound_machine)."""
    return bound_machine(library, PLANT_FUZZ)


def bound_machine(library, model: FuzzModel):
    """FmiCalls bound to the model's library (opened_library), with fresh statistics."""
    lib, guid, _ = library
    FmiCalls.lib, FmiCalls.guid, FmiCalls.model, FmiCalls.stats = (lib, guid.encode(), model,
                                                                   Statistics())
    return FmiCalls
