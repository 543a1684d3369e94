"""The plant FMU (FMI 2.0 or 3.0) through its model exchange interface, integrated by CVode (SUNDIALS, as fmpy
ships it) with the FMU's derivatives, event indicators and state nominals. Used by ``hydrocyl
validate --interface me`` and by the tests that compare model exchange with co-simulation.

The inputs are held over each communication interval as co-simulation holds them, or ramped
from one sample to the next (the caller says which, ``hold``), and the outputs at t_k are taken
before the inputs of the next interval are set (the left limit, as co-simulation gives them
after doStep); fmpy's simulate_fmu samples after an input event, which would give the
feedthrough outputs (a, jerk) of the next input. The ramp is evaluated at every time CVode
evaluates the derivatives; fmpy's own input object sets its interpolated inputs only when CVode
evaluates the event indicators and at output points (docs/fmpy-inputs.md).
"""
from __future__ import annotations

import shutil
from ctypes import byref

import numpy as np
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, fmi2EventInfo
from fmpy.fmi3 import FMU3Model
from fmpy.sundials import CVodeSolver

from hydrocyl.cosim.plant import (OUTPUTS, PlantError, check_hold, extract_fmu, sample_slopes,
                                  set_parameters)


class _HeldInputs:
    """CVodeSolver applies its input object at every root-function call; the inputs here are
    set once per interval instead."""

    def apply(self, time, **_):
        pass


class _Fmi3Model(FMU3Model):
    """An FMI 3.0 model exchange FMU behind the FMI 2.0 names the run below calls."""

    def setupExperiment(self, startTime: float) -> None:
        self._start_time = startTime   # (FMI 3.0 takes it at fmi3EnterInitializationMode)

    def enterInitializationMode(self) -> None:
        super().enterInitializationMode(startTime=self._start_time)

    def setReal(self, vr, values) -> None:
        self.setFloat64(vr, values)

    def getReal(self, vr) -> list[float]:
        return self.getFloat64(vr)

    def getDerivatives(self, derivatives, nx):
        return self.getContinuousStateDerivatives(derivatives, nx)


def _event_iteration(fmu: FMU2Model | _Fmi3Model) -> None:
    if isinstance(fmu, _Fmi3Model):
        needs_update = True
        while needs_update:
            needs_update, terminate, *_ = fmu.updateDiscreteStates()
            if terminate:
                raise PlantError("the FMU asked to terminate the simulation")
        return
    info = fmi2EventInfo()
    info.newDiscreteStatesNeeded = 1
    while info.newDiscreteStatesNeeded:
        fmu.fmi2NewDiscreteStates(fmu.component, byref(info))
        if info.terminateSimulation:
            raise PlantError("the FMU asked to terminate the simulation")


def run_model_exchange(fmu_path, parameters: dict[str, float], step_size: float, U: np.ndarray,
                       F_d: np.ndarray, rtol: float, *, hold: str) -> dict[str, np.ndarray]:
    """Every output at t_1 .. t_N (N = len(U), t_k = k step_size) with U[k], F_d[k] at t_k and
    ``hold`` (a key of hydrocyl.cosim.plant.INPUT_HOLDS) over [t_k, t_k+1); CVode at relative
    tolerance ``rtol`` (its absolute tolerance is ``rtol`` times each state's nominal value). A
    state event (an event indicator's sign change) stops CVode, which restarts after the event
    iteration; so does every interval's start (the inputs jump, or their slope). The FMU's jerk
    output cannot include a ramped F_d's slope (model exchange has no input derivatives).
    Raises PlantError when a call fails."""
    check_hold(hold)
    description = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in description.modelVariables}
    unzipped = extract_fmu(fmu_path)
    model = _Fmi3Model if description.fmiVersion.startswith("3") else FMU2Model
    fmu = model(guid=description.guid, unzipDirectory=unzipped,
                modelIdentifier=description.modelExchange.modelIdentifier,
                instanceName="plant_me")
    rows = np.empty((len(U), len(OUTPUTS)))
    outputs = [vr[name] for name in OUTPUTS]
    inputs = [vr["U"], vr["F_d"]]
    U, F_d = np.asarray(U, dtype=float), np.asarray(F_d, dtype=float)
    slopes = (np.column_stack([sample_slopes(U, step_size), sample_slopes(F_d, step_size)])
              if hold == "first" else np.zeros((len(U), 2)))
    interval = {"start": 0.0, "values": np.zeros(2), "slopes": np.zeros(2)}   # the current one

    def set_time(time: float) -> None:
        """CVode's clock, and with the first-order hold the inputs at that time."""
        fmu.setTime(time)
        if hold == "first":
            ramped = interval["values"] + interval["slopes"] * (time - interval["start"])
            fmu.setReal(inputs, ramped.tolist())

    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        set_parameters(fmu, {v.name: v for v in description.modelVariables}, parameters)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        _event_iteration(fmu)
        fmu.enterContinuousTimeMode()
        solver = CVodeSolver(nx=description.numberOfContinuousStates,
                             nz=description.numberOfEventIndicators,
                             get_x=fmu.getContinuousStates, set_x=fmu.setContinuousStates,
                             get_dx=fmu.getDerivatives, get_z=fmu.getEventIndicators,
                             get_nominals=fmu.getNominalsOfContinuousStates,
                             set_time=set_time, input=_HeldInputs(), startTime=0.0,
                             relativeTolerance=rtol, maxNumSteps=100000)
        for k, (valve, force) in enumerate(zip(U.tolist(), F_d.tolist())):
            time, t_end = k * step_size, (k + 1) * step_size
            interval.update(start=time, values=np.array([valve, force]), slopes=slopes[k])
            fmu.setReal(inputs, [valve, force])
            solver.reset(time)   # the inputs may have jumped
            while time < t_end:
                state_event, _, time = solver.step(time, t_end)
                set_time(time)
                fmu.completedIntegratorStep()
                if state_event:
                    fmu.enterEventMode()
                    _event_iteration(fmu)
                    fmu.enterContinuousTimeMode()
                    solver.reset(time)
            rows[k] = fmu.getReal(outputs)
        fmu.terminate()
    except (FMICallException, RuntimeError) as error:
        raise PlantError(f"model exchange run failed: {error}") from error
    finally:
        fmu.freeInstance()  # (and the library)
        shutil.rmtree(unzipped, ignore_errors=True)
    return {name: rows[:, i] for i, name in enumerate(OUTPUTS)}
