"""The co-simulation master: steps the plant FMU every control period and closes the loop.

Per control step k at t_k = k delta: set the disturbance F_d(t_k), read the plant's outputs,
add the seeded sensor noise to what the controller measures (position, quantised as an encoder
reads it, velocity, acceleration, both chamber pressures and F_d; hydrocyl.control.noise), let
the controller turn the measurements and the nominal trajectory into a valve signal U (eqs.
14-18 and 1-5), set U, and advance the FMU by delta with U and F_d held (zero-order hold). With
a computation delay of control_delay periods, the U computed at t_k reaches the valve at
t_(k + control_delay) and the valve holds its previous value meanwhile (0 at the start).
That order of calls is Gauss-Seidel's, the default; under the Jacobi master (``master =
"jacobi"``, ControllerSettings.master) the plant's outputs at t_k are read before F_d(t_k) and
U are set, as a Jacobi master reads every FMU's outputs before it sets any input, and the U
computed at t_k reaches the valve at t_(k + 1 + control_delay); F_d(t_0) and U = 0 are set
before the first outputs are read, as a Jacobi master's initial transfer does. The semantics of
the third-party masters (``master = "libcosim"`` or ``"fmpy"``, MasterSemantics) are Jacobi's
with their clock, which gives the communication points the plant steps from (the nominal
trajectory and F_d stay those of t_k = k delta, as the scenario FMU counts its steps), and with
fmpy's start from connections at zero (the plant's first step gets U = 0 and F_d = 0, the
controller's first call zeros for every measurement and the nominal trajectory); OMSimulator's
(``master = "omsimulator"``) is Gauss-Seidel's order of calls with the U computed at t_k at the
valve at t_(k + 1 + control_delay), on its clock.
Every plant output (the true values, without the sensor noise), the nominal trajectory and the
controller's signals are recorded at each t_k; the column U is the valve signal the plant got
over [t_k, t_k+1], so with a delay it is the controller's U of ControllerSettings.valve_delay rows earlier.
"""
from __future__ import annotations

import math
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from collections import deque
from itertools import repeat
from math import floor
from pathlib import Path
from typing import Sequence

import numpy as np

from hydrocyl.control.baselines import build_controller
from hydrocyl.control.controller import Controller
from hydrocyl.errors import UserError
from hydrocyl.paths import DEFAULT_FMU
from hydrocyl.cosim.controller_fmu import FmuController, controller_parameters
from hydrocyl.cosim.plant import OUTPUTS, FmuPlant, PlantError
from hydrocyl.control.noise import CHANNELS, channel_key, standard_normals
from hydrocyl.cosim.recorder import MemoryRecorder, Recorder
from hydrocyl.cosim.scenario import Scenario, SensorNoise

NOMINAL = ("y_nom", "v_nom", "a_nom", "jerk_nom")
NOMINAL_UNITS = ("m", "m/s", "m/s2", "m/s3")


@dataclass
class RunResult:
    """What a closed-loop run recorded, one row per control step (t_k, before the step).

    ``columns`` maps a signal name to its unit; ``data`` holds one array per signal, all of the
    same length (shorter than planned when the run failed or was interrupted), or nothing for a
    run streamed to recorders. ``status`` is
    "completed", "failed" or "interrupted"; ``message`` says why when not completed.
    ``lockup`` holds the controller's lock-up counts (LockupDetector.counts, docs/lockup.md),
    ``tuning`` the gains it computed for the run's plant (the "pid" baseline's; else empty).
    ``noise`` names the noise case the run applied (hydrocyl.cosim.scenario.NOISE_CASES; "none"
    for a noise-free run).
    """

    scenario: str
    mode: str
    noisy: bool
    columns: dict[str, str]
    data: dict[str, np.ndarray]
    status: str = "completed"
    message: str = ""
    plant_messages: list[str] = field(default_factory=list)
    lockup: dict[str, int] = field(default_factory=lambda: {"episodes": 0, "longest_periods": 0})
    tuning: dict[str, float] = field(default_factory=dict)
    recorded_steps: int | None = None
    noise: str = "none"

    @property
    def steps(self) -> int:
        """Steps recorded: the length of ``data``, or, for a run streamed to recorders (empty
        ``data``), what the loop handed them."""
        return len(self.data["time"]) if "time" in self.data else (self.recorded_steps or 0)


