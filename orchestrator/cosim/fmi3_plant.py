"""The plant as an FMI 3.0 co-simulation FMU, driven through fmpy by variable name: what ``hydrocyl
validate`` runs on the FMI 3.0 FMU (build/fmi3/), with the same input sequences and holds as the
FMI 2.0 runs (hydrocyl.cosim.plant.run_cosimulation). Stepped through fmpy's wrappers: a
validation run is short, and a per-call cost does not matter there.
"""
from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave

from hydrocyl.cosim.plant import (INPUTS, OUTPUTS, STATUS_LABELS, PlantError, check_hold,
                                  extract_fmu, sample_slopes, set_parameters)
from hydrocyl.errors import UserError


def fmi_version(fmu_path: Path) -> str:
    """The FMU's fmiVersion ("2.0", "3.0")."""
    try:
        return read_model_description(str(fmu_path), validate=False).fmiVersion
    except Exception as error:  # fmpy raises zipfile, XML and its own errors alike
        raise UserError(f"{fmu_path} is not a readable FMU: {error}") from None


def run_cosimulation_fmi3(fmu_path: Path, parameters: dict[str, float], step_size: float,
                          U: np.ndarray, F_d: np.ndarray, tolerance: float | None = None, *,
                          hold: str | Callable[[float, float], tuple[float, float]]
                          ) -> dict[str, np.ndarray]:
    """Every output at t_1 .. t_N (N = len(U), t_k = k step_size, SI units) of the FMI 3.0
    co-simulation FMU at ``fmu_path`` with U[k], F_d[k] set at t_k; ``parameters`` are set in
    initialization mode, ``tolerance`` goes to fmi3EnterInitializationMode.

    ``hold`` "zero" holds the inputs over [t_k, t_k+1); "first" ramps them to U[k+1], F_d[k+1]
    (hydrocyl.cosim.plant.INPUT_HOLDS); a function ``hold(t, t_k)`` = (U, F_d) gives them
    itself. Both are evaluated at the times t in [t_k, t_k+1] the FMU asks for the inputs
    through its intermediate update (FMI 3.0's replacement of 2.0's input derivatives), and the
    jerk output then includes the slope of F_d. Raises PlantError when a call fails or a step is
    discarded."""
    if callable(hold):
        inputs_between = hold
    elif check_hold(hold) == "first":
        slopes = np.column_stack([sample_slopes(U, step_size), sample_slopes(F_d, step_size)])

        def inputs_between(t: float, t_k: float) -> tuple[float, float]:
            k = round(t_k / step_size)
            return (U[k] + slopes[k, 0] * (t - t_k), F_d[k] + slopes[k, 1] * (t - t_k))
    else:
        inputs_between = None
    description = read_model_description(str(fmu_path))
    if description.coSimulation is None:
        raise UserError(f"{fmu_path} is not a co-simulation FMU")
    variables = {v.name: v for v in description.modelVariables}
    by_name = {name: v.valueReference for name, v in variables.items()}
    missing = sorted((set(OUTPUTS) | set(INPUTS) | set(parameters)) - set(by_name))
    if missing:
        raise UserError(f"{fmu_path}: has no variable(s) {', '.join(missing)}")
    messages: list[str] = []

    def log(environment, status, category, message):
        label = STATUS_LABELS[status] if 0 <= status < len(STATUS_LABELS) else str(status)
        messages.append(f"[{label}] {message.decode('utf-8', 'replace')}")

    unzipped = extract_fmu(fmu_path)
    fmu = FMU3Slave(guid=description.guid, unzipDirectory=unzipped,
                    modelIdentifier=description.coSimulation.modelIdentifier,
                    instanceName="plant_fmi3")
    outputs = [by_name[name] for name in OUTPUTS]
    inputs = [by_name[name] for name in INPUTS]
    rows = np.empty((len(U), len(OUTPUTS)))
    instantiated = False
    callback_errors: list[BaseException] = []
    step_start = 0.0

    def intermediate_update(environment, time, set_requested, get_allowed, step_finished,
                            can_return_early, early_return_requested, early_return_time):
        # (an exception cannot cross the C callback: it is kept and raised after doStep)
        try:
            if set_requested:
                fmu.setFloat64(inputs, [float(v) for v in inputs_between(time, step_start)])
        except BaseException as error:
            callback_errors.append(error)

    try:
        if inputs_between is None:
            fmu.instantiate(loggingOn=True, logMessage=log)
        else:
            fmu.instantiate(loggingOn=True, logMessage=log,
                            intermediateUpdate=intermediate_update,
                            requiredIntermediateVariables=inputs)
        instantiated = True
        fmu.enterInitializationMode(tolerance=tolerance, startTime=0.0)
        set_parameters(fmu, variables, parameters)
        fmu.exitInitializationMode()
        for k, (valve, force) in enumerate(zip(U.tolist(), F_d.tolist())):
            fmu.setFloat64(inputs, [valve, force])
            step_start = k * step_size
            try:
                fmu.doStep(step_start, step_size)
            finally:
                if callback_errors:
                    raise callback_errors[0]
            rows[k] = fmu.getFloat64(outputs)
        fmu.terminate()
    except FMICallException as error:
        said = "\nplant log:\n  " + "\n  ".join(messages[-5:]) if messages else ""
        raise PlantError(f"the FMI 3.0 plant FMU failed: {error}{said}") from None
    finally:
        if instantiated:
            fmu.freeInstance()
        else:
            fmu.freeLibrary()
        shutil.rmtree(unzipped, ignore_errors=True)
    return {name: rows[:, i] for i, name in enumerate(OUTPUTS)}
