"""The range of every number a user sets: scenario keys, sweep-file keys, command options.

One table, ``RANGES``, keyed by the dotted key as written in the files (``controller.gamma``,
``plant.m``, ``random.samples``) or by the option (``--workers``). The scenario and sweep
checks, the controller's settings and the commands look a value up here (``problem``), so a value
outside is refused before any work with one line naming the key, the range and why; the docs
quote this table and a test compares them. The plant's discrete parameters (its Enumerations
friction_model and solver) have no range: they take the values or item names of their table. A
key of the rough model (``rough_model.m``) has the
plant's range (``plant.m``). A new setting gets its line here; ``tests/models/test_ranges.py``
fails for a key the loader accepts without one.

The bounds are wide: they keep out what no cylinder, controller or study has (a mass of 1e300
kg, a control period of a day) and what breaks the arithmetic (gamma = 1e300 overflows eq. 18's
T/delta ** gamma, d = 1e-300 underflows eqs. 2-5's d^2), not what is merely unusual. Each line
says why where the bound is not plain physics.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

MAX_MEMORY_STEPS = 1000
"""The most control periods in eq. 17's memory T/delta: 50 times the paper's 20 (T = 20 ms at
1 ms). Every step sums three histories of T/delta jerks, so the step's time grows with it."""

MAX_RUNS = 100_000
"""The most runs a sweep may have: checking each run's scenario takes about 0.35 ms before the
first runs (35 s for this many), and running them takes days on a few cores."""

MAX_SEED = 2 ** 63 - 1
"""numpy's generators (a sweep's draws) take any non-negative seed and the sensor-noise
generator any 64-bit one; this bound keeps seeds within int64, which ``integers`` draws
(noise.seed in the shipped sweeps) need."""

LARGEST_FLOAT = 1.7976931348623157e308


@dataclass(frozen=True)
class Range:
    """low <= value <= high, in ``unit``; ``integer``: a whole number (TOML integer); ``why``:
    the reason of a bound that is not plain physics (quoted in errors and docs)."""

    low: float
    high: float
    unit: str
    why: str = ""
    integer: bool = False

    def text(self) -> str:
        """E.g. ``[1e-09, 10]`` or ``[1e-05, 0.1] s``."""
        unit = f" {self.unit}" if self.unit not in ("", "1") else ""
        bounds = (f"{self.low}, {self.high}" if self.integer else f"{self.low:g}, {self.high:g}")
        return f"[{bounds}]{unit}"

    def problem(self, value) -> str:
        """Empty when ``value`` is a number of this range; else what is wrong with it, said of
        the value ("must be a number, not str", "is outside its range [0, 1] m")."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            kind = "an integer" if self.integer else "a number"
            return f"must be {kind}, not {type(value).__name__}"
        # ints compare exactly with the float bounds, also those too large for a float; NaN
        # compares false
        if not self.low <= value <= self.high:
            why = f" ({self.why})" if self.why else ""
            return f"is outside its range {self.text()}{why}"
        if self.integer and not isinstance(value, int):
            return "must be an integer (written without a decimal point)"
        return ""


def short(value, limit: int = 60) -> str:
    """``value`` for an error message, at most about ``limit`` characters: a long repr is cut
    (a 400-digit integer, an array of 10^6 poles) and says how long it was."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10 ** 15:
        digits = len(str(abs(value)))
        return f"{'-' if value < 0 else ''}{str(abs(value))[:6]}... ({digits} digits)"
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


_POSITIVE_FORCE = 1e7  # N: 1000 t of force, more than any cylinder of this kind holds
_PRESSURE = 1e9  # Pa: 10 kbar, beyond any hydraulic pump
_STROKE = 10.0  # m

