"""An exported SSP (hydrocyl.cosim.ssp) run by third-party masters, fmpy and libcosim, and
OpenModelica's OMSimulator where a binary of it is at hand (it is built from source; CI has none),
against ``hydrocyl run`` (docs/controller-fmu.md#third-party-masters).

fmpy and libcosim are Jacobi-type: every FMU steps from the outputs of t_k and the connections are
applied after all have stepped, so the controller's U of the samples at t_k reaches the plant at
t_(k+1), and the plant's acceleration is sampled before the disturbance of t_k is set (eq. 6
feeds F_d through to a). Each has its start and its clock, which ``hydrocyl run --master
libcosim`` and ``--master fmpy`` apply (hydrocyl.control.controller.MASTER_SEMANTICS):

- libcosim (``CosimExecution.from_ssp_file``) transfers the initial outputs before the first step
  and counts integer nanoseconds, so the plant's steps start and end at times that differ from
  k delta in the last bit.
- fmpy's ``simulate_ssp`` (FMPy 0.3.32) starts every connector at 0 instead of the FMUs' outputs
  at the start (its first step drives the plant with U = 0 and F_d = 0 and hands the controller
  zeros), does not apply the SSD's parameter bindings itself (``run_fmpy`` passes them as its
  parameter_set) and counts time by adding the step, which reaches a 3 s stop time after 3001
  steps; its row k holds the connectors after step k, at t_(k+1).

OMSimulator's fixed-step master (``run_omsimulator``) steps every FMU from t_k too, but applies
the connections in the order of the FMUs' declared dependencies, so the plant's F_d(t_k) and U are
set before its acceleration and jerk are read: ``hydrocyl run --control-delay 1``'s order, on a
clock of the steps added up whose differences are the steps, which ``hydrocyl run --master
omsimulator`` applies (docs/controller-fmu.md#openmodelicas-omsimulator).

Each run returns the tracking error's series at t_1 ... t_N (e = y - y_nom, m).
"""
from __future__ import annotations

import dataclasses
import math
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydrocyl.cosim.master import control_steps, simulate
from hydrocyl.cosim.scenario import Scenario
from hydrocyl.errors import UserError

MASTERS = ("fmpy", "libcosim", "omsimulator")


@dataclass(frozen=True)
class MasterRun:
    """A master's run: e = y - y_nom (m) at t_1 ... t_N."""

    master: str
    error: np.ndarray

    def rms(self, steps: int | None = None) -> float:
        """The RMS tracking error over the first ``steps`` points (all by default), m."""
        error = self.error[:steps]
        return math.sqrt(float(np.mean(error * error)))


def bound_parameters(ssp: str | Path):
    """The SSD's parameter bindings as the one fmpy ParameterSet simulate_ssp takes (names
    ``component.parameter``)."""
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd
    parameters = ParameterSet(name="bindings")
    for component in read_ssd(str(ssp)).system.elements:
        for binding in component.parameterBindings:
            for values in binding.parameterValues:
                for bound in values.parameters:
                    parameter = Parameter(name=f"{component.name}.{bound.name}")
                    parameter.type, parameter.value = bound.type, float(bound.value)
                    parameters.parameters.append(parameter)
    return parameters


def run_fmpy(ssp: str | Path, duration: float, step: float) -> MasterRun:
    from fmpy.ssp.simulation import simulate_ssp
    rows = simulate_ssp(str(ssp), stop_time=duration, step_size=step,
                        parameter_set=bound_parameters(ssp))
    return MasterRun("fmpy", rows["plant.y"] - rows["scenario.y_nom"])


def run_libcosim(ssp: str | Path, duration: float, step: float) -> MasterRun:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(str(ssp), step_size=round(step * 1e9))
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    reference = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)}
                 for name, i in index.items()}
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    steps = round(duration / step)
    error = np.empty(steps)
    y, y_nom = [reference["plant"]["y"]], [reference["scenario"]["y_nom"]]
    for k in range(steps):
        if not execution.step(1):
            raise RuntimeError(f"libcosim failed the step at t = {k * step:g} s")
        error[k] = (observer.last_real_values(index["plant"], y)[0]
                    - observer.last_real_values(index["scenario"], y_nom)[0])
    return MasterRun("libcosim", error)


def omsimulator_binary() -> str:
    """The OMSimulator binary: $OMSIMULATOR, else ``OMSimulator`` on PATH."""
    name = os.environ.get("OMSIMULATOR", "OMSimulator")
    found = shutil.which(name)
    if found is None:
        raise UserError(f"--run omsimulator: no OMSimulator binary {name!r}: put it on PATH or set "
                        "OMSIMULATOR to its path (it is built from source, "
                        "docs/controller-fmu.md#openmodelicas-omsimulator)")
    return found


