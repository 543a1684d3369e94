"""The controller FMU validated against the Python controller, its reference
(docs/controller-fmu.md#validation-against-the-python-controller).

Each case runs the master loop twice on the same plant FMU, once with the Python controller and
once with the controller FMU in its place (hydrocyl.cosim.controller_fmu), and compares every
recorded column. The FMU's C is the Python's arithmetic in the same order, so the modes none
and fixed must agree bit for bit, noise included (the C twin of hydrocyl.control.noise). In the
varying mode eq. 17's weights divide by Gamma(2 - beta), which the FMU takes from libm's tgamma
and Python from math.gamma, CPython's own approximation: the two differ in the last bits (for
most arguments), and so does everything downstream. The deformation is homogeneous of degree
one in the fractional values and their dummy, so a common factor on the weights cancels but for
rounding: VARYING_TOLERANCE bounds what is left, and the lock-up counts must still be equal.
With math.gamma replaced by tgamma the varying mode is bit for bit as well
(tests/cosim/test_controller_fmu.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydrocyl.control.controller import ADAPTIVE_MODES
from hydrocyl.cosim.controller_fmu import DEFAULT_CONTROLLER_FMU
from hydrocyl.cosim.master import RunResult, simulate
from hydrocyl.cosim.scenario import NOISE_CASES, load_scenario
from hydrocyl.paths import DEFAULT_FMU

SCENARIOS = ("fig1", "fig2", "fig3")
# The columns compared: the plant's states and acceleration, and every signal of the controller.
COLUMNS = ("y", "v", "a", "p_A", "p_B", "jerk_desired", "jerk_observed", "jerk_commanded", "beta",
           "S_minus_I_norm", "U")
# The largest difference the varying mode may show in a column, relative to the column's largest
# magnitude in the Python run. Measured on Figs. 1-3 at full length in each noise case
# (`hydrocyl validate-controller` prints each signal's largest): 1.1e-15 in the position, 1.5e-13
# in U and up to 9.3e-12 in the signals that difference or divide small jerks (jerk_observed is
# the acceleration's backward difference over delta; S_minus_I_norm). Ten times the largest.
VARYING_TOLERANCE = 1e-10


@dataclass(frozen=True)
class Comparison:
    """One case: each column's largest absolute difference relative to its largest magnitude in
    the Python run, whether the lock-up counts agree, the two runs' statuses."""

    scenario: str
    mode: str
    noise: str
    steps: int
    differences: dict[str, float]
    lockup_equal: bool
    status: tuple[str, str]

    @property
    def tolerance(self) -> float:
        """0 (bit for bit) but in the varying mode."""
        return VARYING_TOLERANCE if self.mode == "varying" else 0.0

    @property
    def problems(self) -> list[str]:
        """Why the case fails (empty when it passes)."""
        problems = []
        if self.status != ("completed", "completed"):
            problems.append(f"status {self.status[0]} (Python) vs {self.status[1]} (FMU)")
        if not self.lockup_equal:
            problems.append("lock-up counts differ")
        problems += [f"{column} differs by {difference:.3g} of its largest magnitude (allowed "
                     f"{self.tolerance:g})" for column, difference in self.differences.items()
                     if not difference <= self.tolerance]
        return problems


def compare(python: RunResult, fmu: RunResult) -> Comparison:
    differences = {}
    for column in COLUMNS:
        a, b = python.data[column], fmu.data[column]
        if a.shape != b.shape:
            differences[column] = math.inf
            continue
        gap = float(np.max(np.abs(a - b), initial=0.0))
        differences[column] = gap / float(np.max(np.abs(a), initial=0.0)) if gap else 0.0
    return Comparison(python.scenario, python.mode, python.noise, python.steps, differences,
                      python.lockup == fmu.lockup, (python.status, fmu.status))


def validate_case(scenario: str, mode: str, noise: str, duration: float | None = None,
                  controller_fmu: str | Path = DEFAULT_CONTROLLER_FMU,
                  fmu: str | Path = DEFAULT_FMU) -> Comparison:
    """Run ``scenario`` (shortened to ``duration`` s if given) in ``mode`` with the noise case
    ``noise`` (hydrocyl.cosim.scenario.NOISE_CASES) with and without the controller FMU and
    compare."""
    overrides = {} if duration is None else {"duration": duration}
    loaded = load_scenario(scenario, overrides).with_noise_case(noise)
    noisy = noise != "none"
    python = simulate(loaded, mode=mode, noisy=noisy, fmu=fmu)
    in_c = simulate(loaded, mode=mode, noisy=noisy, fmu=fmu, controller_fmu=controller_fmu)
    return compare(python, in_c)


def cases(scenarios=SCENARIOS, modes=ADAPTIVE_MODES):
    """(scenario, mode, noise case) of every case: each scenario, adaptive mode and noise case
    (none; the scenario's own, an accelerometer; every sensor at its data-sheet level, the
    position quantised)."""
    return [(s, m, noise) for s in scenarios for m in modes for noise in NOISE_CASES]
