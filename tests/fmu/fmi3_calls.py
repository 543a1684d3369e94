"""The FMI 3.0 fuzz's calls of values, co-simulation and model exchange, and the whole machine
(with the lifecycle of fmi3_state_machine.py and the FMU states of fmi3_fmu_states.py) bound to
the library: bound_fmi3_machine, for tests/fmu/test_fmu3_fuzz.py."""
from __future__ import annotations

import math
from ctypes import (byref, c_bool, c_char_p, c_double, c_int32, c_int64, c_size_t, c_uint32,
                    c_void_p)

from hypothesis import strategies as st
from hypothesis.stateful import rule

from fmi3_fmu_states import FmuStateCalls
from fmi3_library import OTHER_TYPES
from fmi3_state_machine import (CONTINUOUS_TIME, EVENT, INITIALIZATION, INSTANTIATED, STEP,
                                Instance)
from fuzz_common import (DISCARD, ERROR, OK, STATUS_NAMES, WARNING, FuzzModel, Statistics,
                         arguments, communication_point, discrete_values, point_offsets,
                         run_one_of, slot, step_counts, step_sizes, step_valid, then_actions)

# the table's type each FMI 3.0 function of another type than Float64 serves
DISCRETE_TYPES = {"Int32": "Integer", "Int64": "Enumeration", "Boolean": "Boolean"}
ME_ARRAYS = {   # function: how many values it has (states or event indicators)
    "fmi3GetContinuousStateDerivatives": "n_states", "fmi3GetEventIndicators": "n_indicators",
    "fmi3GetContinuousStates": "n_states", "fmi3GetNominalsOfContinuousStates": "n_states"}
null_outs = st.sampled_from((None,) * 9 + (0, 1, 2, 3))   # which out-argument is NULL, if any
sizes_off = st.sampled_from((0,) * 6 + (-1, 1))           # a wrong array size


