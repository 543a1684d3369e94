"""The call-sequence tests' fixtures (the FMU's library, the state machine bound to it, Hypothesis
without the literals of loaded modules), from fmi2_state_machine.py, fmi3_calls.py,
fmi3_state_machine.py and fuzz_common.py."""
from fmi2_state_machine import library, machine
from fmi3_calls import fmi3_machine
from fmi3_state_machine import fmi3_library
from fuzz_common import without_local_constants

__all__ = ["library", "machine", "fmi3_library", "fmi3_machine", "without_local_constants"]
