"""Property-based test of the FMI 3.0 C API of the FMUs of the generic FMI layer: random
sequences of FMI 3.0 calls, good and bad arguments, each checked against the model of the FMI 3.0
state machine in fmi3_state_machine.py (calls in fmi3_calls.py and fmi3_fmu_states.py), for each
model of fuzz_common.FUZZ_MODELS: for the plant one run whose first instance of every sequence is
for co-simulation and one for model exchange (either may instantiate a second instance of either
interface); for the controller and the scenario signals, which offer co-simulation only, a
co-simulation run (their model exchange instantiations must be refused).

The budget is fixed: for the plant HYDROCYL_FUZZ_SEQUENCES sequences (default 100) per run, for
the others their FMI 2.0 budgets (test_fmu_fuzz.py), of up to HYDROCYL_FUZZ_STEPS calls (default
40); HYDROCYL_FUZZ_FMU3, HYDROCYL_FUZZ_CONTROLLER_FMU3 and HYDROCYL_FUZZ_SCENARIO_FMU3 select the
FMUs (ci/fuzz.sh: the ASan+UBSan builds); the numbers go to HYDROCYL_FUZZ3_SUMMARY (default
build/fmu3-fuzz-summary.json, one entry per run) and stdout. The sequences are the same in every
run, alone or after any other tests (tests/fmu/test_fmu_fuzz_determinism.py); what they reach is
reported, not asserted.
"""
from __future__ import annotations

from functools import cache

import pytest
from hypothesis import settings
from hypothesis.stateful import run_state_machine_as_test

from fmi3_calls import bound_fmi3_machine
from fmi3_library import SIGNATURES
from fmi3_state_machine import ALL_STATES, SUMMARY, opened_fmi3_library
from fuzz_common import (FUZZ_MODELS, FUZZ_SETTINGS, PLANT_FUZZ, sequences, summary_of,
                         violation_of, write_summary)

INTERFACES = {"co-simulation": False, "model-exchange": True}
RUNS = [(model, interface) for model in FUZZ_MODELS for interface in INTERFACES
        if model.model_exchange or not INTERFACES[interface]]


@cache
def library_of(model):
    """The model's FMI 3.0 library (opened_fmi3_library), once per process."""
    return opened_fmi3_library(model)


@pytest.mark.parametrize("model, interface", RUNS, ids=[f"{m!r}-{i}" for m, i in RUNS])
def test_random_fmi3_call_sequences_keep_the_state_machine(model, interface,
                                                            without_local_constants):
    library = library_of(model)
    machine = bound_fmi3_machine(library, model, INTERFACES[interface])
    budget = sequences(100) if model is PLANT_FUZZ else model.sequences
    violation = None
    try:
        run_state_machine_as_test(machine, settings=settings(FUZZ_SETTINGS, max_examples=budget))
    except Exception as error:
        violation = violation_of(error)
        raise
    finally:
        write_summary(summary_of(machine.stats, fmu=library[2], all_states=ALL_STATES,
                                 functions=SIGNATURES, violation=violation),
                      SUMMARY, f"FMI 3.0 fuzz, {model.identifier}, {interface}",
                      key=f"{model.identifier} {interface}")
