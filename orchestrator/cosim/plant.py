"""The plant as the master loop sees it: an FMI 2.0 co-simulation FMU, driven through fmpy by
variable name.

Any FMU with the plant's inputs and outputs can stand in for ours: a mapping renames the
plant's variables (the names of models/plant.toml) to the FMU's. The per-step calls go straight
to the FMI functions with preallocated ctypes buffers, since fmpy's convenience wrappers build
new arrays on every call; fmi2GetReal and fmi2SetReal are bound without argtypes and called with
arguments that are all ctypes objects of the C parameters' types already, which ctypes passes
as they are: converting them on every call, as the argtypes fmpy declares do, took about as
long as the call itself.

Reading an FMU's model description and extracting it cost milliseconds, more than a short run's
stepping: both are done once per process and version of the file (see ``unpacked``).

The open-loop runners of a sequence of input samples (``run_cosimulation`` here,
``hydrocyl.cosim.model_exchange.run_model_exchange``, ``hydrocyl.cosim.fmi3_plant``) take the
inputs' hold between two samples as an argument without a default, one of INPUT_HOLDS, and
give the same hold through either interface; fmpy's ``simulate_fmu`` does not: it holds in
co-simulation and interpolates in model exchange (docs/fmpy-inputs.md).
"""
from __future__ import annotations

import atexit
import ctypes
import multiprocessing.util
import os
import shutil
import stat
import tempfile
import threading
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import fmpy
import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2LastSuccessfulTime, fmi2Real, fmi2ValueReference, fmi2True)
from fmpy.logging import addLoggerProxy

from hydrocyl.errors import UserError
from hydrocyl.models.parameters import input_names, output_names

# The order in which the master loop reads (and unpacks) the plant's outputs, by name: the plant
# table's (plant.toml). Another tool's FMU with the same names may number them differently.
OUTPUTS = output_names()
INPUTS = input_names()
STATUS_LABELS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")
# How an open-loop runner gives the FMU the inputs between two samples U[k], U[k+1] (at t_k and
# t_k+1): the value at every time the FMU's equations are evaluated in [t_k, t_k+1).
INPUT_HOLDS = {
    "zero": "U[k] held (a zero-order hold: fmpy's co-simulation)",
    "first": "linear from U[k] to U[k+1] (a first-order hold: fmpy's model exchange, "
             "interpolating its input table; the last sample is held)",
}


def check_hold(hold: str) -> str:
    if hold not in INPUT_HOLDS:
        raise UserError(f"input hold {hold!r}: must be one of {', '.join(INPUT_HOLDS)}")
    return hold


def sample_slopes(values, step_size: float):
    """(values[k+1] - values[k]) / step_size for every k, 0 for the last sample (held): the
    slopes of the first-order hold."""
    values = np.asarray(values, dtype=float)
    return np.append(np.diff(values), 0.0) / step_size


@dataclass(frozen=True)
class UnpackedFmu:
    """An FMU file's model description and the directory it is extracted into, made by process
    ``pid``."""

    description: fmpy.model_description.ModelDescription
    directory: Path
    pid: int


_unpacked: dict[tuple, UnpackedFmu] = {}
_unpacked_lock = threading.Lock()
EXTRACTED_PREFIX = "hydrocyl-extracted-"
_stale_removed = False


def extract_fmu(fmu_path: Path) -> str:
    """The FMU extracted into a new folder of the temp directory named after this process
    (``hydrocyl-extracted-<pid>-*``); the first call of a process first removes the folders that
    processes no longer running left there (a killed run cannot remove its own)."""
    global _stale_removed
    if not _stale_removed:
        _stale_removed = True
        remove_stale_extractions()
    directory = tempfile.mkdtemp(prefix=f"{EXTRACTED_PREFIX}{os.getpid()}-")
    return fmpy.extract(str(fmu_path), unzipdir=directory)


