"""The adaptive controller as an FMU (fmu_src/AdaptiveController/, models/controller.toml) in
place of the Python controller: ``FmuController`` has the Controller's interface (``step``,
``signals``, ``lockup``, ``tuning``), so the master loop steps the plant FMU with it as it does
with hydrocyl.control.controller.Controller; ``controller_parameters`` maps a scenario's
settings onto the FMU's parameters (docs/controller-fmu.md).

The FMU applies the scenario's sensor noise itself (the generator of hydrocyl.control.noise in
C), so the loop hands it the true measurements: ``APPLIES_SENSOR_NOISE``. One control step per
fmi2DoStep: the inputs set at t_k, the outputs read after the step are U and the signals of
that step.
"""
from __future__ import annotations

import ctypes
from pathlib import Path

from fmpy.fmi2 import fmi2Real, fmi2True, fmi2ValueReference

from hydrocyl.control.controller import (ADAPTIVE_MODES, DUMMY_SCALINGS, JERK_SOURCES,
                                         LOCKUP_STEPS, Controller)
from hydrocyl.control.rough_model import RoughModel
from hydrocyl.cosim.plant import STATUS_LABELS, Fmi2Instance, PlantError, _unconverted
from hydrocyl.cosim.scenario import Scenario
from hydrocyl.errors import UserError
from hydrocyl.paths import CONTROLLER_IDENTIFIER, default_fmu

DEFAULT_CONTROLLER_FMU = default_fmu(2, CONTROLLER_IDENTIFIER)
# The FMU's inputs in the order ``step`` sets them, and the outputs it reads: the Controller's
# signals, then the lock-up counts.
INPUTS = ("y", "v", "a", "p_A", "p_B", "jerk", "y_nom", "v_nom", "a_nom", "jerk_nom")
OUTPUTS = Controller.SIGNALS + ("lockup_episodes", "lockup_longest")
# The noise seed is a Real parameter: integers up to 2**53 are exact in it.
LARGEST_SEED = 2 ** 53 - 1


def controller_parameters(scenario: Scenario, noisy: bool) -> dict[str, float | int]:
    """The controller FMU's parameters for the scenario's controller settings, rough model and,
    when ``noisy``, its sensor noise (Scenario.sensor_noise): the Reals as floats, the Integers
    mode, dummy_scaling and jerk_source as the indices of the settings' names in ADAPTIVE_MODES,
    DUMMY_SCALINGS and JERK_SOURCES, and lockup_periods. UserError for a mode the FMU does not have (the baselines) and for a
    seed a Real cannot hold."""
    settings = scenario.controller
    if settings.mode not in ADAPTIVE_MODES:
        raise UserError(f"mode {settings.mode!r}: the controller FMU has the adaptive modes "
                        f"{', '.join(ADAPTIVE_MODES)} only")
    reals = {f"pole_{i}": pole for i, pole in enumerate(settings.poles, start=1)}
    reals |= {"delta": settings.delta, "memory": settings.memory, "A": settings.A,
              "gamma": settings.gamma, "dummy": settings.dummy,
              "lockup_threshold": settings.lockup_bar}
    reals |= RoughModel(scenario.rough_model_parameters()).parameters
    if noisy:
        noise = scenario.sensor_noise
        if noise.seed > LARGEST_SEED:
            raise UserError(f"noise seed {noise.seed}: the controller FMU's noise_seed is a Real, "
                            f"exact up to {LARGEST_SEED}")
        reals |= {"noise_seed": noise.seed, "position_std": noise.position_std,
                  "position_resolution": noise.position_resolution,
                  "velocity_std": noise.velocity_std, "acceleration_std": noise.acceleration_std,
                  "pressure_std": noise.pressure_std}
    return {"mode": ADAPTIVE_MODES.index(settings.mode),
            "dummy_scaling": DUMMY_SCALINGS.index(settings.dummy_scaling),
            "jerk_source": JERK_SOURCES.index(settings.jerk_source),
            "lockup_periods": LOCKUP_STEPS} \
        | {name: float(value) for name, value in reals.items()}