class SignalLatch:
    """Latches SIGINT and SIGTERM instead of acting on them, while ``deferring()`` is active.

    A handler that raised an exception could fire anywhere, also inside a ctypes callback of
    the FMU's logger, where ctypes swallows it, or while the files of a run are written; a
    latched signal is seen by the loop between two control steps, which ends the run with what
    it recorded, and by whoever writes the files afterwards. Handlers are installed only in
    the main thread (the signal module's rule); nested ``deferring()`` share one installation.
    """

    def __init__(self) -> None:
        self.received: str | None = None
        self._depth = 0
        self._previous: dict = {}

    def _handler(self, signum, frame) -> None:
        if self.received is None:
            self.received = signal.Signals(signum).name

    @contextmanager
    def deferring(self):
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        if self._depth == 0:
            self.received = None
            self._previous = {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}
        self._depth += 1
        try:
            yield self
        finally:
            self._depth -= 1
            if self._depth == 0:
                for s, h in self._previous.items():
                    signal.signal(s, h)


SIGNALS = SignalLatch()


def simulate(scenario: Scenario, *, mode: str | None = None, noisy: bool = False,
             fmu: str | Path = DEFAULT_FMU, progress: bool = False,
             recorders: Sequence[Recorder] | None = None,
             controller_fmu: str | Path | None = None) -> RunResult:
    """Run one closed-loop scenario and return what it recorded.

    mode overrides the scenario's controller mode (hydrocyl.control.controller.MODES); noisy
    applies the scenario's seeded sensor noise, that of its noise case (Scenario.sensor_noise,
    Scenario.with_noise_case). Without ``recorders`` the run is kept in memory
    (RunResult.data); with them, each block of steps goes to every recorder and RunResult.data
    stays empty, so memory does not grow with the duration. A plant that refuses its parameters
    raises PlantError (nothing ran); a plant failure while stepping, a recorder's OSError (a full
    disk), or SIGINT/SIGTERM ends the run early with everything recorded up to then (see
    RunResult.status). ``controller_fmu``: the controller FMU (hydrocyl.cosim.controller_fmu)
    in place of the Python controller, for the adaptive modes; it applies the sensor noise
    itself.
    """
    return ClosedLoop(scenario, mode=mode, noisy=noisy, fmu=fmu,
                      controller_fmu=controller_fmu).run(progress, recorders=recorders)


