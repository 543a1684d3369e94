"""Property-based test of the FMI 3.0 FMU's C API: random sequences of FMI 3.0 calls, good and
bad arguments, each checked against the model of the FMI 3.0 state machine in
fmi3_state_machine.py (calls in fmi3_calls.py and fmi3_fmu_states.py): one run whose first
instance of every sequence is for co-simulation, one for model exchange (either may instantiate a
second instance of either interface).

The budget is fixed: HYDROCYL_FUZZ_SEQUENCES sequences (default 100) of up to
HYDROCYL_FUZZ_STEPS calls (default 40), for each run; HYDROCYL_FUZZ_FMU3 selects the FMU
(ci/fuzz.sh: the ASan+UBSan build); the numbers go to HYDROCYL_FUZZ3_SUMMARY (default
build/fmu3-fuzz-summary.json, one entry per run) and stdout. The sequences are the same in every
run, alone or after any other tests (tests/fmu/test_fmu_fuzz_determinism.py); what they reach is
reported, not asserted.
"""
from __future__ import annotations

import pytest
from hypothesis import settings
from hypothesis.stateful import run_state_machine_as_test

from fmi3_library import SIGNATURES
from fmi3_state_machine import ALL_STATES, SUMMARY
from fuzz_common import FUZZ_SETTINGS, sequences, summary_of, violation_of, write_summary

INTERFACES = {"co-simulation": False, "model-exchange": True}
FUZZ3_SETTINGS = settings(FUZZ_SETTINGS, max_examples=sequences(100))


@pytest.mark.parametrize("interface", list(INTERFACES))
def test_random_fmi3_call_sequences_keep_the_state_machine(interface, fmi3_library, fmi3_machine,
                                                            without_local_constants):
    machine = fmi3_machine(INTERFACES[interface])
    violation = None
    try:
        run_state_machine_as_test(machine, settings=FUZZ3_SETTINGS)
    except Exception as error:
        violation = violation_of(error)
        raise
    finally:
        write_summary(summary_of(machine.stats, fmu=fmi3_library[2], all_states=ALL_STATES,
                                 functions=SIGNATURES, violation=violation),
                      SUMMARY, f"FMI 3.0 fuzz, {interface}", key=interface)
