"""The call-sequence tests' fixtures (the plant FMU's library, the state machine bound to it,
Hypothesis without the literals of loaded modules), from fmi2_state_machine.py and
fuzz_common.py."""
from fmi2_state_machine import library, machine
from fuzz_common import without_local_constants

__all__ = ["library", "machine", "without_local_constants"]