def remove_stale_extractions(folder: Path | None = None) -> list[Path]:
    """Remove the extracted FMU folders of processes that are gone (this user's, in the temp
    directory); returns them. A folder whose process id is alive again, reused by another
    process, is left alone."""
    removed = []
    for path in Path(folder or tempfile.gettempdir()).glob(f"{EXTRACTED_PREFIX}*-*"):
        pid = path.name[len(EXTRACTED_PREFIX):].split("-", 1)[0]
        try:
            status = path.lstat()
        except OSError:
            continue
        if not (pid.isdigit() and stat.S_ISDIR(status.st_mode) and status.st_uid == os.getuid()):
            continue
        try:
            os.kill(int(pid), 0)
            continue  # alive
        except ProcessLookupError:
            pass
        except (PermissionError, OverflowError):
            continue
        shutil.rmtree(path, ignore_errors=True)
        removed.append(path)
    return removed


def unpacked(fmu_path: Path) -> UnpackedFmu:
    """The FMU at ``fmu_path`` read and extracted once per process and version of the file (its
    resolved path, modification time, size and inode): a rebuilt FMU is read afresh. Extracted
    directories are removed when the process that made them exits, also a multiprocessing worker
    (whose exit skips atexit); a forked child shares its parent's and leaves them alone. Raises
    what fmpy raises for a file that is not an FMU."""
    status = fmu_path.stat()
    key = (str(fmu_path.resolve()), status.st_mtime_ns, status.st_size, status.st_ino)
    with _unpacked_lock:
        entry = _unpacked.get(key)
        if entry is None:
            description = fmpy.read_model_description(str(fmu_path))
            entry = UnpackedFmu(description, Path(extract_fmu(fmu_path)), os.getpid())
            if not any(e.pid == entry.pid for e in _unpacked.values()):
                # multiprocessing runs its finalizers when a worker exits, atexit handlers not
                multiprocessing.util.Finalize(None, _remove_extracted_fmus, exitpriority=0)
            _unpacked[key] = entry
    return entry


@atexit.register
def _remove_extracted_fmus() -> None:
    for entry in list(_unpacked.values()):
        if entry.pid == os.getpid():
            shutil.rmtree(entry.directory, ignore_errors=True)


def _unconverted(dll, name: str):
    """The FMI function ``name`` of ``dll`` without argtypes (callers pass ctypes objects of the
    C parameters' types) and returning the fmi2Status as int."""
    function = dll[name]  # a new function object: fmpy's, with its argtypes, stays as it is
    function.restype = ctypes.c_int
    return function


def parameter_values(variables: dict[str, object], parameters: dict[str, object]
                     ) -> dict[str, list[tuple[int, object]]]:
    """``parameters`` (name -> value) grouped by the FMI type of each (``variables``: the
    model description's by name; "Real", "Integer", "Boolean", "Enumeration" and FMI 3.0's
    "Float64", "Int32", ...): type -> (value reference, value) in the given order. A Real's value
    as a float; an Enumeration's as its item's value, from the item's name (``"Karnopp"``) or the
    value (``2``, ``2.0``); an Integer's as an int; a Boolean's as a bool. UserError for a value
    that is none of these."""
    groups: dict[str, list[tuple[int, object]]] = {}
    for name, value in parameters.items():
        variable = variables[name]
        kind = variable.type
        if kind in ("Real", "Float64"):
            number = float(value)
        elif kind == "Boolean":
            if not isinstance(value, bool):
                raise UserError(f"parameter {name} is a Boolean: true or false, not {value!r}")
            number = value
        else:
            items = {item.name: int(item.value) for item in
                     (variable.declaredType.items if variable.declaredType else [])}
            if kind == "Enumeration" and isinstance(value, str) and value in items:
                number = items[value]
            elif (isinstance(value, (int, float)) and not isinstance(value, bool)
                  and float(value).is_integer()):
                number = int(value)
            else:
                allowed = f"one of {', '.join(items)} or their values" if items else "an integer"
                raise UserError(f"parameter {name} is an {kind}: {allowed}, not {value!r}")
        groups.setdefault(kind, []).append((variable.valueReference, number))
    return groups


