"""Property-based test of the plant FMU's C API: random sequences of FMI 2.0 calls, good and bad
arguments, each checked against the model of the FMI 2.0 co-simulation state machine in
fmi2_state_machine.py.

The budget is fixed: HYDROCYL_FUZZ_SEQUENCES sequences (default 300) of up to
HYDROCYL_FUZZ_STEPS calls; HYDROCYL_FUZZ_FMU selects the FMU (ci/fuzz.sh: the ASan+UBSan build);
the numbers go to HYDROCYL_FUZZ_SUMMARY (default build/fmu-fuzz-summary.json) and stdout. The
sequences are the same in every run, alone or after any other tests (checked by
tests/fmu/test_fmu_fuzz_determinism.py); what they reach is reported, not asserted: the outcomes
that must be reached have fixed sequences in tests/fmu/test_fmu_call_sequences.py.
"""
from __future__ import annotations

from hypothesis.stateful import run_state_machine_as_test

from fmi2_state_machine import ALL_STATES, SUMMARY
from fuzz_common import FUZZ_SETTINGS, summary_of, violation_of, write_summary
from support import SIGNATURES


def test_random_fmi_call_sequences_keep_the_state_machine(library, machine,
                                                           without_local_constants):
    """The random sequences check every call; what they reached is reported (summary file and
    stdout), not asserted: the outcomes that must be reached have their own sequences in
    tests/fmu/test_fmu_call_sequences.py."""
    violation = None
    try:
        run_state_machine_as_test(machine, settings=FUZZ_SETTINGS)
    except Exception as error:
        violation = violation_of(error)
        raise
    finally:
        write_summary(summary_of(machine.stats, fmu=library[2], all_states=ALL_STATES,
                                 functions=SIGNATURES, violation=violation), SUMMARY, "FMU fuzz")
