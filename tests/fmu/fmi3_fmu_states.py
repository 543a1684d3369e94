"""The FMU-state calls of the FMI 3.0 fuzz (get, set, free, serialize, deserialize, with good
and bad states, buffers and damaged serialized bytes), checked against the model of
fmi3_state_machine.py. The FMU mallocs its states, so an address it freed may come back as a new
state: a freed state is never passed again (the FMI 2.0 fuzz, whose FMU allocates through the
importer's callbacks, does pass them)."""
from __future__ import annotations

import ctypes
from ctypes import byref, c_size_t, c_void_p
from dataclasses import dataclass

from hypothesis import strategies as st
from hypothesis.stateful import rule

from fmi3_state_machine import Fmi3Calls, Instance
from fuzz_common import (ERROR, OK, Snapshot, arguments, damaged, damages, serial_sizes, slot,
                         step_counts)

SERIAL_MAGIC = b"fmi3FMU\0"   # how this FMU's serialized states begin
state_refs = st.sampled_from(("null", "own", "own", "own", "foreign", "magic", "other_instance"))


@dataclass
class Blob:
    data: bytes
    snapshot: Snapshot | None   # None: not a valid serialized state


class FmuStateCalls(Fmi3Calls):

    def state_pointer(self, instance: Instance, ref: str, index: int) -> tuple[int | None, bool]:
        """An FMU state argument of kind ref, and whether it is one of instance's live states."""
        if ref == "latest" and self.latest_state in instance.states:
            return self.latest_state, True
        if ref == "own" and instance.states:
            return list(instance.states)[index % len(instance.states)], True
        if ref == "other_instance":
            for other in self.instances:
                if other is not None and other is not instance and other.states:
                    return list(other.states)[index % len(other.states)], False
        if ref in ("foreign", "magic"):   # memory that is no FMU state (the magic one starts
            buffer = ctypes.create_string_buffer(   # like a serialized state and is too short)
                SERIAL_MAGIC if ref == "magic" else b"", 16)
            self.foreign.append(buffer)
            return ctypes.addressof(buffer), False
        return None, False

    @arguments(slot_index=slot, into=st.sampled_from(("new", "new", "new", "own", "foreign",
                                                      "magic", "null_pointer")),
               index=st.integers(0, 3))
    def get_state(self, slot_index, into, index):
        instance = self.pick(slot_index)
        target = c_void_p(None)
        if instance is None:
            return self.null_instance("fmi3GetFMUState", byref(target))
        live = into != "null_pointer"
        if into not in ("new", "null_pointer"):
            target.value, live = self.state_pointer(instance, into, index)
            live = live or target.value is None   # (NULL: a new state)
        snapshot = instance.snapshot.copy()
        status = self.checked(instance, "fmi3GetFMUState", {OK} if live else {ERROR},
                              None if into == "null_pointer" else byref(target))
        if status == OK:
            assert target.value, "fmi3GetFMUState returned OK and no state"
            instance.states[target.value] = snapshot
            self.latest_state = target.value

    @arguments(slot_index=slot, ref=state_refs, index=st.integers(0, 3))
    def set_state(self, slot_index, ref, index):
        instance = self.pick(slot_index)
        if instance is None:
            return self.null_instance("fmi3SetFMUState", None)
        address, live = self.state_pointer(instance, ref, index)
        if self.checked(instance, "fmi3SetFMUState", {OK} if live else {ERROR}, address) == OK:
            instance.snapshot = instance.states[address].copy()

    @arguments(slot_index=slot, ref=st.sampled_from(("null", "own", "own", "foreign", "magic",
                                                "other_instance", "null_pointer")),
               index=st.integers(0, 3))
    def free_state(self, slot_index, ref, index):
        instance = self.pick(slot_index)
        if instance is None:
            return self.null_instance("fmi3FreeFMUState", None)
        address, live = (None, False) if ref == "null_pointer" else \
            self.state_pointer(instance, ref, index)
        target = c_void_p(address)
        valid = live or (ref != "null_pointer" and address is None)
        status = self.checked(instance, "fmi3FreeFMUState", {OK} if valid else {ERROR},
                              None if ref == "null_pointer" else byref(target))
        if status == OK and live:
            assert target.value is None, "fmi3FreeFMUState did not set the state to NULL"
            del instance.states[address]

    @arguments(slot_index=slot, ref=state_refs, index=st.integers(0, 3), size=serial_sizes,
               null_buffer=st.booleans(), null_size=st.booleans())
    def serialize(self, slot_index, ref, index, size, null_buffer, null_size):
        instance = self.pick(slot_index)
        needed = c_size_t(0)
        if instance is None:
            return self.null_instance("fmi3SerializedFMUStateSize", None, byref(needed))
        address, live = self.state_pointer(instance, ref, index)
        if self.checked(instance, "fmi3SerializedFMUStateSize",
                        {OK} if live and not null_size else {ERROR}, address,
                        None if null_size else byref(needed)) != OK:
            return
        n = {"exact": needed.value, "short": needed.value - 1, "long": needed.value + 64,
             "zero": 0}[size]
        buffer = (ctypes.c_char * max(1, n))()
        valid = live and not null_buffer and n >= needed.value
        if self.checked(instance, "fmi3SerializeFMUState", {OK} if valid else {ERROR}, address,
                        None if null_buffer else buffer, n) == OK:
            self.blobs.append(Blob(bytes(buffer)[:needed.value], instance.states[address].copy()))

    @arguments(slot_index=slot, index=st.integers(0, 7), damage=damages,
               position=st.integers(0, 10**6),
               into=st.sampled_from(("new", "new", "own", "foreign", "null_pointer")))
    def deserialize(self, slot_index, index, damage, position, into):
        """A serialized state (maybe damaged) into a new state or one to overwrite; valid only
        intact and for a state-machine state of the instance's interface."""
        instance = self.pick(slot_index)
        if instance is None:
            return self.null_instance("fmi3DeserializeFMUState", b"x", 1, None)
        blob = self.blobs[index % len(self.blobs)] if self.blobs else Blob(bytes(200), None)
        data, intact = damaged(blob.data, damage, position)
        snapshot = blob.snapshot if intact else None
        buffer = None if damage == "null" else (ctypes.c_char * max(1, len(data))).from_buffer_copy(
            data + b"\0" * (len(data) == 0))
        target = c_void_p(None)
        live_target = False
        if into in ("own", "foreign"):
            target.value, live_target = self.state_pointer(instance, into, index)
        valid = (snapshot is not None and damage != "null" and into != "null_pointer"
                 and snapshot.mode in instance.states_of_interface()
                 and (live_target or target.value is None))
        status = self.checked(instance, "fmi3DeserializeFMUState", {OK} if valid else {ERROR},
                              buffer, len(data), None if into == "null_pointer" else byref(target))
        if status == OK:
            instance.states[target.value] = snapshot.copy()
            self.latest_state = target.value

    @rule(slot_index=slot, size=serial_sizes, damage=damages, position=st.integers(0, 10**6),
          steps=step_counts, free=st.booleans())
    def state_round_trip(self, slot_index, size, damage, position, steps, free):
        """What an importer does with FMU states: store one, serialize it, deserialize the
        (maybe damaged) bytes, step on, restore, maybe free."""
        self.get_state(slot_index, "new", 0)
        self.serialize(slot_index, "latest", 0, size, False, False)
        self.deserialize(slot_index, -1, damage, position, "new")
        self.advance(slot_index, steps)
        self.set_state(slot_index, "latest", 0)
        if free:
            self.free_state(slot_index, "latest", 0)