def set_parameters(fmu, variables: dict[str, object], parameters: dict[str, object]) -> None:
    """Set ``parameters`` on the fmpy FMU instance ``fmu`` (FMI 2.0 or 3.0) by their types
    (parameter_values): one call per type, fmi2SetReal, fmi2SetInteger (an Enumeration too),
    fmi2SetBoolean; FMI 3.0's fmi3SetFloat64, fmi3SetInt32, fmi3SetInt64 (an Enumeration),
    fmi3SetBoolean."""
    setters = {"Real": "setReal", "Integer": "setInteger", "Boolean": "setBoolean",
               "Float64": "setFloat64", "Int32": "setInt32"}
    for kind, pairs in parameter_values(variables, parameters).items():
        if kind == "Enumeration":
            setter = "setInt64" if hasattr(fmu, "setInt64") else "setInteger"
        else:
            setter = setters[kind]
        getattr(fmu, setter)([reference for reference, _ in pairs],
                             [value for _, value in pairs])


class PlantError(UserError):
    """The plant FMU refused a call or failed a step; ``time`` is where it stopped (s).

    A UserError: refused parameters are the user's to fix, and the CLI prints the FMU's
    messages without a traceback."""

    def __init__(self, message: str, time: float | None = None):
        super().__init__(message)
        self.time = time


# The FMU's log categories kept in FmuPlant.messages (FmuPlant.log_also adds others).
LOGGED_CATEGORIES = ("logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal")