def omsimulator_stop_time(duration: float, step: float) -> float:
    """Where OMSimulator's clock, which adds up the step, is after the run's steps: stopped at
    ``duration`` it would take one more step of the difference (2.2e-13 s after 3 s of 1 ms
    steps), which the controller FMU warns is not its control period and OMSimulator then counts
    as a failed step."""
    time = 0.0
    for _ in range(round(duration / step)):
        time += step
    return time


def read_mat_result(path: str | Path) -> dict[str, np.ndarray]:
    """Every signal of a result file in OpenModelica's MAT layout (MATLAB 4, "binTrans"), by
    name; the parameters (matrix data_1) as their value at the start and the end."""
    from scipy.io import loadmat
    mat = loadmat(str(path), chars_as_strings=False)
    names = ["".join(column).rstrip("\x00 ") for column in mat["name"].T]
    tables = {0: mat["data_2"], 1: mat["data_1"], 2: mat["data_2"]}  # 0: the time
    return {name: np.sign(column) * tables[table][abs(column) - 1]
            for name, table, column in zip(names, mat["dataInfo"][0], mat["dataInfo"][1])}


def run_omsimulator(ssp: str | Path, duration: float, step: float) -> MasterRun:
    binary = omsimulator_binary()
    steps = round(duration / step)
    with tempfile.TemporaryDirectory() as folder:
        result = Path(folder) / "result.mat"
        done = subprocess.run([binary, str(Path(ssp).resolve()),
                               f"--stopTime={omsimulator_stop_time(duration, step)!r}",
                               f"--resultFile={result}", f"--tempDir={folder}"],
                              cwd=folder, capture_output=True, text=True)
        problems = [line for line in done.stdout.splitlines()
                    if line.startswith(("error:", "warning:"))]
        if done.returncode != 0 or problems or not result.is_file():
            raise RuntimeError(f"OMSimulator on {ssp}: "
                               + ("; ".join(problems) or done.stderr.strip()))
        signals = read_mat_result(result)
    y, y_nom = (next(values for name, values in signals.items() if name.endswith(suffix))
                for suffix in (".closed_loop.plant.y", ".closed_loop.scenario.y_nom"))
    # each communication point is written before and after the connections are applied: the last
    last = np.append(np.diff(signals["time"]) != 0, True)
    error = (y - y_nom)[last][1:]
    if len(error) != steps:
        raise RuntimeError(f"OMSimulator on {ssp}: {len(error)} communication points after the "
                           f"start, not {steps}")
    return MasterRun("omsimulator", error)


RUNNERS = {"fmpy": run_fmpy, "libcosim": run_libcosim, "omsimulator": run_omsimulator}
# the settings of python_run (hydrocyl run) with each master's semantics
SAME_SEMANTICS = {"fmpy": {"master": "fmpy"}, "libcosim": {"master": "libcosim"},
                  "omsimulator": {"master": "omsimulator"}}


def positions_compared(a: MasterRun, b: MasterRun) -> str:
    """Whether two runs' positions (their errors against the same nominal) are bit for bit
    equal, or by how much they differ, in words."""
    if len(a.error) != len(b.error):
        return f"{len(a.error)} against {len(b.error)} points"
    if np.array_equal(a.error, b.error):
        return "positions bit for bit equal"
    return f"positions differ by up to {np.max(np.abs(a.error - b.error)):.3g} m"


def python_run(scenario: Scenario, noisy: bool, control_delay: int = 0,
               master: str = "gauss_seidel", controller_fmu: str | Path | None = None) -> MasterRun:
    """``hydrocyl run``'s loop with ``control_delay`` and ``master`` (ControllerSettings.master),
    with the Python controller or the ``controller_fmu`` (``hydrocyl run --controller-fmu``),
    one step longer than the scenario, so that its points t_1 ... t_N line up with the
    masters'."""
    settings = dataclasses.replace(scenario.controller, control_delay=control_delay,
                                   master=master)
    steps = control_steps(scenario.duration, settings)
    longer = dataclasses.replace(scenario, duration=scenario.duration + settings.delta,
                                 controller=settings)
    result = simulate(longer, noisy=noisy, controller_fmu=controller_fmu)
    error = (result.data["y"] - result.data["y_nom"])[1:steps + 1]
    options = f"--master {master}" if master != "gauss_seidel" else f"--control-delay {control_delay}"
    if controller_fmu is not None:
        options += " --controller-fmu FMU"
    return MasterRun(f"hydrocyl run {options}", error)
