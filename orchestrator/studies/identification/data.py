"""Recorded experiments: reading and checking their CSV files, and each signal's noise level.

A recording is a CSV with a header row of ``name [unit]`` columns, as ``hydrocyl run`` writes
them (lines starting with ``#`` are comments): time first, then the inputs U and F_d, then any of
the plant's outputs FITTED_SIGNALS (other columns, e.g. a run's controller signals, are left
out). Time must increase by one constant sampling step; it is counted from the first row (the
plant does not depend on the clock). Everything is checked before any simulation: a mistake is a
UserError of one line naming the file, the row or the column.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hydrocyl.errors import UserError
from hydrocyl.models.parameters import units

# The plant outputs a recording may hold and a fit compares with the FMU's: the ones a sensor
# measures (jerk, F_f and z are not measured on a cylinder).
FITTED_SIGNALS = ("y", "v", "a", "p_A", "p_B")
INPUT_COLUMNS = ("U", "F_d")
TIME_COLUMN = "time"
MIN_ROWS = 20
# A sampling step is constant when every step is within this fraction of the mean one (the
# rounding of %.17g times, and of a logger's clock, is far below it).
STEP_TOLERANCE = 1e-6
# The order of the differences the noise level is estimated from (noise_level).
DIFFERENCE_ORDER = 3


@dataclass(frozen=True)
class Experiment:
    """One recording: its samples at time[k] = k step (s); ``measured`` holds the fitted
    signals found in the file (SI units), by name."""

    name: str
    path: Path
    step: float
    U: np.ndarray
    F_d: np.ndarray
    measured: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def rows(self) -> int:
        return len(self.U)


def _column(text: str) -> tuple[str, str]:
    name, _, unit = text.strip().partition(" [")
    return name.strip(), unit.removesuffix("]") if unit.endswith("]") else ""


def read_experiment(path: str | Path) -> Experiment:
    """The recording at ``path``, checked (see the module's doc); a UserError otherwise."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: " + ("is a folder, not a recording" if path.is_dir() else "no such file"))
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise UserError(f"{path}: not UTF-8 text (byte 0x{error.object[error.start]:02x} at offset {error.start})") from None
    except OSError as error:
        raise UserError(f"{path}: cannot be read ({error.strerror or error})") from None
    lines = [(number, line) for number, line in enumerate(text.splitlines(), 1)
             if line.strip() and not line.startswith("#")]
    if not lines:
        raise UserError(f"{path}: empty: no header row of 'name [unit]' columns")
    header_line, header = lines[0]
    columns = [_column(text) for text in header.split(",")]
    names = [name for name, _ in columns]
    if names[0] != TIME_COLUMN:
        raise UserError(f"{path}: line {header_line}: the first column must be '{TIME_COLUMN} [s]', "
                        f"not {header.split(',')[0].strip()[:40]!r}")
    for name in set(names):
        if names.count(name) > 1:
            raise UserError(f"{path}: line {header_line}: column {name!r} appears twice")
    missing = [name for name in INPUT_COLUMNS if name not in names]
    if missing:
        raise UserError(f"{path}: has no column {missing[0]!r} (a recording holds time, the inputs "
                        f"{' and '.join(INPUT_COLUMNS)}, and some of {', '.join(FITTED_SIGNALS)})")
    signals = [name for name in FITTED_SIGNALS if name in names]
    if not signals:
        raise UserError(f"{path}: has no measured signal: none of the columns {', '.join(FITTED_SIGNALS)}")
    expected = {TIME_COLUMN: "s"} | units()
    for name, unit in columns:
        if name in expected and name in (TIME_COLUMN, *INPUT_COLUMNS, *signals) and unit != expected[name]:
            raise UserError(f"{path}: column {name!r} is in [{unit[:20]}], must be in [{expected[name]}] (SI)")
    table = _numbers(path, lines[1:], len(columns), names)
    if len(table) < MIN_ROWS:
        raise UserError(f"{path}: {len(table)} rows of data; a fit needs at least {MIN_ROWS}")
    time = table[:, 0]
    steps = np.diff(time)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise UserError(f"{path}: time does not increase at line {lines[k + 2][0]} "
                        f"({time[k]:g} s, then {time[k + 1]:g} s)")
    step = float((time[-1] - time[0]) / (len(time) - 1))
    uneven = np.abs(steps - step) > STEP_TOLERANCE * step
    if np.any(uneven):
        k = int(np.argmax(uneven))
        raise UserError(f"{path}: the sampling step is not constant: {steps[k]:g} s at line "
                        f"{lines[k + 2][0]}, {step:g} s on average (the inputs are held between samples)")
    column = {name: table[:, i] for i, name in enumerate(names)}
    return Experiment(path.stem, path, step, column["U"], column["F_d"],
                      {name: column[name] for name in signals})


def _numbers(path: Path, lines: list[tuple[int, str]], width: int, names: list[str]) -> np.ndarray:
    table = np.empty((len(lines), width))
    for row, (number, line) in enumerate(lines):
        cells = line.split(",")
        if len(cells) != width:
            raise UserError(f"{path}: line {number}: {len(cells)} values, the header has {width} columns")
        for i, cell in enumerate(cells):
            try:
                value = float(cell)
            except ValueError:
                raise UserError(f"{path}: line {number}, column {names[i]!r}: {cell.strip()[:30]!r} "
                                "is not a number") from None
            if not math.isfinite(value):
                raise UserError(f"{path}: line {number}, column {names[i]!r}: {cell.strip()} is not "
                                "a finite number (a gap in the recording? cut the file there)")
            table[row, i] = value
    return table


def noise_level(samples: np.ndarray, order: int = DIFFERENCE_ORDER) -> float:
    """The standard deviation of white noise on a smooth signal, from its differences of
    ``order``: these cancel the signal (a polynomial of degree < order between samples) and
    leave the noise with the variance C(2 order, order) sigma^2; taken robustly (1.4826 times
    the median absolute value), so that the few samples where the signal itself jumps (a valve
    reversal) do not count. Quantisation (a position sensor's resolution) counts as noise when
    the signal moves by more than a step between samples, and not while it rests: a quantised
    signal at rest most of the time has a median of 0, and then its quantisation noise is taken,
    q / sqrt(12) with q its smallest step between two samples (steps below 1e-9 of its range
    are the decimal rounding of a file, not steps). 0 for a signal that never changes."""
    samples = np.asarray(samples, dtype=float)
    rounding = 1e-9 * float(np.ptp(samples))
    differences = np.diff(samples, n=order)
    differences[np.abs(differences) <= rounding] = 0.0
    spread = 1.4826 * float(np.median(np.abs(differences)))
    if spread > 0.0:
        return spread / math.sqrt(math.comb(2 * order, order))
    steps = np.abs(np.diff(samples))
    steps = steps[steps > rounding]
    return float(steps.min()) / math.sqrt(12.0) if len(steps) else 0.0


def quantisation_step(samples: np.ndarray) -> float | None:
    """q when every change between two samples is a whole number of steps q, the smallest change
    (within 1e-6 of a step: a quantised sensor written in decimals), else None (noise of
    continuous values, or a signal that never changes)."""
    samples = np.asarray(samples, dtype=float)
    steps = np.abs(np.diff(samples))
    steps = steps[steps > 1e-9 * float(np.ptp(samples))]
    if not len(steps):
        return None
    q = float(steps.min())
    return q if np.all(np.abs(steps / q - np.round(steps / q)) < 1e-6) else None


def noise_levels(experiments: list[Experiment], given: dict[str, float]) -> list[dict[str, float]]:
    """Each experiment's noise level per signal: ``given`` (by signal name) where it says, else
    estimated (noise_level); a UserError for a signal whose level comes out 0 (it never moves)."""
    levels = []
    for experiment in experiments:
        level = {}
        for name, samples in experiment.measured.items():
            level[name] = given.get(name) or noise_level(samples)
            if level[name] <= 0:
                raise UserError(f"{experiment.path}: signal {name!r} never changes, its noise level "
                                f"cannot be estimated: give it with --noise {name}=STD")
        levels.append(level)
    return levels