class Fmi2Instance:
    """One co-simulation instance of an FMI 2.0 FMU, with its log and its parameters set:
    the start and the end that the plant and the controller FMU (hydrocyl.cosim.controller_fmu)
    share. ``ROLE`` names the FMU in messages ("the plant FMU refused its initialization");
    ``messages`` keeps its recent log messages (warnings and errors), newest last."""

    ROLE = "plant"

    def __init__(self, fmu_path: Path, parameter_variables: dict[str, object],
                 parameters: dict[str, object], *, tolerance: float | None = None,
                 start_time: float = 0.0):
        """Instantiate the FMU at ``fmu_path`` (checked by ``open_description``), set
        ``parameters`` (``parameter_variables``: their model variables by name) in its
        initialization and leave it initialized at ``start_time``; ``tolerance`` goes to
        fmi2SetupExperiment (None: the FMU's own)."""
        self.messages: deque[str] = deque(maxlen=200)
        self._instantiated = False
        fmu = unpacked(fmu_path)
        description = fmu.description
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        addLoggerProxy(ctypes.byref(self._callbacks))
        try:
            self._fmu = FMU2Slave(guid=description.guid, unzipDirectory=fmu.directory,
                                  modelIdentifier=description.coSimulation.modelIdentifier,
                                  instanceName=self.ROLE)
        except Exception as error:  # fmpy raises a bare Exception for a missing or foreign binary
            raise UserError(f"{fmu_path}: its binary cannot be loaded on this platform "
                            f"({fmpy.platform}): {error}") from None
        try:
            self._fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
            self._instantiated = True
            self._fmu.setDebugLogging(True, list(LOGGED_CATEGORIES))
            self._fmu.setupExperiment(tolerance=tolerance, startTime=start_time)
            self._fmu.enterInitializationMode()
            set_parameters(self._fmu, parameter_variables, parameters)
            self._fmu.exitInitializationMode()
        except FMICallException as error:
            self.close()
            raise PlantError(f"the {self.ROLE} FMU refused its initialization: {error}"
                             + self._last_messages()) from None
        except Exception as error:  # fmpy raises a bare Exception when instantiation fails
            self.close()
            said = f"\nthe FMU says: {self.messages[-1]}" if self.messages else ""
            raise UserError(f"{fmu_path}: the FMU could not be instantiated ({error}): a GUID that "
                            f"does not match its binary, or a broken build{said}") from None
        self._component = ctypes.c_void_p(self._fmu.component)

    @staticmethod
    def open_description(fmu_path: Path, missing_hint: str):
        """The model description of the FMI 2.0 co-simulation FMU at ``fmu_path``; UserError
        (ending in ``missing_hint`` where there is no file) otherwise."""
        if not fmu_path.exists():
            raise UserError(f"no FMU at {fmu_path} ({missing_hint})")
        try:
            description = unpacked(fmu_path).description
        except Exception as error:  # fmpy raises zipfile, XML and its own errors alike
            raise UserError(f"{fmu_path} is not a readable FMU: {error}") from None
        if description.fmiVersion != "2.0":
            raise UserError(f"{fmu_path} is an FMI {description.fmiVersion} FMU: the master loop "
                            "drives FMI 2.0 FMUs (hydrocyl validate takes FMI 3.0 ones too)")
        if description.coSimulation is None:
            raise UserError(f"{fmu_path} is not a co-simulation FMU")
        return description

    def _log(self, component, instance_name, status, category, message):
        label = STATUS_LABELS[status] if 0 <= status < len(STATUS_LABELS) else str(status)
        self.messages.append(f"[{label}] {message.decode('utf-8', 'replace')}")

    def _last_messages(self) -> str:
        if not self.messages:
            return ""
        return f"\n{self.ROLE} log:\n  " + "\n  ".join(list(self.messages)[-5:])

    def close(self) -> None:
        """Terminate and free the instance (the extracted FMU stays for the next instance)."""
        if getattr(self, "_instantiated", False):
            try:
                self._fmu.fmi2Terminate(self._fmu.component)
            except FMICallException:
                pass
            self._fmu.freeInstance()
            self._instantiated = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class FmuPlant(Fmi2Instance):
    """One instance of a plant FMU, initialized and ready to step.

    ``parameters`` (plant names, SI units) are set before initialization; ``variables`` maps
    plant names to the FMU's variable names where they differ.
    """

    def __init__(self, fmu_path: str | Path, parameters: dict[str, float],
                 variables: dict[str, str] | None = None, tolerance: float | None = None,
                 start_time: float = 0.0):
        fmu_path = Path(fmu_path)
        description = self.open_description(fmu_path, "build it with 'hydrocyl build-fmu'")
        mapping = dict(variables or {})
        by_name = {v.name: v for v in description.modelVariables}

        def reference(name: str) -> int:
            fmu_name = mapping.get(name, name)
            if fmu_name not in by_name:
                raise UserError(f"{fmu_path}: has no variable {fmu_name!r}"
                                + (f" (mapped from {name!r})" if fmu_name != name else ""))
            return by_name[fmu_name].valueReference

        output_refs = [reference(n) for n in OUTPUTS]
        input_refs = [reference(n) for n in INPUTS]
        for name in parameters:
            reference(name)
        parameter_variables = {name: by_name[mapping.get(name, name)] for name in parameters}
        super().__init__(fmu_path, parameter_variables, parameters, tolerance=tolerance,
                         start_time=start_time)

        n_out, n_in = len(output_refs), len(input_refs)
        self._output_values = (fmi2Real * n_out)()
        self._input_values = (fmi2Real * n_in)()
        # (component, vr, nvr, value) of fmi2GetReal and fmi2SetReal, prebuilt.
        self._get_real_arguments = (self._component, (fmi2ValueReference * n_out)(*output_refs),
                                    ctypes.c_size_t(n_out), self._output_values)
        self._set_real_arguments = (self._component, (fmi2ValueReference * n_in)(*input_refs),
                                    ctypes.c_size_t(n_in), self._input_values)
        dll = self._fmu.dll
        # (component, vr, nvr, order, value) of fmi2SetRealInputDerivatives for F_d, prebuilt.
        self._derivative_value = (fmi2Real * 1)()
        self._set_derivative_arguments = (self._component, (fmi2ValueReference * 1)(input_refs[1]),
                                          ctypes.c_size_t(1), (ctypes.c_int * 1)(1),
                                          self._derivative_value)
        # ... and for both inputs, U and F_d
        self._rate_values = (fmi2Real * n_in)()
        self._set_rates_arguments = (self._component, (fmi2ValueReference * n_in)(*input_refs),
                                     ctypes.c_size_t(n_in), (ctypes.c_int * n_in)(*[1] * n_in),
                                     self._rate_values)
        self._set_derivatives = _unconverted(dll, "fmi2SetRealInputDerivatives")
        self._get_real = _unconverted(dll, "fmi2GetReal")
        self._set_real = _unconverted(dll, "fmi2SetReal")
        self._do_step = self._fmu._functions["fmi2DoStep"]

    def log_also(self, *categories: str) -> None:
        """Keep the FMU's messages of these log categories too, e.g. ``logEvents`` for the
        solver statistics it logs when the instance is closed (terminated)."""
        self._fmu.setDebugLogging(True, list(LOGGED_CATEGORIES + categories))

    def outputs(self) -> ctypes.Array:
        """The outputs (y, v, a, jerk, p_A, p_B, F_f, z) at the current time, SI units.
        The returned buffer is reused by the next call."""
        status = self._get_real(*self._get_real_arguments)
        if status > 1:
            raise PlantError(f"fmi2GetReal returned {STATUS_LABELS[status]}" + self._last_messages())
        return self._output_values

    def set_inputs(self, valve_signal: float, disturbance_force: float) -> None:
        """Set U (1) and F_d (N), held over the next step."""
        values = self._input_values
        values[0] = valve_signal
        values[1] = disturbance_force
        status = self._set_real(*self._set_real_arguments)
        if status > 1:
            raise PlantError(f"fmi2SetReal(U={valve_signal}, F_d={disturbance_force}) returned "
                             f"{STATUS_LABELS[status]}" + self._last_messages())

    def set_disturbance_rate(self, rate: float) -> None:
        """Set dF_d/dt (N/s) from now on: the FMU ramps F_d over the next steps (first-order
        hold) and its jerk output includes the term of it."""
        self._derivative_value[0] = rate
        status = self._set_derivatives(*self._set_derivative_arguments)
        if status > 1:
            raise PlantError(f"fmi2SetRealInputDerivatives(dF_d/dt={rate}) returned "
                             f"{STATUS_LABELS[status]}" + self._last_messages())

    def set_input_rates(self, valve_rate: float, disturbance_rate: float) -> None:
        """Set dU/dt (1/s) and dF_d/dt (N/s) from now on: the FMU ramps both inputs over the
        next steps (a first-order hold)."""
        self._rate_values[0] = valve_rate
        self._rate_values[1] = disturbance_rate
        status = self._set_derivatives(*self._set_rates_arguments)
        if status > 1:
            raise PlantError(f"fmi2SetRealInputDerivatives(dU/dt={valve_rate}, "
                             f"dF_d/dt={disturbance_rate}) returned {STATUS_LABELS[status]}"
                             + self._last_messages())

    def step(self, time: float, step_size: float) -> None:
        """Advance from ``time`` by ``step_size`` (s); raises PlantError on discard or error."""
        status = self._do_step(self._component, time, step_size, fmi2True)
        if status > 1:
            reached = time
            if status == 2:  # discard: the FMU says how far it got
                value = fmi2Real()
                if self._fmu._functions["fmi2GetRealStatus"](
                        self._component, fmi2LastSuccessfulTime, ctypes.byref(value)) == 0:
                    reached = value.value
            raise PlantError(f"the plant FMU returned {STATUS_LABELS[status]} from fmi2DoStep "
                             f"at t = {time:.6g} s" + self._last_messages(), time=reached)


