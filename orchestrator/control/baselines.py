"""The controllers an engineer would use instead of the adaptive one (docs/baselines.md).

Each has the adaptive Controller's interface (``step`` with the same arguments, ``signals`` in the
order of Controller.SIGNALS, ``lockup``, ``tuning``, ``reset``), so the master loop, the metrics
and the studies run them unchanged. ``build_controller`` makes the controller of a mode.

- "pid": U = K_p (e + integral(e)/T_i + T_d e'), e = y_nom - y (m), e' = v_nom - v from the
  measured velocity (no differentiation of the position), gains ``pid_gains`` of the settings,
  or, when those are empty, by Ziegler-Nichols on the plant linearised at the operating point
  (hydrocyl.control.pid_tuning). The integral is frozen while U saturates in the direction of
  the error (conditional integration, the usual anti-windup).
- "feedforward": the textbook hydraulic servo loop,
  U = K_v U_v + K_p (e + integral(e)/T_i) - K_load (p_A - p_B/phi - F_d/A_A).
  U_v is the valve signal that, at the measured position and chamber pressures, keeps the
  rough model's load pressure p_A - p_B/phi still while the piston moves at the nominal
  velocity: the inverted orifice flow of eqs. 7-10, the rough model's U for the jerk 0 at
  v = v_nom (K_v = 1: the exact inversion with the rough model's parameters). PI on the
  position error e = y_nom - y, with the conditional integration of "pid". The load-pressure
  feedback takes the load pressure less the part the measured load F_d explains, (m a + F_f)/A_A,
  the pressure that accelerates the mass: it damps the hydraulic resonance as a leakage across
  the piston would, without fighting the load. Gains ``feedforward_gains`` = [K_v, K_p, T_i,
  K_load] of the settings.
- "model_exact": Broecker and Lemmen's flatness-based control with a perfect model. The position y
  is a flat output: eq. 6 differentiated once gives the jerk the pressures must produce,

      A_A (dp_A/dt - dp_B/dt / phi) = m j + dF_f/dt + dF_d/dt,

  and eqs. 7-10 turn that into U (RoughModel.valve_signal_and_jerk inverts exactly this with the
  model's m: U for the "rough-model jerk" j + (dF_f/dt + dF_d/dt)/m). The jerk j is the nominal
  jerk plus a stabilising feedback of the tracking errors in position, velocity and acceleration,
  j = y_N''' - P e' - D e'' - I e with the gains of eq. 15 (the scenario's poles): with an exact
  model the error obeys e''' + D e'' + P e' + I e = 0. dF_f/dt is eqs. 12-13 differentiated, with
  the bristle state z from an observer (eq. 12 integrated over each period with the measured
  velocity held, in closed form, from the known z = 0 at rest); dF_d/dt is the backward
  difference of the measured disturbance force. The inversion is made at the state predicted
  half a period ahead (``midpoint_state``): U is held over the period, and the jerk it gives at
  the period's midpoint is the period's mean jerk to second order, while the jerk at t_k differs
  from that mean to first order. All parameters are the plant's own.
- "model_rough": the same controller with the rough model's hydraulic parameters (the scenario's
  deliberate mismatch, e.g. mass and E_oil) and the friction parameters of models/plant.toml (the
  identified values, which differ from the plant only where a scenario overrides them).

Every baseline reads the measurements the master loop hands every controller: the scenario's
sensor noise on position, velocity, acceleration, both chamber pressures and F_d alike.
"""
from __future__ import annotations

import math
from typing import Mapping

from hydrocyl.control.controller import ADAPTIVE_MODES, Controller, ControllerSettings, LockupDetector
from hydrocyl.control.pid import pid_gains
from hydrocyl.control.pid_tuning import ValvePidGains, ziegler_nichols_gains
from hydrocyl.control.rough_model import ROUGH_MODEL_PARAMETERS, RoughModel
from hydrocyl.models.parameters import default_parameters

FRICTION_PARAMETERS = ("sigma_0", "sigma_1", "F_C", "F_S", "F_v", "v_s")


def build_controller(settings: ControllerSettings, rough_parameters: Mapping[str, float],
                     plant_parameters: Mapping[str, float]):
    """The controller of ``settings.mode``: the adaptive Controller with the rough model, or a
    baseline. rough_parameters: the rough model's (ROUGH_MODEL_PARAMETERS); plant_parameters:
    every plant parameter of the run, with its start state (Scenario.plant_parameters)."""
    mode = settings.mode
    if mode in ADAPTIVE_MODES:
        return Controller(settings, RoughModel(rough_parameters))
    if mode == "pid":
        return ValvePid(settings, plant_parameters)
    if mode == "feedforward":
        return FeedforwardServo(settings, RoughModel(rough_parameters))
    if mode == "model_exact":
        hydraulics = {k: plant_parameters[k] for k in ROUGH_MODEL_PARAMETERS}
        friction = {k: plant_parameters[k] for k in FRICTION_PARAMETERS}
    else:
        hydraulics = dict(rough_parameters)
        defaults = default_parameters()
        friction = {k: defaults[k] for k in FRICTION_PARAMETERS}
    return FlatnessController(settings, RoughModel(hydraulics), friction)


