"""Property-based test of the C API of the FMUs of the generic FMI layer: random sequences of
FMI 2.0 calls, good and bad arguments, each checked against the model of the FMI 2.0
co-simulation state machine in fmi2_state_machine.py, for each model of fuzz_common.FUZZ_MODELS
(the plant, the adaptive controller, the scenario signals): several instances, FMU states got,
set, freed, serialized and deserialized (damaged too), log categories, bad arguments.

The budget is fixed: for the plant HYDROCYL_FUZZ_SEQUENCES sequences (default 300), for the
controller HYDROCYL_FUZZ_CONTROLLER_SEQUENCES and for the scenario signals
HYDROCYL_FUZZ_SCENARIO_SEQUENCES (default 40 each), of up to HYDROCYL_FUZZ_STEPS calls;
HYDROCYL_FUZZ_FMU, HYDROCYL_FUZZ_CONTROLLER_FMU and HYDROCYL_FUZZ_SCENARIO_FMU select the FMUs
(ci/fuzz.sh: the ASan+UBSan builds); the numbers go to HYDROCYL_FUZZ_SUMMARY (default
build/fmu-fuzz-summary.json, an entry per model) and stdout. The sequences are the same in every
run, alone or after any other tests (checked by tests/fmu/test_fmu_fuzz_determinism.py); what
they reach is reported, not asserted: the outcomes that must be reached have fixed sequences in
tests/fmu/test_fmu_call_sequences.py.
"""
from __future__ import annotations

import pytest
from hypothesis import settings
from hypothesis.stateful import run_state_machine_as_test

from fmi2_state_machine import ALL_STATES, SUMMARY, bound_machine, opened_library
from fuzz_common import FUZZ_MODELS, FUZZ_SETTINGS, summary_of, violation_of, write_summary
from support import SIGNATURES


@pytest.fixture(scope="module", params=FUZZ_MODELS, ids=repr)
def model_library(request):
    """A model of FUZZ_MODELS and its library (opened_library)."""
    for library in opened_library(request.param):
        yield request.param, library


def test_random_fmi_call_sequences_keep_the_state_machine(model_library,
                                                           without_local_constants):
    """The random sequences check every call; what they reached is reported (summary file and
    stdout), not asserted: the outcomes that must be reached have their own sequences in
    tests/fmu/test_fmu_call_sequences.py."""
    model, library = model_library
    machine = bound_machine(library, model)
    violation = None
    try:
        run_state_machine_as_test(machine, settings=settings(FUZZ_SETTINGS,
                                                             max_examples=model.sequences))
    except Exception as error:
        violation = violation_of(error)
        raise
    finally:
        write_summary(summary_of(machine.stats, fmu=library[2], all_states=ALL_STATES,
                                 functions=SIGNATURES, violation=violation), SUMMARY,
                      f"FMU fuzz, {model.identifier}", key=model.identifier)