PLANT = {
    "m": Range(0.01, 1e6, "kg"),
    "A_A": Range(1e-7, 1.0, "m2"),
    "phi": Range(0.1, 100.0, "1", "the area ratio A_A/A_B"),
    "H": Range(1e-3, _STROKE, "m"),
    "V_pipeA": Range(1e-9, 10.0, "m3"),
    "V_pipeB": Range(1e-9, 10.0, "m3"),
    "E_oil": Range(1e4, 1e11, "Pa", "from oil full of air to steel"),
    "B_v": Range(1e-6, 1e6, "1"),
    "K_v": Range(1e-15, 1.0, "m3/(s.Pa0.5)"),
    "p_0": Range(1e3, _PRESSURE, "Pa"),
    "p_r": Range(0.0, _PRESSURE, "Pa"),
    "U_max": Range(1e-3, 1e3, "1"),
    "sigma_0": Range(1e-3, 1e12, "N/m"),
    "sigma_1": Range(0.0, 1e9, "N.s/m"),
    "F_C": Range(1e-6, _POSITIVE_FORCE, "N"),
    "F_S": Range(0.0, _POSITIVE_FORCE, "N"),
    "F_v": Range(0.0, 1e9, "N.s/m"),
    "v_s": Range(1e-9, 100.0, "m/s"),
    "k_stop": Range(1.0, 1e14, "N/m"),
    "d_stop": Range(0.0, 1e12, "N.s/m"),
    "y_start": Range(-_STROKE, _STROKE, "m"),
    "v_start": Range(-100.0, 100.0, "m/s"),
    "p_A_start": Range(0.0, _PRESSURE, "Pa"),
    "p_B_start": Range(0.0, _PRESSURE, "Pa"),
    "z_start": Range(-1.0, 1.0, "m"),
    "rtol": Range(1e-15, 0.1, "1", "the solver's relative tolerance"),
    "atol": Range(1e-20, 0.1, "1", "relative to each state's scale"),
    "v_reg": Range(1e-12, 1.0, "m/s"),
    "dv_stick": Range(1e-12, 1.0, "m/s"),
    "dp_reg": Range(0.0, _PRESSURE, "Pa"),
}

