"""The output-error fit: the plant FMU simulated with the recorded inputs, its outputs compared
with the measured ones, least squares over the named parameters and each experiment's initial
state.

Unknowns are scaled: a plant parameter by its logarithm, x = ln(value / start) (bounds: its
range in hydrocyl.models.ranges, a lower bound 0 at x = -inf), an initial state linearly,
value = start + INITIAL_SCALES x. Residuals are (measured - simulated) / noise level, per
signal. The Jacobian is taken by forward differences of FD_STEP in x, its columns' FMU runs
sent to an executor of hydrocyl.studies.sweep (serial, a local pool, Dask) at once; an initial
state's column needs only its own experiment's run. The fit is scipy's trust-region reflective
``least_squares``.

Multiple shooting (``shooting``, in s; Bock's method): each recording is cut into segments of
that length, each simulated from its own initial state. The first segment's is the recording's
state at rest, as without shooting; each later segment's state (SEGMENT_STATE: y, v, p_A, p_B,
and LuGre's z) is unknown too, started from the measured samples at the segment's first sample
(v from a central difference of the measured position over +-VELOCITY_SPAN samples, z from 0).
A continuity residual per state and segment boundary, CONTINUITY_WEIGHT (the previous
segment's simulated end state - the next segment's start) / the state's scale (its signal's
noise level; v: y's over the sampling step; z: y's), ties them together. A segment state's
Jacobian column reruns its segment only, a parameter's all segments.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from hydrocyl.cosim.plant import PlantError, run_cosimulation
from hydrocyl.errors import UserError
from hydrocyl.models import ranges
from hydrocyl.models.parameters import FRICTION_MODELS, check_parameters, default_parameters
from hydrocyl.studies.identification.data import Experiment
from hydrocyl.studies.sweep.executors import LostRun

INITIAL_STATE = ("y_start", "p_A_start", "p_B_start")
INITIAL_SCALES = {"y_start": 1e-3, "v_start": 1e-3, "p_A_start": 1e5, "p_B_start": 1e5,
                  "z_start": 1e-6}  # m, m/s, Pa, Pa, m
# The measured signal each initial state is first guessed from (its first sample).
INITIAL_SIGNAL = {"y_start": "y", "p_A_start": "p_A", "p_B_start": "p_B"}
# The plant parameters a fit may name: all but the codes, the solver's tolerances and the
# initial state (which every fit estimates).
NOT_FITTED = ("friction_model", "solver", "rtol", "atol", "y_start", "v_start", "p_A_start",
              "p_B_start", "z_start")
# Multiple shooting: the unknown state of each segment after a recording's first (z for LuGre
# only: the static models hold it at z_start), the FMU output each is continued by, the
# measured signal it is started from and scaled by (v: y's difference; z: from 0, y's scale).
SEGMENT_STATE = ("y_start", "v_start", "p_A_start", "p_B_start")
LUGRE_STATE = "z_start"
LUGRE = {name: code for code, name in FRICTION_MODELS.items()}["LuGre"]
STATE_OUTPUT = {"y_start": "y", "v_start": "v", "p_A_start": "p_A", "p_B_start": "p_B", "z_start": "z"}
SHOOTING_SIGNALS = ("y", "p_A", "p_B")
VELOCITY_SPAN = 5  # samples each side of the central difference a segment's v is started from
# The continuity residuals' weight over the states' scales: a gap of 1/CONTINUITY_WEIGHT of a
# noise level costs as much as one sample's residual at its noise level (docs/identification.md).
CONTINUITY_WEIGHT = 10.0
FD_STEP = 1e-4  # in x: a relative change of 1e-4 of a parameter, 0.1 um of y_start, 10 Pa of a pressure
# The embedded solver's relative tolerance during a fit (docs/identification.md: its error is
# below 1e-3 of the data-sheet sensors' noise, measured against a 100 times tighter solution).
FIT_RTOL = 1e-9


def fittable() -> tuple[str, ...]:
    return tuple(name for name in default_parameters() if name not in NOT_FITTED)


def check_fitted(names: list[str], start: dict[str, float], fixed: dict[str, float]) -> None:
    """A UserError of one line for a name that is no fittable parameter or named twice, a
    parameter both fitted and fixed, a start that is not positive (it is fitted on a log scale)
    or outside its range, and fixed values the plant refuses."""
    if not names:
        raise UserError("--parameters: name at least one plant parameter to fit")
    for name in names:
        if name not in fittable():
            known = "an initial state, estimated in every fit" if name in NOT_FITTED[4:] else (
                "a code or tolerance, set with --set" if name in NOT_FITTED else "no plant parameter")
            raise UserError(f"--parameters: {name!r} is {known} (fittable: {', '.join(fittable())})")
        if names.count(name) > 1:
            raise UserError(f"--parameters: {name!r} is named twice")
        if name in fixed:
            raise UserError(f"--set {name}: {name} is fitted (--parameters), not fixed")
    for name, value in start.items():
        if name not in names:
            raise UserError(f"--start {name}: {name!r} is not among --parameters")
        wrong = ranges.problem(f"plant.{name}", value)
        if wrong or value <= 0:
            raise UserError(f"--start {name}={value!r}: " + (wrong or "must be above 0 (it is fitted on a log scale)"))
    for name, value in fixed.items():
        if name not in default_parameters():
            raise UserError(f"--set {name}: no plant parameter {name!r}")
        # a code (friction_model, solver) has no range: check_parameters checks it below
        wrong = ranges.problem(f"plant.{name}", value) if f"plant.{name}" in ranges.RANGES else ""
        if wrong:
            raise UserError(f"--set {name}={value!r}: {wrong}")
    try:
        check_parameters(fixed | {name: start.get(name, default_parameters()[name]) for name in names})
    except ValueError as error:
        raise UserError(f"--set: {error}") from None
    for name in names:
        if start.get(name, default_parameters()[name]) <= 0:
            raise UserError(f"--parameters {name}: its default start is 0; give one above 0 with "
                            f"--start {name}=VALUE (it is fitted on a log scale)")


@dataclass(frozen=True)
class Unknown:
    """One unknown of the fit: a plant parameter (``experiment`` None) or the initial state
    ``name`` of segment ``segment`` (0: the recording's start) of experiment ``experiment``;
    ``start`` is its value at x = 0."""

    name: str
    start: float
    experiment: int | None = None
    segment: int = 0

    @property
    def log(self) -> bool:
        return self.experiment is None

    def value(self, x: float) -> float:
        return self.start * math.exp(x) if self.log else self.start + INITIAL_SCALES[self.name] * x

    def x_of(self, value: float) -> float:
        """The inverse of value(): ``value`` in the fit's scale (-inf for a log-scaled 0)."""
        if self.log:
            return math.log(value / self.start) if value > 0 else -math.inf
        return (value - self.start) / INITIAL_SCALES[self.name]

    def bounds(self) -> tuple[float, float]:
        bound = ranges.PLANT[self.name]
        if self.log:
            low = math.log(bound.low / self.start) if bound.low > 0 else -math.inf
            return low, math.log(bound.high / self.start)
        scale = INITIAL_SCALES[self.name]
        return (bound.low - self.start) / scale, (bound.high - self.start) / scale

    def interval(self, x: float, half_width: float) -> tuple[float, float]:
        """The values at x -+ half_width (0 and infinity for a log-scaled one beyond floats)."""
        if self.log:
            return self.start * math.exp(max(x - half_width, -745.0)), self.start * math.exp(min(x + half_width, 709.0))
        return self.value(x - half_width), self.value(x + half_width)


@dataclass(frozen=True)
class SimulationJob:
    """One FMU run of one experiment, all a worker needs (picklable): ``key`` says which."""

    key: tuple
    fmu: str
    parameters: dict
    step: float
    U: np.ndarray
    F_d: np.ndarray
    signals: tuple[str, ...]
    hold: str
    tolerance: float


def simulate_job(job: SimulationJob) -> dict[str, np.ndarray] | str:
    """The job's simulated signals at the samples after the first, or the FMU's refusal."""
    try:
        outputs = run_cosimulation(job.fmu, job.parameters, job.step, job.U[:-1], job.F_d[:-1],
                                   hold=job.hold, tolerance=job.tolerance)
    except PlantError as error:
        return str(error).splitlines()[0]
    return {name: outputs[name] for name in job.signals}


@dataclass
class FitProblem:
    """What to fit: the experiments, the named parameters (starting from ``start``, plant names),
    the plant's other parameters ``fixed``, each experiment's noise level per signal;
    ``shooting`` the segments' length (s) of multiple shooting, None for none."""

    experiments: list[Experiment]
    names: tuple[str, ...]
    start: dict[str, float]
    fixed: dict[str, float]
    noise: list[dict[str, float]]
    fmu: str
    hold: str = "zero"
    tolerance: float = FIT_RTOL
    shooting: float | None = None
    unknowns: list[Unknown] = field(init=False)
    # each experiment's segments (first sample, last sample); the segment states' unknowns by
    # (experiment, segment, name)
    segments: list[list[tuple[int, int]]] = field(init=False)
    position: dict[tuple[int, int, str], int] = field(init=False)

    def __post_init__(self):
        self.unknowns = [Unknown(name, self.start[name]) for name in self.names]
        self.segments = []
        states = SEGMENT_STATE + ((LUGRE_STATE,) if self.fixed.get("friction_model") == LUGRE else ())
        for index, experiment in enumerate(self.experiments):
            for name in INITIAL_STATE:
                signal = INITIAL_SIGNAL[name]
                first = (experiment.measured[signal][0] if signal in experiment.measured
                         else self.fixed[name])
                self.unknowns.append(Unknown(name, float(first), index))
            length = (experiment.rows - 1 if self.shooting is None
                      else max(1, round(self.shooting / experiment.step)))
            firsts = range(0, experiment.rows - 1, length)
            self.segments.append([(k, min(k + length, experiment.rows - 1)) for k in firsts])
            for segment, k in enumerate(firsts[1:], 1):
                self.unknowns += [Unknown(name, self._measured_state(experiment, name, k), index, segment)
                                  for name in states]
        self.position = {(u.experiment, u.segment, u.name): j for j, u in enumerate(self.unknowns)
                         if u.segment}

    @staticmethod
    def _measured_state(experiment: Experiment, name: str, k: int) -> float:
        if name == LUGRE_STATE:
            return 0.0
        y = experiment.measured["y"]
        if name == "v_start":
            low, high = max(k - VELOCITY_SPAN, 0), min(k + VELOCITY_SPAN, experiment.rows - 1)
            return float(y[high] - y[low]) / ((high - low) * experiment.step)
        return float(experiment.measured[STATE_OUTPUT[name]][k])

    def labels(self) -> list[str]:
        return [u.name if u.experiment is None else self.state_label(u) for u in self.unknowns]

    def state_label(self, unknown: Unknown) -> str:
        experiment = self.experiments[unknown.experiment]
        if not unknown.segment:
            return f"{experiment.name}:{unknown.name}"
        start = self.segments[unknown.experiment][unknown.segment][0] * experiment.step
        return f"{experiment.name}@{start:g}s:{unknown.name}"

    def parameters(self, x: np.ndarray, index: int, segment: int = 0) -> dict[str, float]:
        """The FMU's parameters for segment ``segment`` of experiment ``index`` at ``x``: the
        first at rest at its initial state, a later one at its own."""
        values = dict(self.fixed) | {"v_start": 0.0, "z_start": 0.0}
        for unknown, xi in zip(self.unknowns, x):
            if unknown.experiment is None or (unknown.experiment, unknown.segment) == (index, segment):
                values[unknown.name] = unknown.value(float(xi))
        return values

    def job(self, x: np.ndarray, index: int, segment: int, key: tuple) -> SimulationJob:
        experiment = self.experiments[index]
        first, last = self.segments[index][segment]
        signals = tuple(dict.fromkeys((*experiment.measured, *(
            STATE_OUTPUT.values() if len(self.segments[index]) > 1 else ()))))
        return SimulationJob(key, self.fmu, self.parameters(x, index, segment), experiment.step,
                             experiment.U[first:last + 1], experiment.F_d[first:last + 1],
                             signals, self.hold, self.tolerance)

    def segment_keys(self) -> list[tuple[int, int]]:
        return [(i, s) for i, segments in enumerate(self.segments) for s in range(len(segments))]

    def scaled_residuals(self, x: np.ndarray, simulated: dict[tuple[int, int], dict]) -> np.ndarray:
        """The measured signals' residuals (experiment by experiment, signal by signal, in time)
        over their noise levels, then the continuity residuals; ``simulated`` by (experiment,
        segment)."""
        parts, continuity = [], []
        for index, (experiment, noise) in enumerate(zip(self.experiments, self.noise)):
            segments = range(len(self.segments[index]))
            for name in experiment.measured:
                fitted = np.concatenate([simulated[(index, s)][name] for s in segments])
                parts.append((experiment.measured[name][1:] - fitted) / noise[name])
            for (i, s, name), j in self.position.items():
                if i == index:
                    end = simulated[(index, s - 1)][STATE_OUTPUT[name]][-1]
                    continuity.append(CONTINUITY_WEIGHT * (end - self.unknowns[j].value(float(x[j])))
                                      / self.state_scale(index, name))
        return np.concatenate(parts + [np.array(continuity)])

    def state_scale(self, index: int, name: str) -> float:
        noise = self.noise[index]
        if name == "v_start":
            return noise["y"] / self.experiments[index].step
        return noise["y"] if name == LUGRE_STATE else noise[STATE_OUTPUT[name]]

    @property
    def residual_count(self) -> int:
        return sum((e.rows - 1) * len(e.measured) for e in self.experiments) + len(self.position)


class FitFailed(UserError):
    """A fit that could not go on (the FMU refused the start, an executor lost a run)."""


class Fitter:
    """Runs the fit of a FitProblem on an executor; counts the FMU runs; ``bar`` (a tqdm bar or
    None) counts them as they finish."""

    def __init__(self, problem: FitProblem, executor, bar=None):
        self.problem, self.executor, self.bar = problem, executor, bar
        self.fmu_runs = 0
        self._cached: tuple[bytes, list] | None = None
        self.iterations = 0

    def _run(self, jobs: list[SimulationJob]) -> dict[tuple, dict | str]:
        results = {}
        for job, result in self.executor.run(jobs, simulate_job):
            if isinstance(result, LostRun):
                raise FitFailed(f"the executor lost an FMU run of the fit: {result.message}")
            results[job.key] = result
            self.fmu_runs += 1
            if self.bar is not None:
                self.bar.update(1)
        return results

    def _simulate(self, x: np.ndarray) -> dict[tuple[int, int], dict | str]:
        """Every segment's simulation at ``x`` (the last one's cached)."""
        key = np.asarray(x, dtype=float).tobytes()
        if self._cached is not None and self._cached[0] == key:
            return self._cached[1]
        problem = self.problem
        results = self._run([problem.job(x, i, s, (i, s)) for i, s in problem.segment_keys()])
        self._cached = (key, results)
        return results

    @staticmethod
    def _refusal(results: dict) -> str | None:
        return next((result for result in results.values() if isinstance(result, str)), None)

    def residuals(self, x: np.ndarray) -> np.ndarray:
        results = self._simulate(x)
        if self._refusal(results):
            # a trial point the FMU refuses: the trust region shrinks (least_squares' trf
            # takes a non-finite residual so)
            return np.full(self.problem.residual_count, np.nan)
        return self.problem.scaled_residuals(x, results)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        problem = self.problem
        base = self._simulate(x)
        refused = self._refusal(base)
        if refused:
            raise FitFailed(f"the plant FMU refused the fit's point: {refused}")
        jobs, shifted_points = [], []
        for j, unknown in enumerate(problem.unknowns):
            shifted = np.array(x, dtype=float)
            shifted[j] += FD_STEP
            shifted_points.append(shifted)
            keys = (problem.segment_keys() if unknown.experiment is None
                    else [(unknown.experiment, unknown.segment)])
            jobs += [problem.job(shifted, i, s, (i, s, j)) for i, s in keys]
        results = self._run(jobs)
        columns: dict[int, dict] = {}
        for (i, s, j), result in results.items():
            if isinstance(result, str):
                raise FitFailed(f"the plant FMU refused {problem.labels()[j]} shifted by "
                                f"{FD_STEP:g} for the Jacobian: {result}")
            columns.setdefault(j, {})[(i, s)] = result
        residuals = problem.scaled_residuals(x, base)
        J = np.zeros((len(residuals), len(problem.unknowns)))
        for j, rerun in columns.items():
            J[:, j] = (problem.scaled_residuals(shifted_points[j], base | rerun) - residuals) / FD_STEP
        self.iterations += 1
        if self.bar is not None:
            self.bar.set_postfix_str(f"Jacobian {self.iterations}, cost {0.5 * float(residuals @ residuals):.6g}")
        return J

    def fit(self, max_evaluations: int) -> "FitOutcome":
        problem = self.problem
        x0 = np.zeros(len(problem.unknowns))
        refused = self._refusal(self._simulate(x0))
        if refused:
            raise FitFailed(f"the plant FMU refuses the fit's start: {refused}")
        low, high = zip(*(u.bounds() for u in problem.unknowns))
        started = time.perf_counter()
        result = least_squares(self.residuals, x0, jac=self.jacobian, bounds=(low, high),
                               method="trf", x_scale=1.0, ftol=1e-8, xtol=1e-8, gtol=1e-8,
                               max_nfev=max_evaluations)
        elapsed = time.perf_counter() - started
        return FitOutcome(problem, result.x, result.jac, result.fun, result.status, result.message,
                          result.nfev, self.iterations, self.fmu_runs, elapsed)


@dataclass
class FitOutcome:
    """The fit's end: x and the Jacobian there, the scaled residuals, scipy's status, counts."""

    problem: FitProblem
    x: np.ndarray
    jacobian: np.ndarray
    residuals: np.ndarray
    status: int
    message: str
    evaluations: int
    jacobians: int
    fmu_runs: int
    seconds: float

    @property
    def converged(self) -> bool:
        return self.status > 0