def run_cosimulation(fmu_path: str | Path, parameters: dict[str, float], step_size: float, U,
                     F_d, *, hold: str, tolerance: float | None = None) -> dict:
    """Every output (SI units, by name) at t_1 .. t_N (N = len(U), t_k = k step_size) of the
    FMI 2.0 co-simulation FMU at ``fmu_path`` stepped from U[k], F_d[k] at t_k with ``hold``
    (a key of INPUT_HOLDS; "first" through fmi2SetRealInputDerivatives); ``parameters`` are
    set before initialization, ``tolerance`` goes to fmi2SetupExperiment (None: the FMU's
    rtol)."""
    check_hold(hold)
    U, F_d = np.asarray(U, dtype=float), np.asarray(F_d, dtype=float)
    # Recorded into one flat list of floats: a numpy row per step would cost more than the step.
    flat: list[float] = []
    with FmuPlant(fmu_path, parameters, tolerance=tolerance) as plant:
        set_inputs, step, outputs, record = plant.set_inputs, plant.step, plant.outputs, flat.extend
        rates = (zip(sample_slopes(U, step_size).tolist(), sample_slopes(F_d, step_size).tolist())
                 if hold == "first" else None)
        for k, (valve_signal, disturbance) in enumerate(zip(U.tolist(), F_d.tolist())):
            set_inputs(valve_signal, disturbance)
            if rates is not None:
                plant.set_input_rates(*next(rates))
            step(k * step_size, step_size)
            record(outputs()[:])
    results = np.array(flat).reshape(len(U), len(OUTPUTS))
    return {name: results[:, i] for i, name in enumerate(OUTPUTS)}