class ClosedLoop:
    """One closed-loop run: constructing it does the per-run set-up (controller, plant FMU
    instance), ``run`` steps it once. The nominal trajectory, the disturbance and the sensor
    noise are evaluated block by block of ``BLOCK_STEPS`` steps as the run goes (the same values
    as for the whole run at once: element-wise functions, a counter-based noise generator).

    ``stepping_seconds`` is the wall-clock time of the stepping (with the evaluation of those
    blocks and the recorders' work; what ``hydrocyl bench loop`` compares with bare FMU
    stepping), set by ``run``.
    """

    def __init__(self, scenario: Scenario, *, mode: str | None = None, noisy: bool = False,
                 fmu: str | Path = DEFAULT_FMU, controller_fmu: str | Path | None = None) -> None:
        if mode is not None:
            scenario = scenario.with_mode(mode)
        self.scenario = scenario
        self.noisy = noisy
        settings = scenario.controller
        self.steps = control_steps(scenario.duration, settings)
        if self.steps < 1:
            raise UserError(f"{scenario.name}: duration = {scenario.duration:g} s is shorter than one "
                            f"control period (delta = {settings.delta:g} s): the run would have no step")
        self.columns = run_columns()
        if controller_fmu is None:
            self.controller = build_controller(settings, scenario.rough_model_parameters(),
                                               scenario.plant_parameters())
        else:
            self.controller = FmuController(controller_parameters(scenario, noisy), controller_fmu)
        self.stepping_seconds = math.nan
        self.plant = FmuPlant(fmu, scenario.plant_overrides(), scenario.variables)

    def run(self, progress: bool = False, recorders: Sequence[Recorder] | None = None) -> RunResult:
        """Step through the scenario, close the plant, and return what was recorded (see
        ``simulate`` for ``recorders``)."""
        scenario, plant, controller = self.scenario, self.plant, self.controller
        if plant is None:
            raise RuntimeError("a ClosedLoop runs once: its plant instance is freed at the end")
        self.plant = None
        memory = MemoryRecorder() if recorders is None else None
        recorders = [memory] if memory is not None else list(recorders)
        for recorder in recorders:
            recorder.start(self.columns)
        settings = scenario.controller
        delta, steps = settings.delta, self.steps
        use_analytic_jerk = settings.jerk_source == "analytic"
        # (a controller that applies the sensor noise itself gets the true measurements)
        inputs = _BlockInputs(scenario, self.noisy and not getattr(controller, "APPLIES_SENSOR_NOISE",
                                                                  False))
        resolution = inputs.position_resolution
        # the U computed but not yet at the valve, oldest first (valve_delay of them)
        delay = settings.valve_delay
        semantics = settings.semantics
        jacobi, zero_start = semantics.order == "jacobi", semantics.start == "zeros"
        clock = _Clock(semantics.clock, delta)
        pending = deque([0.0] * delay)
        pending_append, pending_pop = pending.append, pending.popleft
        # Recorded row after row into flat lists of floats, one block at a time: keeping a list
        # or tuple per step alive would make the garbage collector walk them all again and again.
        measured_flat: list[float] = []
        signals_flat: list[float] = []
        record_measured, record_signals = measured_flat.extend, signals_flat.extend
        set_inputs, read_outputs, control = plant.set_inputs, plant.outputs, controller.step
        advance, set_rate = plant.step, plant.set_disturbance_rate
        status, message, done, U = "completed", "", 0, 0.0
        block_start, block, recorded = 0, None, 0
        bar = _progress_bar(steps, f"{scenario.name} {settings.mode}", progress)
        start = time.perf_counter()
        try:
            with SIGNALS.deferring() as latch:
                for block_start in range(0, steps, BLOCK_STEPS):
                    block = inputs.block(block_start, min(block_start + BLOCK_STEPS, steps))
                    measured_flat.clear()
                    signals_flat.clear()
                    # a first-order hold of F_d: its derivative at t_k, set with F_d(t_k)
                    rates = None if block.disturbance_rates is None else iter(block.disturbance_rates.tolist())
                    # The per-step path works on Python floats and lists: indexing numpy arrays
                    # row by row and numpy scalar arithmetic cost several times the plant's step.
                    # the plant steps from a communication point of the master's clock
                    times = block.times.tolist()
                    points, step_sizes = clock.block(block_start, times)
                    for t, point, step, F_d, (y_n, v_n, a_n, j_n), (dy, dv, da, dp_A, dp_B, dF) in zip(
                            times, points, step_sizes, *block.per_step()):
                        if latch.received:
                            status, message = "interrupted", f"interrupted by {latch.received}"
                            break
                        rate = None if rates is None else next(rates)
                        if not jacobi:
                            set_inputs(U, F_d)  # F_d(t_k), U held from the previous period
                            if rate is not None:
                                set_rate(rate)
                        elif done == 0:
                            if zero_start:  # every connection 0 before the first step
                                F_d = y_n = v_n = a_n = j_n = 0.0
                            set_inputs(U, F_d)  # the start's U = 0 and F_d(t_0)
                        measured = read_outputs()[:]
                        record_measured(measured)
                        y, v, a, jerk, p_A, p_B, _, _ = (measured if done or not zero_start
                                                         else (0.0,) * len(measured))
                        y_measured = y + dy
                        if resolution:
                            y_measured = resolution * floor(y_measured / resolution + 0.5)
                        sensed = (y_measured, v + dv, a + da, p_A + dp_A, p_B + dp_B, F_d + dF)
                        U = control(y_measured, v + dv, a + da, p_A + dp_A, p_B + dp_B, y_n, v_n,
                                    a_n, j_n, jerk if use_analytic_jerk else None, F_d + dF)
                        if U - U != 0.0:  # NaN or infinite: never sent to the valve
                            record_signals(controller.signals)
                            status = "failed"
                            message = _non_finite(t, sensed, jerk, (y_n, v_n, a_n, j_n), controller)
                            break
                        if delay:
                            pending_append(U)
                            U = pending_pop()
                            record_signals(controller.signals[:-1])
                            record_signals((U,))
                        else:
                            record_signals(controller.signals)
                        set_inputs(U, F_d)
                        if jacobi and rate is not None:
                            set_rate(rate)
                        advance(point, step)
                        done += 1
                        if bar is not None and done % 100 == 0:
                            bar.update(100)
                    if status != "completed":
                        break
                    _record(recorders, block.recorded(measured_flat, signals_flat, done - block_start))
                    recorded, block = done, None
        except PlantError as error:
            status, message = "failed", str(error)
        except (ArithmeticError, ValueError) as error:  # the controller's arithmetic broke down
            status = "failed"
            message = f"the controller failed at t = {done * delta:.6g} s: {type(error).__name__}: {error}"
        except OSError as error:  # a recorder could not write (a full disk): keep what it has
            status, block = "failed", None
            message = _write_failure(recorded, error)
        finally:
            self.stepping_seconds = time.perf_counter() - start
            if bar is not None:
                bar.close()
            plant_messages = list(plant.messages)
            plant.close()
            if isinstance(controller, FmuController):
                controller.close()

        if block is not None:
            # A step that failed recorded its measurements before the failure: keep them.
            kept = min(done - block_start + (status == "failed"), len(block))
            try:
                _record(recorders, block.recorded(measured_flat, signals_flat, kept))
                recorded += kept
            except OSError as error:
                status = "failed"
                message = (message + "; " if message else "") + _write_failure(recorded, error)
        return RunResult(scenario=scenario.name, mode=settings.mode, noisy=self.noisy,
                         columns=dict(self.columns), data=memory.data() if memory else {},
                         status=status, message=message, plant_messages=plant_messages,
                         recorded_steps=recorded, lockup=controller.lockup,
                         tuning=controller.tuning,
                         noise=scenario.noise_case if self.noisy else "none")


