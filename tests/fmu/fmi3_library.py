"""The FMI 3.0 FMU's bare library through ctypes, for tests/fmu/test_fmu3.py and the FMI 3.0
fuzz (fmi3_state_machine.py): the FMU as the build makes it, every function it exports with its
ctypes signature, the callbacks' types, and an importer's intermediateUpdate callback."""
from __future__ import annotations

import ctypes
import math
import shutil
import tempfile
import zipfile
from ctypes import (CFUNCTYPE, POINTER, c_bool, c_char_p, c_double, c_int, c_size_t, c_uint32,
                    c_void_p)
from functools import cache
from pathlib import Path

from hydrocyl.fmu.fmi3 import DEFAULT_FMU3, PLATFORM, build_fmu3
from hydrocyl.paths import PLANT_IDENTIFIER

LOG = CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)   # fmi3LogMessageCallback
# fmi3IntermediateUpdateCallback
INTERMEDIATE_UPDATE = CFUNCTYPE(None, c_void_p, c_double, c_bool, c_bool, c_bool, c_bool,
                                POINTER(c_bool), POINTER(c_double))
_P, _B, _N, _VR = c_void_p, c_bool, c_size_t, c_uint32
OTHER_TYPES = ("Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
               "UInt64", "Boolean", "String")
# the functions of the FMU's model description's interfaces it declares it does not offer
# (they return fmi3Error in every state), with their signatures
NOT_OFFERED = {
    "fmi3EnterConfigurationMode": [_P], "fmi3ExitConfigurationMode": [_P],
    "fmi3EnterStepMode": [_P],
    "fmi3GetNumberOfVariableDependencies": [_P, _VR, _P],
    "fmi3GetVariableDependencies": [_P, _VR, _P, _P, _P, _P, _N],
    "fmi3GetDirectionalDerivative": [_P, _P, _N, _P, _N, _P, _N, _P, _N],
    "fmi3GetAdjointDerivative": [_P, _P, _N, _P, _N, _P, _N, _P, _N],
    "fmi3GetIntervalDecimal": [_P, _P, _N, _P, _P],
    "fmi3GetIntervalFraction": [_P, _P, _N, _P, _P, _P],
    "fmi3GetShiftDecimal": [_P, _P, _N, _P], "fmi3GetShiftFraction": [_P, _P, _N, _P, _P],
    "fmi3SetIntervalDecimal": [_P, _P, _N, _P], "fmi3SetIntervalFraction": [_P, _P, _N, _P, _P],
    "fmi3SetShiftDecimal": [_P, _P, _N, _P], "fmi3SetShiftFraction": [_P, _P, _N, _P, _P],
    "fmi3ActivateModelPartition": [_P, _VR, c_double],
    "fmi3GetOutputDerivatives": [_P, _P, _N, _P, _P, _N],
}
SIGNATURES = {
    "fmi3GetVersion": (c_char_p, []),
    "fmi3SetDebugLogging": (c_int, [_P, _B, _N, _P]),
    "fmi3InstantiateModelExchange": (_P, [c_char_p, c_char_p, c_char_p, _B, _B, _P, LOG]),
    # (intermediateUpdate: a pointer, NULL or a callback cast to it)
    "fmi3InstantiateCoSimulation": (_P, [c_char_p, c_char_p, c_char_p, _B, _B, _B, _B, _P, _N,
                                         _P, LOG, INTERMEDIATE_UPDATE]),
    "fmi3InstantiateScheduledExecution": (_P, [c_char_p, c_char_p, c_char_p, _B, _B, _P, LOG,
                                               _P, _P, _P]),
    "fmi3FreeInstance": (None, [_P]),
    "fmi3EnterInitializationMode": (c_int, [_P, _B, c_double, c_double, _B, c_double]),
    **{name: (c_int, [_P]) for name in (
        "fmi3ExitInitializationMode", "fmi3EnterEventMode", "fmi3Terminate", "fmi3Reset",
        "fmi3EnterContinuousTimeMode", "fmi3EvaluateDiscreteStates")},
    **{f"fmi3{io}{t}": (c_int, [_P, _P, _N, _P, _N])
       for io in ("Get", "Set") for t in ("Float64",) + OTHER_TYPES},
    "fmi3GetBinary": (c_int, [_P, _P, _N, _P, _P, _N]),
    "fmi3SetBinary": (c_int, [_P, _P, _N, _P, _P, _N]),
    "fmi3GetClock": (c_int, [_P, _P, _N, _P]),
    "fmi3SetClock": (c_int, [_P, _P, _N, _P]),
    "fmi3DoStep": (c_int, [_P, c_double, c_double, _B, _P, _P, _P, _P]),
    "fmi3UpdateDiscreteStates": (c_int, [_P, _P, _P, _P, _P, _P, _P]),
    "fmi3CompletedIntegratorStep": (c_int, [_P, _B, _P, _P]),
    "fmi3SetTime": (c_int, [_P, c_double]),
    **{name: (c_int, [_P, _P, _N]) for name in (
        "fmi3SetContinuousStates", "fmi3GetContinuousStates",
        "fmi3GetContinuousStateDerivatives", "fmi3GetEventIndicators",
        "fmi3GetNominalsOfContinuousStates")},
    "fmi3GetNumberOfEventIndicators": (c_int, [_P, _P]),
    "fmi3GetNumberOfContinuousStates": (c_int, [_P, _P]),
    "fmi3GetFMUState": (c_int, [_P, _P]),
    "fmi3SetFMUState": (c_int, [_P, _P]),
    "fmi3FreeFMUState": (c_int, [_P, _P]),
    "fmi3SerializedFMUStateSize": (c_int, [_P, _P, _P]),
    "fmi3SerializeFMUState": (c_int, [_P, _P, _P, _N]),
    "fmi3DeserializeFMUState": (c_int, [_P, _P, _N, _P]),
    **{name: (c_int, argtypes) for name, argtypes in NOT_OFFERED.items()},
}


