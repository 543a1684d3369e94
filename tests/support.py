"""Shared helpers of the tests (no tests here): the plant FMU built once per process, loaded
through fmpy (``Plant``, its logs captured) or as a bare shared library through ctypes
(``load_library``, ``Environment``: callbacks that keep account of every allocation). The one
place tests load the FMU from. Imported as ``support`` (tests/conftest.py puts this folder on the
path)."""
from __future__ import annotations

import atexit
import ctypes
import shutil
import tempfile
from ctypes import CFUNCTYPE, Structure, c_char_p, c_double, c_int, c_size_t, c_void_p
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import fmpy
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       free)

from hydrocyl.cosim.plant import set_parameters
from hydrocyl.fmu.build import build_fmu
from hydrocyl.fmu.fmi3 import build_fmu3
from hydrocyl.models.parameters import output_names
from hydrocyl.fmu.model import CONTROLLER_MODEL, SCENARIO_SIGNALS_MODEL
from hydrocyl.paths import (CONTROLLER_IDENTIFIER, DEFAULT_FMU, PLANT_IDENTIFIER,
                            SCENARIO_SIGNALS_IDENTIFIER, built_fmu)

OUTPUTS = output_names()
OK, WARNING, DISCARD, ERROR = 0, 1, 2, 3
CO_SIMULATION = 1   # fmi2Type


# Every function of the FMI 2.0 common and co-simulation interfaces.
FMI2_CS_FUNCTIONS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger",
    "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
    "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus",
    "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus",
}
# ... and of the model exchange interface
FMI2_ME_FUNCTIONS = {
    "fmi2EnterEventMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep", "fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetDerivatives",
    "fmi2GetEventIndicators", "fmi2GetContinuousStates", "fmi2GetNominalsOfContinuousStates",
}


@cache
def fmu_path() -> Path:
    """The FMU as `hydrocyl build-fmu` builds it (skipped when up to date)."""
    build_fmu(DEFAULT_FMU)
    return DEFAULT_FMU


@cache
def controller_fmu_path(fmi_version: int = 2) -> Path:
    """The controller FMU of ``fmi_version`` as `hydrocyl build-fmu --model
    fmu_src/AdaptiveController` builds it (skipped when up to date), once per process."""
    path = built_fmu(fmi_version, CONTROLLER_IDENTIFIER)
    (build_fmu if fmi_version == 2 else build_fmu3)(path, model=CONTROLLER_MODEL)
    return path


@cache
def scenario_signals_fmu_path(fmi_version: int = 2) -> Path:
    """The scenario-signals FMU (the nominal trajectory and the disturbance) of ``fmi_version``,
    built likewise."""
    path = built_fmu(fmi_version, SCENARIO_SIGNALS_IDENTIFIER)
    (build_fmu if fmi_version == 2 else build_fmu3)(path, model=SCENARIO_SIGNALS_MODEL)
    return path


@cache
def model_description():
    return read_model_description(str(fmu_path()))


@cache
def unzipped() -> str:
    directory = tempfile.mkdtemp(prefix="hydrocyl-fmu-")
    atexit.register(shutil.rmtree, directory, ignore_errors=True)
    return fmpy.extract(str(fmu_path()), unzipdir=directory)


@cache
def value_references() -> dict[str, int]:
    return {v.name: v.valueReference for v in model_description().modelVariables}


class Plant:
    """One FMU instance with its log messages (status, category, text) collected."""

    def __init__(self, logging_on: bool = True, unzip_directory: str | None = None,
                 instance_name: str = "plant"):
        self.messages: list[tuple[int, str, str]] = []
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu = FMU2Slave(guid=model_description().guid,
                             unzipDirectory=unzip_directory or unzipped(),
                             modelIdentifier=PLANT_IDENTIFIER, instanceName=instance_name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)
        self.vr = value_references()
        self.time = 0.0

    def _log(self, environment, instance_name, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def start(self, parameters: dict[str, float] | None = None, tolerance: float | None = None,
              start_time: float = 0.0) -> "Plant":
        self.fmu.setupExperiment(tolerance=tolerance, startTime=start_time)
        self.set(**(parameters or {}))
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.time = start_time
        return self

    def set(self, **values: float) -> None:
        """Set variables by their FMI types (an Enumeration by item name or value)."""
        set_parameters(self.fmu, {v.name: v for v in model_description().modelVariables}, values)

    def get(self, *names: str) -> list[float]:
        return self.fmu.getReal([self.vr[name] for name in names or OUTPUTS])

    def step(self, h: float) -> int:
        """doStep from the current time; returns the FMI status (fmpy raises above WARNING)."""
        try:
            status = self.fmu.fmi2DoStep(self.fmu.component, self.time, h, 1)
        except FMICallException as failure:
            status = failure.status
        self.time += h
        return status

    def free(self) -> None:
        self.fmu.freeInstance()

    def texts(self, category: str | None = None) -> list[str]:
        return [text for _, cat, text in self.messages if category in (None, cat)]


def simulate(parameters: dict[str, float] | None, inputs, times, tolerance=None,
             names=OUTPUTS):
    """Step one instance through the communication points `times` (times[0] is the start);
    `inputs(t)` gives the dict of inputs held over the step starting at t. Returns the outputs
    at every point (a list of lists) and the plant (freed)."""
    plant = Plant().start(parameters, tolerance=tolerance, start_time=times[0])
    rows = [plant.get(*names)]
    for t0, t1 in zip(times[:-1], times[1:]):
        plant.set(**inputs(t0))
        plant.fmu.fmi2DoStep(plant.fmu.component, t0, t1 - t0, 1)
        plant.time = t1
        rows.append(plant.get(*names))
    plant.fmu.terminate()
    plant.free()
    return rows, plant


# ---- the bare shared library through ctypes (fmpy's FMU2Slave raises on errors and hides NULL
# arguments, which the tests of the C code need to pass) ----------------------------------------

LOGGER = CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p)
ALLOCATE = CFUNCTYPE(c_void_p, c_size_t, c_size_t)
FREE = CFUNCTYPE(None, c_void_p)
STEP_FINISHED = CFUNCTYPE(None, c_void_p, c_int)