def _non_finite(t: float, sensed, jerk: float, nominal, controller) -> str:
    """Why the valve signal is not finite: the first input of the step or signal of the
    controller that is not, by name (the run stops before sending it). sensed: the measured
    y, v, a, p_A, p_B, F_d as the controller got them (with the sensor noise)."""
    named = [(f"{name} (measured, with the sensor noise)", value)
             for name, value in zip(("y", "v", "a", "p_A", "p_B", "F_d"), sensed)]
    named.insert(3, ("jerk (measured)", jerk))
    named += list(zip(NOMINAL, nominal))
    culprit = next((f"{name} = {value}" for name, value in named if not math.isfinite(value)), "")
    if not culprit:  # the controller's own arithmetic (a baseline leaves unused signals NaN)
        signals = dict(zip(controller.SIGNALS, controller.signals))
        culprit = (f"the controller's valve signal U = {signals['U']} (its signals that are not "
                   f"finite: {', '.join(n for n, x in signals.items() if not math.isfinite(x))})")
    return (f"a value that is not finite at t = {t:.6g} s: {culprit}; the run stops rather than "
            "send the valve a non-finite signal")


BLOCK_STEPS = 4096
"""Steps per block handed to the recorders: large enough that the per-block work (evaluating
the inputs, converting, writing) is spread thin, small enough to be negligible memory."""


def control_steps(duration: float, settings) -> int:
    """The control steps of a run of ``duration`` s (ControllerSettings ``settings``): duration
    / delta, rounded; on the clock of the steps added up (MasterSemantics.clock "sum"), the
    steps that sum takes to reach the duration."""
    if settings.semantics.clock != "sum":
        return int(round(duration / settings.delta))
    time, steps = 0.0, 0
    while time < duration:
        time, steps = time + settings.delta, steps + 1
    return steps


class _Clock:
    """A master's clock (MasterSemantics.clock), block by block: the communication point of
    each step and the step size it hands the plant (s). On the clock of nanoseconds both are
    libcosim's conversions of its integer times to seconds (cosim/time.hpp): the point
    count / 1e9, the step the difference of the points it joins; on the sum of differences
    (OMSimulator) the step is the difference of the summed points it joins."""

    def __init__(self, kind: str, delta: float) -> None:
        self.kind, self.delta = kind, delta
        self.nanoseconds = round(delta * 1e9)
        self._next = 0.0  # the sum's next point

    def block(self, start: int, times: list[float]) -> tuple[list[float], list[float] | repeat]:
        """The points and steps of the block of steps from ``start`` at ``times`` (t_k = k
        delta, which the clock of multiples hands on as they are)."""
        if self.kind == "multiples":
            return times, repeat(self.delta)
        if self.kind == "nanoseconds":
            ends = np.arange(start, start + len(times) + 1, dtype=np.int64) * self.nanoseconds / 1e9
            return ends[:-1].tolist(), np.diff(ends).tolist()
        points = []
        for _ in range(len(times) + 1):
            points.append(self._next)
            self._next += self.delta
        self._next = points.pop()  # the block's end: the next block's first point
        if self.kind == "sum":
            return points, repeat(self.delta)
        return points, [end - point for point, end in zip(points, points[1:] + [self._next])]


def _write_failure(recorded: int, error: OSError) -> str:
    return (f"writing the results failed ({error.strerror or error}); "
            f"the {recorded} steps before were kept")


def run_columns() -> dict[str, str]:
    """The recorded signals of a run, name -> unit, in the order of the CSV's columns."""
    columns = {"time": "s"} | {name: _UNITS[name] for name in OUTPUTS} | {"F_d": "N"}
    columns |= dict(zip(NOMINAL, NOMINAL_UNITS))
    return columns | {name: Controller.SIGNAL_UNITS[name] for name in Controller.SIGNALS}