def _nan_signals() -> tuple[float, ...]:
    return (math.nan,) * len(Controller.SIGNALS)


class _PositionLoop:
    """What "pid" and "feedforward" share: the integral of the position error e = y_nom - y,
    frozen while U saturates in the direction of the error (conditional integration), and the
    signals they report (the observed jerk; no jerk is desired or deformed, so nothing can lock
    up). ``close`` saturates a step's unsaturated U and keeps the state."""

    SIGNALS, SIGNAL_UNITS = Controller.SIGNALS, Controller.SIGNAL_UNITS
    lockup = property(lambda self: {"episodes": 0, "longest_periods": 0})

    def __init__(self, settings: ControllerSettings, U_max: float) -> None:
        self.settings = settings
        self.U_max = float(U_max)
        self.reset()

    def reset(self) -> None:
        self._integral = 0.0  # integral of e (m s)
        self._previous_acceleration: float | None = None
        self.signals = _nan_signals()

    def integral_with(self, error: float) -> float:
        """The integral of e including this period's error (m s)."""
        return self._integral + error * self.settings.delta

    def close(self, unsaturated: float, error: float, a: float) -> float:
        U = max(-self.U_max, min(self.U_max, unsaturated))
        if U == unsaturated or (U > 0.0) != (error > 0.0):
            self._integral += error * self.settings.delta
        previous = self._previous_acceleration
        observed = 0.0 if previous is None else (a - previous) / self.settings.delta
        self._previous_acceleration = a
        self.signals = (math.nan, observed, math.nan, 1.0, 0.0, U)
        return U


class ValvePid(_PositionLoop):
    """The "pid" baseline (module docstring): the settings' pid_gains, or Ziegler-Nichols'."""

    def __init__(self, settings: ControllerSettings, plant_parameters: Mapping[str, float]) -> None:
        self.tuned: ValvePidGains | None = None
        if settings.pid_gains:
            self.K_p, self.T_i, self.T_d = settings.pid_gains
        else:
            self.tuned = ziegler_nichols_gains(plant_parameters, settings.delta, settings.valve_delay)
            self.K_p, self.T_i, self.T_d = self.tuned.K_p, self.tuned.T_i, self.tuned.T_d
        super().__init__(settings, plant_parameters["U_max"])

    @property
    def tuning(self) -> dict[str, float]:
        """The Ziegler-Nichols gains tuned for the run's plant (ValvePidGains, SI); empty when
        the settings gave the gains."""
        return self.tuned._asdict() if self.tuned is not None else {}

    def step(self, y: float, v: float, a: float, p_A: float, p_B: float, y_nom: float,
             v_nom: float, a_nom: float, jerk_nom: float, jerk_measured: float | None = None,
             F_d: float = 0.0) -> float:
        """U for the next period (arguments as Controller.step; only y, v, a and the nominal
        position and velocity are used, a only for the reported observed jerk)."""
        error = y_nom - y
        unsaturated = self.K_p * (error + self.integral_with(error) / self.T_i + self.T_d * (v_nom - v))
        return self.close(unsaturated, error, a)


class FeedforwardServo(_PositionLoop):
    """The "feedforward" baseline (module docstring): velocity feedforward through the rough
    model's inverted orifice flow, PI on the position, load-pressure feedback."""

    tuning = property(lambda self: {}, doc="nothing tuned for the plant: the gains are the settings'")

    def __init__(self, settings: ControllerSettings, model: RoughModel) -> None:
        self.model = model
        self.K_v, self.K_p, self.T_i, self.K_load = settings.feedforward_gains
        super().__init__(settings, model.U_max)

    def step(self, y: float, v: float, a: float, p_A: float, p_B: float, y_nom: float,
             v_nom: float, a_nom: float, jerk_nom: float, jerk_measured: float | None = None,
             F_d: float = 0.0) -> float:
        """U for the next period (arguments as Controller.step; reads y, p_A, p_B, F_d, the
        nominal position and velocity, and a for the reported observed jerk only)."""
        model = self.model
        error = y_nom - y
        velocity_signal, _ = model.valve_signal_and_jerk(0.0, y, v_nom, p_A, p_B)
        accelerating_pressure = p_A - p_B / model.phi - F_d / model.A_A
        unsaturated = (self.K_v * velocity_signal - self.K_load * accelerating_pressure
                       + self.K_p * (error + self.integral_with(error) / self.T_i))
        return self.close(unsaturated, error, a)


