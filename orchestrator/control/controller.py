"""The adaptive controller of the paper, one call per control period (docs/controller.md; the
choices the paper leaves open: docs/reading-the-paper.md#the-controller).

Per step k (period delta) with the measurements y, v, a, p_A, p_B at t_k and the nominal
y_N ... y_N''' at t_k:

1. desired jerk j_d,k by the PID^var law (eqs. 14-15);
2. observed jerk j_r,k: by default the backward difference (a_k - a_{k-1}) / delta, the mean
   jerk over the last period; or the plant's analytic jerk output at t_k ("analytic");
3. commanded jerk j_c,k: in mode "none" j_d,k itself; in "fixed" the adaptive deformation
   (eqs. 1-5) j_c,k = S_k j_c,k-1 with S_k = S(j_d,k) S(j_r,k)^{-1}; in "varying" the same on
   the finite-memory Caputo derivatives of order 2 + beta (eq. 17, beta by eq. 18) of the three
   jerk histories, then j_c,k recovered from the deformed derivative;
4. U = the rough model's valve signal for j_c,k (eq. 16), saturated.

Timing. j_r,k is the plant's response over [t_{k-1}, t_k] to U_{k-1}, i.e. to j_c,k-1; eq. 1
maps that observed response onto the desired one and applies the same map to the input that
produced it. The response is matched against the *current* desired value j_d,k, not the
j_d,k-1 that j_c,k-1 was made for: if the unknown map f (rough model + plant) varies slowly,
S_k f(j_c,k-1) = j_d,k makes f(S_k j_c,k-1) ~ j_d,k, which is what the next period needs;
matching j_d,k-1 would aim one period behind. In the varying mode the histories are aligned the
same way: observed (newest j_r,k), desired (newest j_d,k), commanded (newest j_c,k-1).

First step. There is no previous acceleration: the loop takes the plant to have been at rest
before t_0 (the nominal trajectories start at rest), so a_{-1} = a_0 and j_r,0 = 0 (or the
analytic jerk), and j_c,-1 = 0 with zero histories. With j_r,0 = 0 eq. 1 then yields
j_c,0 = j_d,0 exactly (an observed 0 for a commanded 0 is the identity pair), so the first
command is the rough model's own answer; ||S_0 - I|| is reported as computed.

Valve saturation (anti-windup). The history of commanded jerks (the input side of f) holds the
jerk the rough model expects from the U actually sent: equal to j_c,k unless U saturated (or no
valve signal gives j_c,k, see RoughModel.valve_signal_and_jerk), so the deformation does not keep
growing an input the valve cannot deliver.

Signals after each step, as the tuple ``signals`` in the order of SIGNALS (units in
SIGNAL_UNITS) and as attributes of those names: jerk_desired j_d,k, jerk_observed j_r,k,
jerk_commanded j_c,k (before saturation), beta (1 outside "varying"), S_minus_I_norm
||S_k - I||_F over the whole 2(n+2) = 6 square matrix (0 in "none", where no deformation is
applied; in "varying" it is that of the deformation of the fractional values), U (the valve
signal returned).

The per-step path uses Python floats and the n = 1 closed forms of ``symplectic`` (tested
against the general matrices there); eq. 17's sums are ``fractional.fractional_value`` written
out in place, the same products summed in the same order.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from operator import mul

from hydrocyl.models import ranges
from hydrocyl.control.fractional import AdaptiveOrder, History
from hydrocyl.control.pid import check_poles, pid_gains
from hydrocyl.control.rough_model import RoughModel
from hydrocyl.control.symplectic import deformation_distance_1d, deformed_input_1d

# The modes of this module's Controller; the baselines (hydrocyl.control.baselines) add theirs.
ADAPTIVE_MODES = ("none", "fixed", "varying")
BASELINE_MODES = ("pid", "feedforward", "model_exact", "model_rough")
MODES = ADAPTIVE_MODES + BASELINE_MODES
JERK_SOURCES = ("difference", "analytic")
DUMMY_SCALINGS = ("weights", "constant")
# A lock-up episode (docs/lockup.md): the observed jerk opposes the desired one with
# |observed| above the lock-up threshold for at least this many consecutive control periods.
# Sensor noise alone makes short runs of opposition: without the deformation (modes none,
# model_exact, model_rough) the shipped noisy scenarios reach at most 5 periods (`hydrocyl
# reproduce`, lockup.longest_periods); noise-free, the runs of the lock-up map
# (models/sweeps/lockup.toml) mostly have no run of opposition longer than 2 periods or one of
# 11 or more. 10 periods (half the memory T) is twice what noise alone gives.
LOCKUP_STEPS = 10
# The fixed jerk threshold of the lock-up count (m/s^3, docs/lockup.md#definition-and-detection):
# the jerk scale of the shipped tasks (the jerk that compensates the 200 N, 2 Hz disturbance on
# 50 kg) and the default d, so that raising d no longer raises the bar of the count.
LOCKUP_THRESHOLD = 50.0
DISTURBANCE_HOLDS = ("zero", "first")


@dataclass(frozen=True)
class MasterSemantics:
    """How a master runs the loop (docs/sensors.md#the-master-semantics).

    order: "gauss_seidel" (F_d(t_k) and U set before the plant's outputs are read and it steps),
      "jacobi" (every output at t_k read before any input is set; U one period later) or
      "dependencies" (every FMU stepped from t_k, then the connections applied in the order of
      the outputs' declared dependencies: F_d(t_k) set before the plant's outputs are read, as
      Gauss-Seidel, and U one period later, as Jacobi).
    start: what the connections hold before the first step: "outputs" (the outputs at the
      start, transferred: U = 0 and F_d(t_0) to the plant, the plant's outputs and the
      nominal trajectory of t_0 to the controller) or "zeros" (every connection 0: the
      plant's first step gets U = 0 and F_d = 0, the controller's first call zeros).
    clock: the communication points the plant steps from: "multiples" (k delta), "nanoseconds"
      (an integer count of nanoseconds, k round(delta / 1 ns), in seconds: count / 1e9) or
      "sum" (the steps added up, t_(k+1) = t_k + delta, so a run takes the steps of that sum
      below the duration) or "sum_differences" (the steps added up, each handed to the plant
      as the difference t_(k+1) - t_k of the points it joins; duration / delta steps).
    """

    order: str
    start: str
    clock: str


# The master loop's semantics by name (ControllerSettings.master): the Python master's own two
# orders, and those of the third-party masters that run the exported SSP
# (docs/controller-fmu.md#third-party-masters), one name each.
MASTER_SEMANTICS = {
    "gauss_seidel": MasterSemantics("gauss_seidel", "outputs", "multiples"),
    "jacobi": MasterSemantics("jacobi", "outputs", "multiples"),
    "libcosim": MasterSemantics("jacobi", "outputs", "nanoseconds"),
    "fmpy": MasterSemantics("jacobi", "zeros", "sum"),
    "omsimulator": MasterSemantics("dependencies", "outputs", "sum_differences"),
}
# The feedforward baseline's hand-tuned gains [K_v, K_p (1/m), T_i (s), K_load (1/Pa)]
# (docs/baselines.md#feedforward-velocity-feedforward-pi-and-load-pressure-feedback).
FEEDFORWARD_GAINS = (1.0, 200.0, 0.1, 3e-6)


@dataclass(frozen=True)
class ControllerSettings:
    """Controller settings, SI units; validated on construction (ValueError naming the setting).

    mode: "none" (PID + rough model), "fixed" (adaptive, beta = 1, the paper's "fixed 3rd
      derivative" control), "varying" (adaptive, beta by eq. 18); or one of the baselines
      "pid", "feedforward", "model_exact", "model_rough" (hydrocyl.control.baselines, which
      reads mode, delta, control_delay, pid_gains for "pid", feedforward_gains for
      "feedforward", and for the model-based ones poles and the lock-up settings).
    poles (1/s): three negative real roots of eq. 14. Default (-40, -50, -60): "slightly
      different", as the paper asks. The slowest time constant, 25 ms, is of the order of the
      hydraulic resonance (sqrt(E_oil A_A^2 (1/V_A + 1/(phi^2 V_B)) / m), about 53 rad/s at
      mid-stroke with the default plant), which the rough model inverts, so the loop need not
      stay below it; the fastest pole is far below the control rate 1/delta = 1000 1/s, so the
      one-period delay of the sampled loop costs little phase (0.06 rad at 60 rad/s); and all
      are fast against the nominal trajectories (time constants of a few hundred ms). Gains
      P = 7400 1/s^2, D = 150 1/s, I = 120000 1/s^3: a millimetre of error asks for 120 m/s^3,
      and acceleration noise reaches the desired jerk multiplied by D.
    delta (s): control period, eq. 17's step. memory (s): eq. 17's finite memory T, a whole
      multiple of delta (T/delta jerks enter eqs. 17-18), at most ranges.MAX_MEMORY_STEPS
      periods. Every number within its range of hydrocyl.models.ranges.
    A (1, > 0), gamma (1, > 0): eq. 18; seeds A = 1, gamma = 2.5e-4 from the paper.
    dummy (m/s^3, > 0): the d of eqs. 2-5. Default 50 m/s^3, of the order of the jerks the
      deformation compares (desired and observed jerks of a few to tens of m/s^3; the jerk
      that compensates a 200 N disturbance at 2 Hz on 50 kg is 50 m/s^3). The dummy decides how
      the deformation corrects (symplectic.deformed_input_1d): for responses well above d by
      ratio (previous times desired/observed: right for a gain error of the rough model, e.g.
      its mass or E_oil, whatever its size), well below d by difference (previous plus desired
      minus observed: right for offsets such as the ignored friction and disturbance, and
      harmless where responses cross zero). Much smaller d applies ratios to small,
      sign-changing, noisy jerks near rest; much larger d leaves only the difference, which
      converges only while the plant's jerk per commanded jerk g lies in (0, 2) (its rate is
      |1 - g|), and a rough model with mass and E_oil tens of percent off reaches g ~ 2.
      In the varying mode the same jerk scale enters as the 2+beta derivative of a jerk held
      at d over the memory, d sum_s w_s (m/s^(2+beta)), so the ratio/difference balance does
      not shift with beta (the deformation is homogeneous of degree one in its arguments and d).
    dummy_scaling: how eq. 17 treats d in the varying mode: "weights" (the default, above: the
      dummy of the fractional values is d sum_s w_s) or "constant" (the paper's word: the same
      d, m/s^3, whatever beta). Both agree whenever beta = 1, so the fixed mode is unaffected.
    jerk_source: "difference" (backward difference of the measured acceleration, what a real
      controller can do) or "analytic" (the plant's jerk output, passed as jerk_measured).
    disturbance_hold: how the master hands F_d to the plant over a period: "zero" (F_d(t_k)
      held, the default) or "first" (F_d(t_k) with its derivative dF_d/dt(t_k), a first-order
      hold through fmi2SetRealInputDerivatives; the plant's jerk output then includes the
      disturbance's -dF_d/dt / m).
    control_delay (periods, integer >= 0): the computation delay the master loop applies: U
      computed from the samples at t_k reaches the valve at t_(k + control_delay), which holds
      its previous value meanwhile (0 before the first U arrives). The controllers do not know
      of it; "pid"'s Ziegler-Nichols tuning does (its loop delay is 1 + control_delay periods).
    master: the master loop's semantics, a name of MASTER_SEMANTICS: its order of calls at t_k,
      what the connections hold before the first step, and its clock. "gauss_seidel" (the
      default): F_d(t_k) is set before the plant's outputs are read, and the controller's U
      before the plant steps. "jacobi": every output at t_k (the plant's, the trajectory's) is
      read before any input is set, as libcosim's and fmpy's fixed-step masters do: the
      controller gets a(t_k) of the plant still driven by F_d(t_(k-1)), and its U reaches the
      valve one period later than control_delay says (at t_(k + 1 + control_delay)).
      "libcosim": "jacobi" on libcosim's clock of integer nanoseconds; "fmpy": "jacobi" from
      connections at zero, on the clock of the steps added up (fmpy's simulate_ssp);
      "omsimulator": OMSimulator's fixed-step master, the order of the dependencies on the
      steps added up, handed as the differences of the points.
    pid_gains: [K_p (1/m), T_i (s), T_d (s)] of the "pid" baseline; empty (the default): tuned
      by Ziegler-Nichols for the run's plant.
    feedforward_gains: [K_v (1), K_p (1/m), T_i (s), K_load (1/Pa)] of the "feedforward"
      baseline (hydrocyl.control.baselines.FeedforwardServo); default FEEDFORWARD_GAINS.
    lockup_threshold (m/s^3, > 0): an observed jerk counts as opposing the desired one (the
      lock-up count, LockupDetector) only when its magnitude exceeds this; default
      LOCKUP_THRESHOLD. lockup_by_dummy: count above d instead (the count before the fixed
      threshold, which rises with d).
    """

    mode: str = "varying"
    poles: tuple[float, float, float] = (-40.0, -50.0, -60.0)
    delta: float = 1e-3
    memory: float = 0.02
    A: float = 1.0
    gamma: float = 2.5e-4
    dummy: float = 50.0
    jerk_source: str = "difference"
    dummy_scaling: str = "weights"
    disturbance_hold: str = "zero"
    control_delay: int = 0
    master: str = "gauss_seidel"
    pid_gains: tuple[float, ...] = ()
    feedforward_gains: tuple[float, float, float, float] = FEEDFORWARD_GAINS
    lockup_threshold: float = LOCKUP_THRESHOLD
    lockup_by_dummy: bool = False

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode = {self.mode!r} must be one of {', '.join(MODES)}")
        if self.jerk_source not in JERK_SOURCES:
            raise ValueError(f"jerk_source = {self.jerk_source!r} must be one of {', '.join(JERK_SOURCES)}")
        if self.dummy_scaling not in DUMMY_SCALINGS:
            raise ValueError(f"dummy_scaling = {self.dummy_scaling!r} must be one of {', '.join(DUMMY_SCALINGS)}")
        if self.disturbance_hold not in DISTURBANCE_HOLDS:
            raise ValueError(f"disturbance_hold = {self.disturbance_hold!r} must be one of "
                             f"{', '.join(DISTURBANCE_HOLDS)}")
        if self.master not in MASTER_SEMANTICS:
            raise ValueError(f"master = {self.master!r} must be one of {', '.join(MASTER_SEMANTICS)}")
        object.__setattr__(self, "poles", check_poles(self.poles))
        for name in ("poles", "delta", "memory", "A", "gamma", "dummy", "lockup_threshold",
                     "control_delay"):
            for value in self.poles if name == "poles" else (getattr(self, name),):
                problem = ranges.problem(f"controller.{name}", value)
                if problem:
                    raise ValueError(f"{name} = {problem}")
            if name not in ("poles", "control_delay"):
                object.__setattr__(self, name, float(getattr(self, name)))
        steps = round(self.memory / self.delta)
        if steps < 1 or abs(steps * self.delta - self.memory) > 1e-9 * self.memory:
            raise ValueError(f"memory = {self.memory} s must be a whole multiple of delta = {self.delta} s")
        if steps > ranges.MAX_MEMORY_STEPS:
            raise ValueError(f"memory = {self.memory:g} s is {steps} control periods of delta = "
                             f"{self.delta:g} s: eq. 17 sums at most {ranges.MAX_MEMORY_STEPS} "
                             "(each step's work grows with them)")
        if not isinstance(self.lockup_by_dummy, bool):
            raise ValueError(f"lockup_by_dummy = {self.lockup_by_dummy!r} must be true or false")
        object.__setattr__(self, "pid_gains", _gains(
            "pid_gains", self.pid_gains, ("K_p", "T_i", "T_d"), positive=(True, True, False),
            empty_allowed=True))
        object.__setattr__(self, "feedforward_gains", _gains(
            "feedforward_gains", self.feedforward_gains, ("K_v", "K_p", "T_i", "K_load"),
            positive=(False, False, True, False)))

    @property
    def valve_delay(self) -> int:
        """The control periods from the samples at t_k to the valve: control_delay, and one more
        under a master that steps every FMU side by side (Jacobi's order, or OMSimulator's of
        the dependencies)."""
        return self.control_delay + (self.semantics.order != "gauss_seidel")

    @property
    def semantics(self) -> MasterSemantics:
        """What ``master`` names (MASTER_SEMANTICS)."""
        return MASTER_SEMANTICS[self.master]

    @property
    def memory_steps(self) -> int:
        """T/delta, the number of jerks in eqs. 17-18."""
        return round(self.memory / self.delta)

    @property
    def lockup_bar(self) -> float:
        """The magnitude above which an observed jerk counts as opposing (m/s^3)."""
        return self.dummy if self.lockup_by_dummy else self.lockup_threshold


def _gains(name: str, values, names: tuple[str, ...], positive: tuple[bool, ...],
           empty_allowed: bool = False) -> tuple[float, ...]:
    """The gains as floats; ValueError naming ``name`` unless len(names) numbers in the range of
    controller.<name> (or none, with empty_allowed), positive where ``positive`` says so."""
    shape = f"[{', '.join(names)}]" + (" or empty" if empty_allowed else "")
    try:
        gains = tuple(values)
    except TypeError:
        raise ValueError(f"{name} = {ranges.short(values)} must be {shape}") from None
    if not gains and empty_allowed:
        return ()
    if len(gains) != len(names):
        raise ValueError(f"{name} = {ranges.short(values)} must be {len(names)} numbers {shape}")
    for gain, label, strictly in zip(gains, names, positive):
        problem = ranges.problem(f"controller.{name}", gain)
        if problem:
            raise ValueError(f"{name}: {label} = {problem}")
        if strictly and not gain > 0:
            raise ValueError(f"{name}: {label} = {gain!r} must be positive")
        if not strictly and gain < 0:
            raise ValueError(f"{name}: {label} = {gain!r} must not be negative")
    return tuple(float(g) for g in gains)


class LockupDetector:
    """Counts lock-up episodes: runs of at least LOCKUP_STEPS consecutive control periods in
    which the observed jerk opposes the desired one (opposite signs) with |observed| above
    ``threshold`` (m/s^3; ControllerSettings.lockup_bar). An episode is counted once, the moment
    its run reaches LOCKUP_STEPS."""

    __slots__ = ("threshold", "run", "episodes", "longest")

    def __init__(self, threshold: float) -> None:
        self.threshold = threshold
        self.run = 0
        self.episodes = 0
        self.longest = 0  # the longest run of opposition so far, control periods

    def update(self, desired: float, observed: float) -> None:
        if desired * observed < 0.0 and abs(observed) > self.threshold:
            self.run += 1
            if self.run == LOCKUP_STEPS:
                self.episodes += 1
            if self.run > self.longest:
                self.longest = self.run
        else:
            self.run = 0

    @property
    def locked(self) -> bool:
        """True while the current run of opposition is an episode."""
        return self.run >= LOCKUP_STEPS

    @property
    def counts(self) -> dict[str, int]:
        """{"episodes": episodes, "longest_periods": longest run of opposition (periods)}."""
        return {"episodes": self.episodes, "longest_periods": self.longest}


class Controller:
    """PID^var + adaptive deformation + rough model; ``step`` once per control period.

    ``lockup`` holds the lock-up counts (LockupDetector.counts) since the last reset."""

    SIGNALS = ("jerk_desired", "jerk_observed", "jerk_commanded", "beta", "S_minus_I_norm", "U")
    SIGNAL_UNITS = {"jerk_desired": "m/s3", "jerk_observed": "m/s3", "jerk_commanded": "m/s3",
                    "beta": "1", "S_minus_I_norm": "1", "U": "1"}

    def __init__(self, settings: ControllerSettings, rough_model: RoughModel) -> None:
        self.settings = settings
        self.rough_model = rough_model
        self.gains = pid_gains(settings.poles)
        # The settings the step reads, looked up once (settings are frozen).
        self._mode, self._dummy, self._delta = settings.mode, settings.dummy, settings.delta
        self._analytic_jerk = settings.jerk_source == "analytic"
        self._constant_dummy = settings.dummy_scaling == "constant"
        self.reset()

    jerk_desired = property(lambda self: self.signals[0], doc="j_d,k of the last step (m/s^3)")
    jerk_observed = property(lambda self: self.signals[1], doc="j_r,k of the last step (m/s^3)")
    jerk_commanded = property(lambda self: self.signals[2], doc="j_c,k of the last step (m/s^3)")
    beta = property(lambda self: self.signals[3], doc="beta of the last step (1)")
    S_minus_I_norm = property(lambda self: self.signals[4], doc="||S_k - I||_F of the last step (1)")
    U = property(lambda self: self.signals[5], doc="the valve signal of the last step (1)")
    lockup = property(lambda self: self._lockup.counts,
                      doc="lock-up counts since the last reset (LockupDetector.counts)")
    # (nothing tuned for the plant: the gains follow from the scenario's poles, eq. 15)
    tuning = property(lambda self: {},
                      doc="gains computed for the run's plant (none: see ValvePid.tuning)")

    def reset(self) -> None:
        """Back to the state before the first step (plant at rest, empty histories)."""
        s = self.settings
        self._previous_acceleration: float | None = None
        self._previous_commanded = 0.0
        count = s.memory_steps
        self._order = AdaptiveOrder(s.A, s.gamma, s.delta, count)
        self._desired_history = History(count)
        self._observed_history = History(count)
        self._commanded_history = History(count)
        self._lockup = LockupDetector(s.lockup_bar)
        self.signals: tuple[float, ...] = (math.nan,) * len(self.SIGNALS)

    def step(self, y: float, v: float, a: float, p_A: float, p_B: float, y_nom: float,
             v_nom: float, a_nom: float, jerk_nom: float, jerk_measured: float | None = None,
             F_d: float = 0.0) -> float:
        """U to apply over the next period from the measurements at t_k (m, m/s, m/s^2, Pa, Pa),
        the nominal trajectory at t_k (m, m/s, m/s^2, m/s^3) and, for jerk_source "analytic",
        the measured jerk (m/s^3). F_d (N), the measured disturbance the model-based baselines
        use, is not used here: the adaptive controller does not measure it.

        Pass Python floats (the master loop does): numpy scalars work too, several times
        slower, and would end up in the histories."""
        P, D, I = self.gains
        desired = jerk_nom - P * (v - v_nom) - D * (a - a_nom) - I * (y - y_nom)
        if self._analytic_jerk:
            if jerk_measured is None:
                raise ValueError("jerk_source 'analytic' needs jerk_measured at every step")
            observed = jerk_measured
        else:
            previous = self._previous_acceleration
            observed = 0.0 if previous is None else (a - previous) / self._delta
            self._previous_acceleration = a
        self._lockup.update(desired, observed)
        mode, dummy = self._mode, self._dummy
        if mode == "none":
            commanded, beta, distance = desired, 1.0, 0.0
        elif mode == "fixed":
            commanded = deformed_input_1d(desired, observed, self._previous_commanded, dummy)
            beta, distance = 1.0, deformation_distance_1d(desired, observed, dummy)
        else:
            order = self._order.update(observed)
            desired_history = self._desired_history.values
            observed_history = self._observed_history.values
            desired_history.appendleft(desired)
            observed_history.appendleft(observed)
            commanded_history = self._commanded_history.values
            beta = order.beta
            if beta == 1.0:
                # Eq. 17's weights are the identity: the derivatives are the newest jerks.
                fractional_desired, fractional_observed, scale = desired, observed, dummy
                commanded = deformed_input_1d(desired, observed, commanded_history[0], dummy)
            else:
                weights = order.weights
                scale = dummy if self._constant_dummy else dummy * order.total
                fractional_desired = sum(map(mul, weights, desired_history))
                fractional_observed = sum(map(mul, weights, observed_history))
                deformed = deformed_input_1d(fractional_desired, fractional_observed,
                                             sum(map(mul, weights, commanded_history)), scale)
                # newest_from_fractional_value: the commanded jerk whose history has that value
                commanded = (deformed - sum(map(mul, order.tail, commanded_history))) / weights[0]
            distance = deformation_distance_1d(fractional_desired, fractional_observed, scale)
        U, delivered = self.rough_model.valve_signal_and_jerk(commanded, y, v, p_A, p_B)
        self._previous_commanded = delivered
        if mode == "varying":
            self._commanded_history.values.appendleft(delivered)
        self.signals = (desired, observed, commanded, beta, distance, U)
        return U