def _record(recorders, block: dict[str, np.ndarray]) -> None:
    if len(block["time"]):
        for recorder in recorders:
            recorder.record(block)


class _BlockInputs:
    """The loop's inputs for steps [start, stop): times, nominal trajectory, disturbance and
    sensor noise, the same numbers as for all steps at once."""

    def __init__(self, scenario: Scenario, noisy: bool) -> None:
        self.delta = scenario.controller.delta
        self.trajectory = scenario.trajectory
        self.disturbance = scenario.disturbance
        self.first_order_hold = scenario.controller.disturbance_hold == "first"
        self.noise = _SensorNoise(scenario.sensor_noise) if noisy else None
        self.position_resolution = self.noise.resolution if self.noise is not None else 0.0

    def block(self, start: int, stop: int) -> "_Block":
        times = np.arange(start, stop) * self.delta
        nominal = np.column_stack(self.trajectory.evaluate_array(times))
        disturbance = np.asarray(self.disturbance.force(times), dtype=float)
        noise = self.noise.block(start, stop) if self.noise is not None else None
        rates = (np.asarray(self.disturbance.rate(times), dtype=float) if self.first_order_hold
                 else None)
        return _Block(times, nominal, disturbance, noise, rates)


@dataclass
class _Block:
    times: np.ndarray
    nominal: np.ndarray
    disturbance: np.ndarray
    noise: list[tuple[float, ...]] | None  # per step, the noise of each channel of CHANNELS
    disturbance_rates: np.ndarray | None  # dF_d/dt, N/s, with the first-order hold

    def __len__(self) -> int:
        return len(self.times)

    def per_step(self):
        """Per step: F_d, the nominal (y, v, a, jerk) and the noise of each channel."""
        noise = repeat((0.0,) * len(CHANNELS)) if self.noise is None else self.noise
        return self.disturbance.tolist(), self.nominal.tolist(), noise

    def recorded(self, measured_flat: list[float], signals_flat: list[float],
                 kept: int) -> dict[str, np.ndarray]:
        """The block's first ``kept`` steps as one array per column (NaN where a step did not
        get to record a value)."""
        outputs = _rows_to_array(measured_flat, kept, len(OUTPUTS))
        signals = _rows_to_array(signals_flat, kept, len(Controller.SIGNALS))
        data = {"time": self.times[:kept]}
        data |= {name: outputs[:, i] for i, name in enumerate(OUTPUTS)}
        data["F_d"] = self.disturbance[:kept]
        data |= {name: self.nominal[:kept, i] for i, name in enumerate(NOMINAL)}
        return data | {name: signals[:, i] for i, name in enumerate(Controller.SIGNALS)}


def _rows_to_array(flat: list[float], kept: int, width: int) -> np.ndarray:
    """The first ``kept`` rows of ``width`` values recorded one after the other in ``flat``, as a
    (kept, width) array, NaN where a row was not recorded."""
    recorded = min(kept, len(flat) // width)
    array = np.full((kept, width), np.nan)
    array[:recorded] = np.fromiter(flat, float, recorded * width).reshape(recorded, width)
    return array


class _SensorNoise:
    """The seeded white noise of every channel of CHANNELS (hydrocyl.control.noise, std times the
    standard normal of the step), block by block: the noise of step k depends on the seed, the
    channel and k alone. Channels with std 0 get 0 (a NaN std is drawn, so that the loop sees it
and fails the run instead of running noise-free). ``resolution`` (m, 0 = none) is the position
    sensor's, applied to the noisy position in the loop."""

    def __init__(self, noise: SensorNoise) -> None:
        stds = (noise.position_std, noise.velocity_std, noise.acceleration_std,
                noise.pressure_std, noise.pressure_std, noise.force_std)
        self.channels = [(column, channel_key(noise.seed, column), std)
                         for column, std in enumerate(stds) if std != 0.0]
        self.resolution = noise.position_resolution

    def block(self, start: int, stop: int) -> list[tuple[float, ...]]:
        columns = [[0.0] * (stop - start) for _ in CHANNELS]
        for column, key, std in self.channels:
            columns[column] = [std * n for n in standard_normals(key, start, stop)]
        return list(zip(*columns))


def _progress_bar(steps: int, label: str, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm
    # disable=None: shown on a terminal only, silent in logs and pipes.
    return tqdm(total=steps, desc=label, unit="step", unit_scale=True, disable=None, leave=False)


def _plant_units() -> dict[str, str]:
    from hydrocyl.models.parameters import units
    return units()


_UNITS = _plant_units()