RANGES: dict[str, Range] = {
    # --- a scenario file ---
    "duration": Range(1e-5, 1e6, "s", "at least one control period (controller.delta)"),
    **{f"plant.{name}": entry for name, entry in PLANT.items()},
    "trajectory.y_start": Range(-_STROKE, _STROKE, "m"),
    "trajectory.y_end": Range(-_STROKE, _STROKE, "m"),
    "trajectory.time_constant": Range(1e-3, 1e5, "s"),
    "trajectory.amplitude": Range(-_STROKE, _STROKE, "m"),
    "trajectory.frequency": Range(1e-5, 100.0, "Hz"),
    "disturbance.constant": Range(-_POSITIVE_FORCE, _POSITIVE_FORCE, "N"),
    "disturbance.amplitude": Range(-_POSITIVE_FORCE, _POSITIVE_FORCE, "N"),
    "disturbance.frequency": Range(0.0, 1e4, "Hz"),
    "disturbance.phase": Range(-2 * math.pi, 2 * math.pi, "rad"),
    "controller.poles": Range(-1e5, -1e-3, "1/s", "each of the three negative real roots of eq. 14"),
    "controller.delta": Range(1e-5, 0.1, "s"),
    "controller.memory": Range(1e-5, 1.0, "s", f"and at most {MAX_MEMORY_STEPS} control periods: "
                               "each step sums T/delta jerks three times"),
    "controller.A": Range(1e-6, 1e6, "1"),
    "controller.gamma": Range(1e-9, 10.0, "1", f"eq. 18's (T/delta)^gamma stays finite "
                              f"({MAX_MEMORY_STEPS}^10 = 1e30)"),
    "controller.dummy": Range(1e-3, 1e6, "m/s3", "d^2 of eqs. 2-5 neither underflows nor "
                              "overflows against jerks of up to 1e6 m/s3"),
    "controller.control_delay": Range(0, 1000, "control periods", "a computation delay of at "
                                      "most a second at 1 ms", integer=True),
    "controller.pid_gains": Range(0.0, 1e9, "1/m, s, s", "each of K_p, T_i, T_d"),
    "controller.feedforward_gains": Range(0.0, 1e9, "1, 1/m, s, 1/Pa",
                                          "each of K_v, K_p, T_i, K_load"),
    "controller.lockup_threshold": Range(1e-6, 1e9, "m/s3"),
    "noise.position_std": Range(0.0, 1.0, "m"),
    "noise.velocity_std": Range(0.0, 100.0, "m/s"),
    "noise.acceleration_std": Range(0.0, 1e4, "m/s2"),
    "noise.pressure_std": Range(0.0, _PRESSURE, "Pa"),
    "noise.force_std": Range(0.0, _POSITIVE_FORCE, "N"),
    "noise.position_resolution": Range(0.0, 1.0, "m", "0: no quantisation"),
    "noise.seed": Range(0, MAX_SEED, "1", "the noise generator takes any unsigned 64-bit seed; "
                        "sweeps draw seeds as int64", integer=True),
    "figure.zoom_last": Range(1e-4, 1e6, "s"),
    # --- a sweep file ---
    "random.samples": Range(1, MAX_RUNS, "1", "the most runs a sweep may have", integer=True),
    "random.seed": Range(0, MAX_SEED, "1", "numpy seeds are non-negative integers, here within int64", integer=True),
    "fail_above": Range(-LARGEST_FLOAT, LARGEST_FLOAT, "the metric's",
                        "any finite number (a NaN limit would never trigger)"),
    # --- command options ---
    "--workers": Range(1, 1024, "processes", integer=True),
    "--cluster local:N": Range(1, 1024, "processes", integer=True),
    "--worker-timeout": Range(0.1, 86400.0, "s"),
    "--duration": Range(0.05, 3600.0, "s", "an experiment of at least 50 samples, at most an hour"),
    "--seed": Range(0, MAX_SEED, "1", "numpy seeds are non-negative integers, here within int64",
                    integer=True),
    "--max-evaluations": Range(1, 10_000, "1", integer=True),
    "--noise": Range(1e-30, LARGEST_FLOAT, "the signal's", "a positive noise level"),
    "--fits": Range(1, 10_000, "1", integer=True),
    "--shooting": Range(1e-6, 3600.0, "s", "a multiple-shooting segment (at least one sampling step "
                        "of the recordings, checked with them)"),
    "--bootstrap": Range(0, 1000, "refits", "0 (none), or 3 refits or more (checked with --shooting)",
                         integer=True),
    "--starts": Range(1, 100, "fits", integer=True),
}


def range_of(key: str) -> Range:
    """The range of a dotted key: ``rough_model.X`` has ``plant.X``'s, ``fail_above.METRIC``
    ``fail_above``'s. A KeyError for a key without one (a setting this table misses)."""
    section, _, name = key.partition(".")
    if section == "rough_model":
        return RANGES[f"plant.{name}"]
    if section == "fail_above" and name:
        return RANGES["fail_above"]
    return RANGES[key]


def problem(key: str, value) -> str:
    """Empty when ``value`` lies in the range of ``key``; else the value (shortened) and what is
    wrong with it: ``1e+300 is outside its range [1e-09, 10] (...)``."""
    wrong = range_of(key).problem(value)
    return f"{short(value)} {wrong}" if wrong else ""


def markdown_table() -> str:
    """The table as docs/errors.md quotes it (tests/models/test_ranges.py compares them)."""
    lines = ["| setting | range | unit | why |", "| --- | --- | --- | --- |"]
    for key, entry in RANGES.items():
        bounds = entry.text().split("]")[0] + "]"
        kind = ", whole numbers" if entry.integer else ""
        lines.append(f"| `{key}` | {bounds}{kind} | {entry.unit} | {entry.why} |")
    return "\n".join(lines) + "\n"