@cache
def fmu3_path() -> Path:
    """The FMI 3.0 FMU as `hydrocyl build-fmu` builds it (skipped when up to date)."""
    build_fmu3(DEFAULT_FMU3)
    return DEFAULT_FMU3


def load_fmi3_library(fmu: Path, identifier: str = PLANT_IDENTIFIER) -> ctypes.CDLL:
    """The binary for this platform of the FMU (of the model ``identifier``), every function's
    signature set."""
    directory = tempfile.mkdtemp(prefix="hydrocyl-fmu3-")
    try:
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(directory)
        loaded = ctypes.CDLL(str(Path(directory) / "binaries" / PLATFORM / f"{identifier}.so"))
    finally:
        shutil.rmtree(directory, ignore_errors=True)   # (the loaded library stays mapped)
    for name, (restype, argtypes) in SIGNATURES.items():
        function = getattr(loaded, name)
        function.restype, function.argtypes = restype, argtypes
    return loaded


class IntermediateImporter:
    """An importer's intermediateUpdate callback that does one thing at every call: "set" sets
    the inputs to ``inputs`` (value reference -> value); the other kinds make a call the FMU must
    refuse in Intermediate Update Mode: "nan" an input that is not finite, "parameter" a
    parameter (not among the requiredIntermediateVariables), "get" fmi3GetFloat64. ``handle``
    is set once the instance exists; ``calls`` counts the callbacks."""

    KINDS = ("set", "nan", "parameter", "get")

    def __init__(self, lib: ctypes.CDLL, kind: str, inputs: dict[int, float], parameter: int):
        self.lib, self.kind, self.inputs, self.parameter = lib, kind, inputs, parameter
        self.handle = None
        self.calls = 0
        self.callback = INTERMEDIATE_UPDATE(self._update)

    def _update(self, environment, time, set_requested, get_allowed, step_finished,
                can_return_early, early_return_requested, early_return_time):
        self.calls += 1
        vrs = {"parameter": [self.parameter]}.get(self.kind, list(self.inputs))
        values = {"nan": [math.nan] * len(vrs), "parameter": [1.0]}.get(
            self.kind, list(self.inputs.values()))
        refs, numbers = (c_uint32 * len(vrs))(*vrs), (c_double * len(vrs))(*values)
        if self.kind == "get":
            self.lib.fmi3GetFloat64(self.handle, refs, len(vrs), numbers, len(vrs))
        else:
            self.lib.fmi3SetFloat64(self.handle, refs, len(vrs), numbers, len(vrs))