class FmuController(Fmi2Instance):
    """One instance of the controller FMU, initialized with ``parameters``
    (controller_parameters), stepped like hydrocyl.control.controller.Controller."""

    ROLE = "controller"
    SIGNALS = Controller.SIGNALS
    SIGNAL_UNITS = Controller.SIGNAL_UNITS
    APPLIES_SENSOR_NOISE = True
    tuning: dict[str, float] = {}

    def __init__(self, parameters: dict[str, float | int],
                 fmu_path: str | Path = DEFAULT_CONTROLLER_FMU):
        fmu_path = Path(fmu_path)
        description = self.open_description(
            fmu_path, "build it with 'hydrocyl build-fmu --model fmu_src/AdaptiveController "
                      "--table models/controller.toml'")
        variables = {v.name: v for v in description.modelVariables}
        by_name = {name: v.valueReference for name, v in variables.items()}
        missing = [name for name in INPUTS + OUTPUTS + ("delta",) + tuple(parameters)
                   if name not in by_name]
        if missing:
            raise UserError(f"{fmu_path}: no variable(s) {', '.join(missing)}")
        super().__init__(fmu_path, variables, parameters)
        delta = (fmi2Real * 1)()
        self._fmu.fmi2GetReal(self._fmu.component, (fmi2ValueReference * 1)(by_name["delta"]), 1, delta)
        self._delta = delta[0]  # the communication step: the control period the FMU holds
        self._steps = 0
        self._lockup = [0.0, 0.0]
        self._inputs = (fmi2Real * len(INPUTS))()
        self._outputs = (fmi2Real * len(OUTPUTS))()
        component = self._component
        dll = self._fmu.dll
        self._set_arguments = (component, (fmi2ValueReference * len(INPUTS))(*[by_name[n] for n in INPUTS]),
                               ctypes.c_size_t(len(INPUTS)), self._inputs)
        self._get_arguments = (component, (fmi2ValueReference * len(OUTPUTS))(*[by_name[n] for n in OUTPUTS]),
                               ctypes.c_size_t(len(OUTPUTS)), self._outputs)
        self._set_real, self._get_real = _unconverted(dll, "fmi2SetReal"), _unconverted(dll, "fmi2GetReal")
        self._do_step = self._fmu._functions["fmi2DoStep"]
        self.signals: tuple[float, ...] = (float("nan"),) * len(self.SIGNALS)

    def step(self, y: float, v: float, a: float, p_A: float, p_B: float, y_nom: float,
             v_nom: float, a_nom: float, jerk_nom: float, jerk_measured: float | None = None,
             F_d: float = 0.0) -> float:
        """U from the true measurements at t_k (the FMU adds the sensor noise) and the nominal
        trajectory at t_k, as Controller.step; F_d is not used."""
        values = self._inputs
        values[0], values[1], values[2], values[3], values[4] = y, v, a, p_A, p_B
        values[5] = 0.0 if jerk_measured is None else jerk_measured
        values[6], values[7], values[8], values[9] = y_nom, v_nom, a_nom, jerk_nom
        if self._set_real(*self._set_arguments) > 1:
            raise PlantError("the controller FMU refused fmi2SetReal" + self._last_messages())
        status = self._do_step(self._component, self._steps * self._delta, self._delta, fmi2True)
        if status > 1 or self._get_real(*self._get_arguments) > 1:
            raise PlantError(f"the controller FMU returned {STATUS_LABELS[status]} from fmi2DoStep"
                             + self._last_messages())
        self._steps += 1
        outputs = self._outputs[:]
        self.signals = tuple(outputs[:len(self.SIGNALS)])
        self._lockup = outputs[len(self.SIGNALS):]
        return outputs[len(self.SIGNALS) - 1]

    @property
    def lockup(self) -> dict[str, int]:
        """The FMU's lock-up counts (LockupDetector.counts) after the last step."""
        episodes, longest = self._lockup
        return {"episodes": int(episodes), "longest_periods": int(longest)}