class Fmi3AllCalls(FmuStateCalls):
    """Hypothesis picks its rules uniformly: the single calls are grouped into rules so that the
    ones that reach the deeper states (a normal start, stretches of steps or integration) come up
    often enough."""

    @rule(data=st.data())
    def lifecycle_call(self, data):
        run_one_of(data, (self.instantiate, self.free_instance, self.enter_initialization,
                          self.exit_initialization, self.terminate, self.reset,
                          self.mode_change), self.model)

    @rule(data=st.data())
    def value_call(self, data):
        run_one_of(data, (self.set_float64, self.get_float64, self.other_types, self.discrete_call,
                          self.set_debug_logging, self.not_offered, self.version,
                          self.get_number), self.model)

    @rule(data=st.data())
    def step_call(self, data):
        run_one_of(data, (self.do_step, self.update_discrete_states, self.set_time,
                          self.get_me_array, self.set_continuous_states,
                          self.completed_integrator_step), self.model)

    @rule(data=st.data())
    def fmu_state_call(self, data):
        run_one_of(data, (self.get_state, self.set_state, self.free_state, self.serialize,
                          self.deserialize), self.model)

    @rule(slot_index=slot, data=st.data())
    def start_normally_rule(self, slot_index, data):
        self.start_normally(slot_index, data.draw(self.model.start_parameters),
                            data.draw(self.model.start_discrete))

    @rule(slot_index=slot, data=st.data())
    def start_normally_too(self, slot_index, data):
        self.start_normally_rule(slot_index, data)

    def start_normally(self, slot_index, parameters, discrete=None):
        """What an importer does to (re)start a run: reset, parameters (parameters: factors on
        the defaults of settable Reals, discrete: values of discrete ones), initialization (each
        call checked like any other)."""
        instance = self.pick(slot_index)
        if instance is None:
            return
        self.reset(slot_index)
        if parameters:
            values = self.model.start_values_of(parameters)
            self.set_float64_values(instance, list(values), list(values.values()))
        for name, value in (discrete or {}).items():
            self.discrete_call(slot_index, [self.model.vr[name]], value, "Set")
        self.enter_initialization(slot_index, False, 0.0, 0.0, False, 0.0)
        self.exit_initialization(slot_index)


    # -- get and set -----------------------------------------------------------------------------

    def set_float64_values(self, instance: Instance, names: list[str], values: list[float],
                           extra_vrs: tuple[int, ...] = (), n_values: int | None = None) -> int:
        vrs = [self.model.vr[n] for n in names] + list(extra_vrs)
        all_values = list(values) + [1.0] * len(extra_vrs)
        n_values = len(vrs) if n_values is None else n_values
        mode = instance.snapshot.mode
        valid = not extra_vrs and n_values == len(vrs) and all(
            math.isfinite(x) and (n not in self.model.parameters
                                  or mode in (INSTANTIATED, INITIALIZATION))
            for n, x in zip(names, values))
        size = max(1, len(vrs), n_values)
        status = self.checked(instance, "fmi3SetFloat64", {OK} if valid else {ERROR},
                              (c_uint32 * size)(*vrs), len(vrs),
                              (c_double * size)(*all_values), n_values)
        if status == OK:
            instance.snapshot.values.update(zip(names, values))
        return status

    @arguments(slot_index=slot, assignment=lambda model: model.assignments,
               extra=lambda model: st.sampled_from(((),) * 6 + tuple(
                   (vr,) for vr in model.not_settable3)),
               size_off=sizes_off)
    def set_float64(self, slot_index, assignment, extra, size_off):
        instance = self.pick(slot_index)
        names, values = assignment
        if instance is None:
            vr = (c_uint32 * 1)(self.model.vr[names[0]])
            return self.null_instance("fmi3SetFloat64", vr, 1, (c_double * 1)(values[0]), 1)
        self.set_float64_values(instance, names, list(values), extra,
                                len(names) + len(extra) + size_off)

    @arguments(slot_index=slot, vrs=lambda model: st.lists(model.any_vr3, max_size=10),
               null_arrays=st.booleans(), wrong_size=st.sampled_from((0,) * 6 + (-1, 1)))
    def get_float64(self, slot_index, vrs, null_arrays, wrong_size):
        instance = self.pick(slot_index)
        n = len(vrs)
        n_values = max(0, n + wrong_size)
        vr_array = None if null_arrays else (c_uint32 * max(1, n))(*vrs)
        values = None if null_arrays else (c_double * max(1, n, n_values))()
        if instance is None:
            return self.null_instance("fmi3GetFloat64", vr_array, n, values, n_values)
        model = self.model
        valid = n_values == n and not (null_arrays and n) and all(
            vr in model.known_vrs3 and model.type_of.get(vr, "Real") == "Real" for vr in vrs)
        status = self.checked(instance, "fmi3GetFloat64", {OK} if valid else {ERROR}, vr_array,
                              n, values, n_values)
        if status != OK or n == 0:
            return
        snapshot = instance.snapshot
        for vr, x in zip(vrs, values):
            name = model.name_of.get(vr)
            if vr == model.time_vr:
                assert x == snapshot.time, f"time = {x!r}, the model's {snapshot.time!r}"
            elif name in model.settable:
                assert x == snapshot.values[name], f"{name} = {x!r}, set {snapshot.values[name]!r}"
            elif name in model.state_outputs:
                assert math.isfinite(x), f"state {name} = {x!r}"
                if snapshot.mode == INITIALIZATION:
                    assert x == snapshot.values[f"{name}_start"]

    @arguments(slot_index=slot, vrs=lambda model: st.lists(model.any_vr3, max_size=3),
               null_arrays=st.booleans(), io=st.sampled_from(("Get", "Set")),
               value=discrete_values)
    def other_types(self, slot_index, vrs, null_arrays, io, value):
        """The getters (or setters) of the other types, each in turn with the same value
        references (a setter with the same value for each): fmi3GetInt32 and fmi3SetInt32 serve
        the Integer parameters, fmi3GetInt64 and fmi3SetInt64 the Enumeration ones,
        fmi3GetBoolean and fmi3SetBoolean the Boolean ones; the FMU has no variable of the
        others. Any other reference is refused (unknown, or of another type), and so is a
        parameter's value outside initialization or one it does not take; each refusal moves
        the model to the error state."""
        for kind in OTHER_TYPES + ("Binary", "Clock"):
            self.other_type_call(slot_index, f"fmi3{io}{kind}", vrs, null_arrays, value)

    @arguments(slot_index=slot, vrs=lambda model: model.discrete_vrs, value=discrete_values,
               io=st.sampled_from(("Set", "Set", "Get")))
    def discrete_call(self, slot_index, vrs, value, io):
        """The getter or setter that serves the discrete parameters vrs (other_types, which
        calls every type's in turn, seldom sets one)."""
        kind = {served: kind
                for kind, served in DISCRETE_TYPES.items()}[self.model.type_of[vrs[0]]]
        self.other_type_call(slot_index, f"fmi3{io}{kind}", vrs, False, value)

    def other_type_call(self, slot_index, function, vrs, null_arrays, value):
        n = len(vrs)
        instance, kind = self.pick(slot_index), function[len("fmi3Get"):]
        vr_array = None if null_arrays else (c_uint32 * max(1, n))(*vrs)
        element = {"String": c_char_p, "Binary": c_void_p, "Int32": c_int32,
                   "Int64": c_int64, "Boolean": c_bool}.get(kind, c_double)
        values = None if null_arrays else (element * max(1, n))(
            *([value] * n if kind in DISCRETE_TYPES else []))
        sizes = None if null_arrays else (c_size_t * max(1, n))()
        args = {"Binary": (vr_array, n, sizes, values, n),
                "Clock": (vr_array, n, values)}.get(kind, (vr_array, n, values, n))
        if instance is None:
            return self.null_instance(function, *args)
        served = DISCRETE_TYPES.get(kind, "none")   # (no variable has type "none")
        model = self.model
        valid = not (null_arrays and n) and all(model.type_of.get(vr) == served for vr in vrs)
        if function.startswith("fmi3Set") and n:
            valid = valid and instance.snapshot.mode in (INSTANTIATED, INITIALIZATION) \
                and all(model.discrete_allowed(model.name_of[vr], value) for vr in vrs)
        status = self.checked(instance, function, {OK} if valid else {ERROR}, *args)
        if status != OK:
            return
        for i, vr in enumerate(vrs):
            name = model.name_of[vr]
            if function.startswith("fmi3Set"):
                instance.snapshot.values[name] = model.discrete_stored(name, value)
            else:
                assert int(values[i]) == instance.snapshot.values[name], \
                    f"{function}({name}) = {values[i]}, set {instance.snapshot.values[name]}"

    # -- co-simulation -------------------------------------------------------------------------

    @arguments(slot_index=slot, offset=point_offsets, h=step_sizes, no_set_prior=st.booleans(),
               null_out=null_outs)
    def do_step(self, slot_index, offset, h, no_set_prior, null_out=None):
        instance = self.pick(slot_index)
        time = instance.snapshot.time if instance else 0.0
        point = communication_point(offset, time)
        flags = [c_bool(True) for _ in range(3)]   # eventHandlingNeeded, terminate, earlyReturn
        last = c_double(math.nan)
        outs = [byref(f) for f in flags] + [byref(last)]
        if null_out is not None:
            outs[null_out] = None
        if instance is None:
            return self.null_instance("fmi3DoStep", point, h, no_set_prior, *outs)
        valid = step_valid(point, h, time) and null_out is None
        importer = instance.intermediate
        refused_inside = importer is not None and importer.kind != "set"
        calls, stepping = importer.calls if importer else 0, instance.snapshot.mode == STEP
        status = self.checked(instance, "fmi3DoStep",
                              {OK, WARNING, DISCARD} if valid and not refused_inside else {ERROR},
                              point, h, no_set_prior, *outs)
        if importer is not None and stepping and valid:
            assert importer.calls > calls, "doStep did not call the intermediateUpdate callback"
            self.stats.outcomes[f"fmi3DoStep with intermediate update {importer.kind} "
                                f"{STATUS_NAMES[status]}"] += 1
        if status == ERROR:
            return
        if importer is not None:   # (the values the callback set last remain)
            instance.snapshot.values.update(self.model.intermediate)
        assert not any(f.value for f in flags), \
            "doStep asked for event handling or to terminate, or returned early"
        if status == DISCARD:
            assert point <= last.value <= point + h, f"last successful time {last.value}"
        else:
            assert last.value == point + h, f"last successful time {last.value}, not {point + h}"
        instance.snapshot.time = last.value

    @rule(slot_index=slot, steps=step_counts, data=st.data(), then=then_actions)
    def run_steps_rule(self, slot_index, steps, data, then):
        self.run_steps(slot_index, steps, data.draw(self.model.step_values), then)

    def run_steps(self, slot_index, steps, inputs, then):
        """A stretch of ordinary 1 ms steps with constant inputs (the values of the model's
        step_inputs; the plant: a force too large for it makes the solver give up,
        fmi3Discard), then maybe terminate; out of Step Mode, the first step is refused."""
        instance = self.pick(slot_index)
        if instance is None:
            return
        if instance.snapshot.mode == STEP and inputs and self.set_float64_values(
                instance, list(self.model.step_inputs), list(inputs)) != OK:
            return
        for _ in range(steps):
            self.do_step(slot_index, "match", 1e-3, True)
            if instance.snapshot.mode != STEP:
                break
        if then == "terminate":
            self.terminate(slot_index)


    # -- model exchange ------------------------------------------------------------------------

    @arguments(slot_index=slot, function=st.sampled_from(("fmi3EnterEventMode",
                                                     "fmi3EnterContinuousTimeMode",
                                                     "fmi3EvaluateDiscreteStates")))
    def mode_change(self, slot_index, function):
        next_mode = {"fmi3EnterEventMode": EVENT, "fmi3EnterContinuousTimeMode": CONTINUOUS_TIME}
        if self.simple_call(slot_index, function, {OK}) == OK and function in next_mode:
            self.pick(slot_index).snapshot.mode = next_mode[function]

    @arguments(slot_index=slot, null_out=st.sampled_from((None,) * 9 + (0, 1, 2, 3, 4, 5)))
    def update_discrete_states(self, slot_index, null_out=None):
        instance = self.pick(slot_index)
        flags = [c_bool(True) for _ in range(5)]
        next_time = c_double(math.nan)
        outs = [byref(f) for f in flags] + [byref(next_time)]
        if null_out is not None:
            outs[null_out] = None
        if instance is None:
            return self.null_instance("fmi3UpdateDiscreteStates", *outs)
        if self.checked(instance, "fmi3UpdateDiscreteStates",
                        {OK} if null_out is None else {ERROR}, *outs) == OK:
            need_update, terminate, nominals_changed, _, next_time_defined = (
                f.value for f in flags)
            assert not (need_update or terminate or nominals_changed or next_time_defined), \
                "no discrete states, no time events, nominals fixed"

    @arguments(slot_index=slot, dt=st.sampled_from((1e-4, 1e-4, 1e-3, 0.0, -1e-3, 1e6, math.nan,
                                               math.inf)))
    def set_time(self, slot_index, dt):
        instance = self.pick(slot_index)
        time = (instance.snapshot.time if instance else 0.0) + dt
        if instance is None:
            return self.null_instance("fmi3SetTime", time)
        if self.checked(instance, "fmi3SetTime", {OK} if math.isfinite(time) else {ERROR},
                        time) == OK:
            instance.snapshot.time = time

    @arguments(slot_index=slot, function=st.sampled_from(sorted(ME_ARRAYS)), size_off=sizes_off,
               null_array=st.sampled_from((False,) * 7 + (True,)))
    def get_me_array(self, slot_index, function, size_off, null_array):
        """The evaluation of the model equations; returns the values if OK."""
        instance = self.pick(slot_index)
        size = getattr(self.model, ME_ARRAYS[function])
        n = max(0, size + size_off)
        values = (c_double * max(1, n))(*[math.nan] * max(1, n))
        array = None if null_array else values
        if instance is None:
            return self.null_instance(function, array, n)
        valid = n == size and not null_array
        allowed = {OK, DISCARD} if function == "fmi3GetContinuousStateDerivatives" else {OK}
        if self.checked(instance, function, allowed if valid else {ERROR}, array, n) != OK:
            return None
        result = list(values)[:n]
        assert all(math.isfinite(x) for x in result), f"{function}: {result}"
        if function == "fmi3GetNominalsOfContinuousStates":
            assert all(x > 0 for x in result), f"nominals {result}"
        if function == "fmi3GetContinuousStates" and instance.snapshot.mode == INITIALIZATION:
            assert result == [instance.snapshot.values[f"{name}_start"]
                              for name in self.model.state_outputs]
        return result

    @arguments(slot_index=slot, which=st.sampled_from(("fmi3GetNumberOfContinuousStates",
                                                  "fmi3GetNumberOfEventIndicators")),
               null_pointer=st.sampled_from((False,) * 5 + (True,)))
    def get_number(self, slot_index, which, null_pointer):
        instance = self.pick(slot_index)
        n = c_size_t(999)
        pointer = None if null_pointer else byref(n)
        if instance is None:
            return self.null_instance(which, pointer)
        if self.checked(instance, which, {ERROR} if null_pointer else {OK}, pointer) == OK:
            assert n.value == (self.model.n_states if which.endswith("States")
                               else self.model.n_indicators)

    @arguments(slot_index=slot, kind=st.sampled_from(("same", "same", "moved", "nan", "inf",
                                                      "short", "null")))
    def set_continuous_states(self, slot_index, kind):
        instance = self.pick(slot_index)
        n_states = self.model.n_states
        x = [instance.snapshot.values[f"{name}_start"] for name in self.model.state_outputs] \
            if instance else [0.0] * n_states
        x = [v * 1.001 + 1e-6 for v in x] if kind == "moved" else x
        x = x + [0.0] * (2 - len(x))   # (a model with fewer states: refused in any case)
        x[1] = {"nan": math.nan, "inf": math.inf}.get(kind, x[1])
        n = max(0, n_states - (kind == "short"))
        array = None if kind == "null" else (c_double * len(x))(*x)
        if instance is None:
            return self.null_instance("fmi3SetContinuousStates", array, n)
        self.set_states(instance, array, n, kind in ("same", "moved"))

    def set_states(self, instance, array, n: int, valid: bool) -> int:
        return self.checked(instance, "fmi3SetContinuousStates", {OK} if valid else {ERROR},
                            array, n)

    @arguments(slot_index=slot, no_set_prior=st.booleans(),
               null_out=st.sampled_from((None,) * 7 + (0, 1)))
    def completed_integrator_step(self, slot_index, no_set_prior, null_out=None):
        instance = self.pick(slot_index)
        flags = [c_bool(True), c_bool(True)]   # enterEventMode, terminateSimulation
        outs = [byref(f) for f in flags]
        if null_out is not None:
            outs[null_out] = None
        if instance is None:
            return self.null_instance("fmi3CompletedIntegratorStep", no_set_prior, *outs)
        if self.checked(instance, "fmi3CompletedIntegratorStep",
                        {OK, WARNING} if null_out is None else {ERROR}, no_set_prior,
                        *outs) != ERROR:
            assert not any(f.value for f in flags), "no step events, never asks to terminate"

    @rule(slot_index=slot, steps=step_counts, data=st.data(),
          h=st.sampled_from((1e-6, 1e-6, 1e-5, 1e-3)), event=st.booleans(), then=then_actions)
    def integrate_rule(self, slot_index, steps, data, h, event, then):
        self.integrate(slot_index, steps, data.draw(self.model.step_values), h, event, then)

    def integrate(self, slot_index, steps, inputs, h, event, then):
        """What a model exchange importer does: from Event Mode into Continuous-Time Mode, steps
        of explicit Euler (states, derivatives, time, states, completed step; a step whose
        derivatives are discarded ends the stretch), maybe an event, maybe terminate; out of
        these modes, entering Continuous-Time Mode is refused."""
        instance = self.pick(slot_index)
        if instance is None or not instance.model_exchange:
            return
        if instance.snapshot.mode not in (EVENT, CONTINUOUS_TIME):
            return self.mode_change(slot_index, "fmi3EnterContinuousTimeMode")
        if instance.snapshot.mode == EVENT:
            self.update_discrete_states(slot_index)
            self.mode_change(slot_index, "fmi3EnterContinuousTimeMode")
        if self.set_float64_values(instance, list(self.model.step_inputs), list(inputs)) != OK:
            return
        for _ in range(steps):
            x = self.get_me_array(slot_index, "fmi3GetContinuousStates", 0, False)
            dx = self.get_me_array(slot_index, "fmi3GetContinuousStateDerivatives", 0, False)
            if x is None or dx is None:
                break
            self.set_time(slot_index, h)
            moved = [a + h * b for a, b in zip(x, dx)]
            if self.set_states(instance, (c_double * len(moved))(*moved), len(moved),
                               all(math.isfinite(v) for v in moved)) != OK:
                break
            self.completed_integrator_step(slot_index, True)
            if instance.snapshot.mode != CONTINUOUS_TIME:
                break
        if event:
            self.mode_change(slot_index, "fmi3EnterEventMode")
            self.update_discrete_states(slot_index)
            self.mode_change(slot_index, "fmi3EnterContinuousTimeMode")
        if then == "terminate":
            self.terminate(slot_index)

    def advance(self, slot_index: int, steps: int) -> None:
        """Steps of either interface (for state_round_trip)."""
        instance = self.pick(slot_index)
        if instance is not None and instance.model_exchange:
            self.integrate(slot_index, steps, self.model.round_trip, 1e-6, False, "continue")
        else:
            self.run_steps(slot_index, steps, self.model.round_trip, "continue")


# Hypothesis seeds a state machine's sequences from its class's source: one class per interface,
# so that the two runs draw different sequences.
class CoSimulationFirst(Fmi3AllCalls):
    first_model_exchange = False


class ModelExchangeFirst(Fmi3AllCalls):
    first_model_exchange = True


def bound_fmi3_machine(library, model: FuzzModel, model_exchange: bool):
    """The machine whose first instance is of that interface, bound to the model's FMI 3.0
    library (fmi3_state_machine.opened_fmi3_library), with fresh statistics."""
    lib, token, _ = library
    Fmi3AllCalls.lib, Fmi3AllCalls.token, Fmi3AllCalls.model = lib, token.encode(), model
    Fmi3AllCalls.stats = Statistics()
    return ModelExchangeFirst if model_exchange else CoSimulationFirst