class Callbacks(Structure):
    """fmi2CallbackFunctions."""
    _fields_ = [("logger", LOGGER), ("allocateMemory", ALLOCATE), ("freeMemory", FREE),
                ("stepFinished", STEP_FINISHED), ("componentEnvironment", c_void_p)]


_P = c_void_p
SIGNATURES = {
    "fmi2GetTypesPlatform": (c_char_p, []),
    "fmi2GetVersion": (c_char_p, []),
    "fmi2SetDebugLogging": (c_int, [_P, c_int, c_size_t, _P]),
    "fmi2Instantiate": (_P, [c_char_p, c_int, c_char_p, c_char_p, _P, c_int, c_int]),
    "fmi2FreeInstance": (None, [_P]),
    "fmi2SetupExperiment": (c_int, [_P, c_int, c_double, c_double, c_int, c_double]),
    "fmi2EnterInitializationMode": (c_int, [_P]),
    "fmi2ExitInitializationMode": (c_int, [_P]),
    "fmi2Terminate": (c_int, [_P]),
    "fmi2Reset": (c_int, [_P]),
    **{f"fmi2{io}{t}": (c_int, [_P, _P, c_size_t, _P])
       for io in ("Get", "Set") for t in ("Real", "Integer", "Boolean", "String")},
    "fmi2GetFMUstate": (c_int, [_P, _P]),
    "fmi2SetFMUstate": (c_int, [_P, _P]),
    "fmi2FreeFMUstate": (c_int, [_P, _P]),
    "fmi2SerializedFMUstateSize": (c_int, [_P, _P, _P]),
    "fmi2SerializeFMUstate": (c_int, [_P, _P, _P, c_size_t]),
    "fmi2DeSerializeFMUstate": (c_int, [_P, _P, c_size_t, _P]),
    "fmi2GetDirectionalDerivative": (c_int, [_P, _P, c_size_t, _P, c_size_t, _P, _P]),
    "fmi2SetRealInputDerivatives": (c_int, [_P, _P, c_size_t, _P, _P]),
    "fmi2GetRealOutputDerivatives": (c_int, [_P, _P, c_size_t, _P, _P]),
    "fmi2DoStep": (c_int, [_P, c_double, c_double, c_int]),
    "fmi2CancelStep": (c_int, [_P]),
    **{f"fmi2Get{t}Status": (c_int, [_P, c_int, _P])
       for t in ("", "Real", "Integer", "Boolean", "String")},
}


def load_library(binary: str | None = None) -> ctypes.CDLL:
    """The FMU's shared library (by default the one extracted from the built FMU) with every
    FMI 2.0 function's ctypes signature set."""
    library = ctypes.CDLL(binary or f"{unzipped()}/binaries/linux64/{PLANT_IDENTIFIER}.so")
    for name, (restype, argtypes) in SIGNATURES.items():
        function = getattr(library, name)
        function.restype, function.argtypes = restype, argtypes
    return library


libc = ctypes.CDLL(None)
libc.calloc.restype, libc.calloc.argtypes = c_void_p, [c_size_t, c_size_t]
libc.free.restype, libc.free.argtypes = None, [c_void_p]


@dataclass
class Message:
    status: int
    category: str
    text: str


class Environment:
    """The callbacks of one instance: a logger that keeps the messages, and allocate/free that
    keep account of what the instance holds (so freeInstance can be checked for leaks, and a
    free of memory this instance never got is caught instead of done).

    Memory the FMU frees is given back to libc only by release(), at the end of the sequence:
    until then no new block can get the address of a freed one, so a pointer to a freed FMU state
    stays stale whatever the process allocated before (what a call does must not depend on the
    heap, i.e. on the tests that ran earlier)."""

    def __init__(self, logger: bool = True, allocate: bool = True, free: bool = True):
        self.messages: list[Message] = []
        self.live: dict[int, int] = {}     # address -> bytes
        self.bad_frees: list[int] = []
        self.freed: list[int] = []         # freed by the FMU, not yet given back to libc
        self._functions = (LOGGER(self._log), ALLOCATE(self._allocate), FREE(self._free))
        self.callbacks = Callbacks(self._functions[0] if logger else LOGGER(),
                                   self._functions[1] if allocate else ALLOCATE(),
                                   self._functions[2] if free else FREE(), STEP_FINISHED(), None)

    def _log(self, environment, instance_name, status, category, message):
        self.messages.append(Message(status, (category or b"").decode(),
                                     (message or b"").decode(errors="replace")))

    def _allocate(self, count, size):
        address = libc.calloc(count, size)
        if address:
            self.live[address] = count * size
        return address

    def _free(self, address):
        if address is None:
            return   # free(NULL) is allowed
        if self.live.pop(address, None) is None:
            self.bad_frees.append(address)
            return
        self.freed.append(address)

    def release(self) -> None:
        for address in self.freed:
            libc.free(address)
        self.freed.clear()