class FlatnessController:
    """The "model_exact" / "model_rough" baselines (module docstring)."""

    SIGNALS, SIGNAL_UNITS = Controller.SIGNALS, Controller.SIGNAL_UNITS

    def __init__(self, settings: ControllerSettings, model: RoughModel,
                 friction: Mapping[str, float]) -> None:
        self.settings = settings
        self.model = model
        self.friction = {k: float(friction[k]) for k in FRICTION_PARAMETERS}
        self.gains = pid_gains(settings.poles)
        self.reset()

    lockup = property(lambda self: self._lockup.counts,
                      doc="opposing desired and observed jerks, as Controller's (LockupDetector)")
    tuning = property(lambda self: {}, doc="nothing tuned: the gains are eq. 15's, as Controller's")

    def reset(self) -> None:
        self.z = 0.0  # observed bristle deflection (m): the plant starts at rest with z = 0
        self._previous_acceleration: float | None = None
        self._previous_disturbance: float | None = None
        self._lockup = LockupDetector(self.settings.lockup_bar)
        self.signals = _nan_signals()

    def friction_rate(self, v: float, a: float) -> float:
        """dF_f/dt (N/s) of eqs. 12-13 at the observed z, velocity v and acceleration a."""
        f = self.friction
        sigma_0 = f["sigma_0"]
        decay = math.exp(-abs(v) / f["v_s"])
        g = f["F_C"] + f["F_S"] * decay
        sign = (v > 0.0) - (v < 0.0)
        dz = v - sigma_0 * abs(v) * self.z / g
        dg = -f["F_S"] / f["v_s"] * decay * sign * a
        d_w = (sign * a * self.z + abs(v) * dz) / g - abs(v) * self.z * dg / (g * g)
        ddz = a - sigma_0 * d_w
        return sigma_0 * dz + f["sigma_1"] * ddz + f["F_v"] * a

    def advance_observer(self, v: float) -> None:
        """z over one period with v held: z' = v - c z, c = sigma_0 |v| / g(v), solved exactly."""
        f = self.friction
        c = f["sigma_0"] * abs(v) / (f["F_C"] + f["F_S"] * math.exp(-abs(v) / f["v_s"]))
        if c == 0.0:
            self.z += v * self.settings.delta
        else:
            steady = v / c
            self.z = steady + (self.z - steady) * math.exp(-c * self.settings.delta)

    def midpoint_state(self, commanded: float, jerk: float, y: float, v: float, a: float,
                       p_A: float, p_B: float) -> tuple[float, float, float, float]:
        """(y, v, p_A, p_B) predicted half a period ahead: the motion by its Taylor series with
        the piston's jerk ``jerk`` (the desired one), the pressures by eqs. 7-8 under the valve
        signal that gives the commanded model jerk at t_k."""
        h = 0.5 * self.settings.delta
        U_now, _ = self.model.valve_signal_and_jerk(commanded, y, v, p_A, p_B)
        dp_A, dp_B = self.model.pressure_rates(U_now, y, v, p_A, p_B)
        return (y + h * (v + h * (0.5 * a + h * jerk / 6.0)), v + h * (a + 0.5 * h * jerk),
                p_A + h * dp_A, p_B + h * dp_B)

    def step(self, y: float, v: float, a: float, p_A: float, p_B: float, y_nom: float,
             v_nom: float, a_nom: float, jerk_nom: float, jerk_measured: float | None = None,
             F_d: float = 0.0) -> float:
        """U for the next period (arguments as Controller.step, F_d the measured disturbance, N)."""
        P, D, I = self.gains
        delta = self.settings.delta
        desired = jerk_nom - P * (v - v_nom) - D * (a - a_nom) - I * (y - y_nom)
        previous = self._previous_acceleration
        observed = 0.0 if previous is None else (a - previous) / delta
        self._previous_acceleration = a
        self._lockup.update(desired, observed)
        previous_force = self._previous_disturbance
        disturbance_rate = 0.0 if previous_force is None else (F_d - previous_force) / delta
        self._previous_disturbance = F_d
        commanded = desired + (self.friction_rate(v, a) + disturbance_rate) / self.model.m
        midpoint = self.midpoint_state(commanded, desired, y, v, a, p_A, p_B)
        U, _ = self.model.valve_signal_and_jerk(commanded, *midpoint)
        self.advance_observer(v)
        self.signals = (desired, observed, commanded, 1.0, 0.0, U)
        return U
