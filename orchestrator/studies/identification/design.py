"""Experiment design: the programmes that make the plant's parameters identifiable, and the
synthetic recordings the plant FMU makes under them.

A programme is a position reference y_ref(t) and a valve-signal feed-forward U_ff(t); a local
proportional controller on the measured position, U = clip(K_P (y_ref - y) + U_ff, +-U_max),
computed every sample and held (a zero-order hold, as a controller's DAC holds it), keeps the
piston inside the stroke. U_ff holds the reference's velocity over the nominal valve speed
(plant.toml's K_v sqrt(p_0 / 2) / A_A: the data sheet's, not the recorded cylinder's), so that
the passes run at their speeds, not behind them. Two programmes of PROGRAMME_DURATION each:

- ``passes``: constant-velocity passes both ways with rests between them, by default slow
  ones at PASS_SPEEDS (below and above the Stribeck velocity): the Stribeck curve F_C, F_S,
  v_s, and F_v; every pass starts from rest (breakaway) and ends in a reversal. A static
  friction law whose force falls with speed makes slow passes stick and slip;
  STATIC_PASS_SPEEDS are faster than that band (falling_friction_speed).
- ``dynamic``: small motions around one position (reversals, the bristles' presliding), then
  reference steps and a valve-signal chirp through the hydraulic resonance: the mass, the oil
  stiffness and the valve gain.

The recording holds time, U, F_d and the measured y, p_A, p_B: the position quantised to the
sensor's resolution on a grid at a seeded offset (plus white noise of position_std), the
pressures with white noise of pressure_std, seeded (the data-sheet levels of
models/sensors.toml by default).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from hydrocyl.cosim.plant import OUTPUTS, FmuPlant
from hydrocyl.models.parameters import default_parameters, units
from hydrocyl.studies.output_files import replacing, write_json
from hydrocyl.models.sensors import data_sheet_noise

PROGRAMME_DURATION = 8.0  # s
SAMPLING_STEP = 1e-3  # s: the project's control rate
K_P = 20.0  # 1/m: the local controller's gain; its loop crosses over near 6 rad/s, below the
# hydraulic resonance (about 55 rad/s at the defaults) and its damping's limit 2 zeta omega_n
PASS_SPEEDS = (0.005, 0.01, 0.02, 0.04, 0.08)  # m/s
# Passes for the static friction model: all faster than the example cylinder's falling band
# (53 mm/s, falling_friction_speed), the fastest a third of the nominal valve speed (U_ff 0.74).
STATIC_PASS_SPEEDS = (0.06, 0.08, 0.12, 0.16, 0.24)  # m/s
REST_SHARE = 1 / 40  # of the duration: the rest between two passes (0.2 s in 8 s)
RECORDED = ("y", "p_A", "p_B")

# The cylinder the synthetic recordings come from unless told otherwise: a cylinder like
# plant.toml's but not the same (each identified parameter off its default by 10-40 %), so that a
# fit started from the defaults has something to find.
EXAMPLE_CYLINDER = {"m": 62.0, "E_oil": 2.3e7, "K_v": 1.7e-7, "F_C": 95.0, "F_S": 140.0,
                    "F_v": 230.0, "v_s": 0.014}


@dataclass(frozen=True)
class Programme:
    name: str
    description: str
    duration: float
    pass_speeds: tuple[float, ...] = PASS_SPEEDS  # m/s, the passes' (the other programme has none)

    def reference(self, t: np.ndarray, y0: float) -> tuple[np.ndarray, np.ndarray]:
        """(y_ref, U_ff) at times ``t`` for a piston starting at ``y0``."""
        if self.name == "passes":
            offset, velocity = _passes(t, self.duration, self.pass_speeds)
            return y0 + offset, velocity / nominal_valve_speed()
        return y0 + _small_motions_and_steps(t, self.duration), _chirp(t, self.duration)


def nominal_valve_speed() -> float:
    """m/s per unit of U at plant.toml's values, with half the supply pressure across the orifice."""
    nominal = default_parameters()
    return nominal["K_v"] * math.sqrt(nominal["p_0"] / 2) / nominal["A_A"]


def falling_friction_speed(parameters: dict[str, float]) -> float:
    """The speed (m/s) below which the static Stribeck law's force falls as the speed rises,
    v_s ln(F_S / (v_s F_v)) (0 if it never falls): sliding there is unstable, the piston sticks
    and slips."""
    F_S, F_v, v_s = parameters["F_S"], parameters["F_v"], parameters["v_s"]
    return v_s * math.log(F_S / (v_s * F_v)) if F_S > v_s * F_v else 0.0


def pass_leg(duration: float, pass_speeds) -> float:
    """Each leg's time (s): the legs share what the rests leave of the duration."""
    legs = 2 * len(pass_speeds)
    return (duration - REST_SHARE * duration * (legs + 1)) / legs


def _passes(t: np.ndarray, duration: float, pass_speeds) -> tuple[np.ndarray, np.ndarray]:
    """Out and back at each of ``pass_speeds``, a rest after each leg. The offset from the
    start and its velocity."""
    rest, leg = REST_SHARE * duration, pass_leg(duration, pass_speeds)
    offset, velocity = np.zeros_like(t), np.zeros_like(t)
    start = rest
    for speed in pass_speeds:
        for direction in (1.0, -1.0):
            local = np.clip(t - start, 0.0, leg)
            offset += direction * speed * local
            velocity += np.where((t >= start) & (t < start + leg), direction * speed, 0.0)
            start += leg + rest
    return offset, velocity


def _small_motions_and_steps(t: np.ndarray, duration: float) -> np.ndarray:
    """The first quarter: a 1 Hz sine of 0.5 mm (reversals within the presliding); the second:
    steps of +-30 mm and +-10 mm; then back at the start for the chirp."""
    quarter = duration / 4
    small = np.where(t < quarter, 5e-4 * np.sin(2 * math.pi * 1.0 * t), 0.0)
    levels = (0.03, -0.03, 0.01, -0.01)
    steps = np.zeros_like(t)
    for i, level in enumerate(levels):
        inside = (t >= quarter * (1 + i / len(levels))) & (t < quarter * (1 + (i + 1) / len(levels)))
        steps = np.where(inside, level, steps)
    return small + steps


def _chirp(t: np.ndarray, duration: float) -> np.ndarray:
    """A valve signal of amplitude 0.15 sweeping 2 Hz to 20 Hz over the second half."""
    start = duration / 2
    tau = np.clip(t - start, 0.0, None)
    span = duration - start
    f0, f1 = 2.0, 20.0
    phase = 2 * math.pi * (f0 * tau + (f1 - f0) * tau ** 2 / (2 * span))
    return np.where(t >= start, 0.15 * np.sin(phase), 0.0)


def programmes(duration: float = PROGRAMME_DURATION,
               pass_speeds: tuple[float, ...] = PASS_SPEEDS) -> tuple[Programme, ...]:
    return (Programme("passes", "constant-velocity passes both ways at "
                      + ", ".join(f"{v * 1e3:g}" for v in pass_speeds) + " mm/s, rests between",
                      duration, tuple(pass_speeds)),
            Programme("dynamic", "small motions (0.5 mm, 1 Hz), reference steps of 30 and 10 mm, "
                      "a valve chirp 2-20 Hz", duration))


@dataclass(frozen=True)
class SensorLevels:
    """The recording's sensors: position resolution and white noise (m), pressure noise (Pa)."""

    position_resolution: float
    position_std: float
    pressure_std: float

    @classmethod
    def data_sheet(cls) -> "SensorLevels":
        levels = data_sheet_noise()
        return cls(levels["position_resolution"], levels["position_std"], levels["pressure_std"])


def record(programme: Programme, parameters: dict[str, float], sensors: SensorLevels, seed: int,
           index: int, fmu: str, tolerance: float) -> dict[str, np.ndarray]:
    """The recording of ``programme`` on the plant of ``parameters`` (plant names, SI; the FMU's
    defaults for the others): time, U, F_d and the measured RECORDED, the noise drawn from
    numpy's generator seeded with (seed, index)."""
    merged = default_parameters() | parameters
    rng = np.random.default_rng([seed, index])
    steps = int(round(programme.duration / SAMPLING_STEP)) + 1
    time = np.arange(steps) * SAMPLING_STEP
    y_ref, U_ff = programme.reference(time, merged["y_start"])
    position_noise = sensors.position_std * rng.standard_normal(steps)
    pressure_noise = sensors.pressure_std * rng.standard_normal((2, steps))
    # where the position sensor's grid lies against the plant's zero: a seeded draw within one
    # step (with the grid on the zero, every seed's positions would be the same numbers)
    grid = sensors.position_resolution * rng.uniform()
    U_max = merged["U_max"]
    out = {name: np.empty(steps) for name in ("U", "F_d", *RECORDED)}
    out["F_d"][:] = 0.0
    with FmuPlant(fmu, parameters, tolerance=tolerance) as plant:
        for k in range(steps):
            outputs = plant.outputs()
            y, p_A, p_B = (outputs[OUTPUTS.index(name)] for name in RECORDED)
            measured = y + position_noise[k]
            if sensors.position_resolution:
                q = sensors.position_resolution
                measured = q * math.floor((measured - grid) / q + 0.5) + grid
            U = min(max(K_P * (y_ref[k] - measured) + U_ff[k], -U_max), U_max)
            out["y"][k], out["U"][k] = measured, U
            out["p_A"][k], out["p_B"][k] = p_A + pressure_noise[0, k], p_B + pressure_noise[1, k]
            if k + 1 < steps:
                plant.set_inputs(U, 0.0)
                plant.step(k * SAMPLING_STEP, SAMPLING_STEP)
    return {"time": time} | out


def _write_table(path: Path, comment: str, columns: dict[str, tuple[str, np.ndarray]]) -> None:
    header = ",".join(f"{name} [{unit}]" for name, (unit, _) in columns.items())
    table = np.column_stack([values for _, values in columns.values()])
    line = ",".join(["%.17g"] * len(columns)) + "\n"
    with replacing(path) as f:
        f.write(f"# {comment}\n{header}\n")
        f.write("".join(line % tuple(row) for row in table.tolist()))


def write_experiments(out: Path, parameters: dict[str, float], sensors: SensorLevels, seed: int,
                      duration: float, fmu: str, tolerance: float,
                      pass_speeds: tuple[float, ...] = PASS_SPEEDS) -> list[Path]:
    """The programmes (``out/programmes/<name>.csv``), their recordings on the plant of
    ``parameters`` (``out/<name>.csv``) and what made them (``out/experiment.json``); returns
    the recordings' paths."""
    (out / "programmes").mkdir(exist_ok=True)
    unit = units()
    recordings = []
    for index, programme in enumerate(programmes(duration, pass_speeds)):
        recorded = record(programme, parameters, sensors, seed, index, fmu, tolerance)
        y_ref, U_ff = programme.reference(recorded["time"], (default_parameters() | parameters)["y_start"])
        _write_table(out / "programmes" / f"{programme.name}.csv",
                     f"hydrocyl experiment: programme {programme.name}: {programme.description}; "
                     f"U = clip({K_P:g} 1/m (y_ref - y) + U_ff, +-U_max)",
                     {"time": ("s", recorded["time"]), "y_ref": ("m", y_ref), "U_ff": ("1", U_ff)})
        path = out / f"{programme.name}.csv"
        _write_table(path, f"hydrocyl experiment: the plant FMU under programme {programme.name}, "
                     f"sensor noise seeded with ({seed}, {index})",
                     {"time": ("s", recorded["time"])}
                     | {name: (unit[name], recorded[name]) for name in ("U", "F_d", *RECORDED)})
        recordings.append(path)
    write_json({"plant": default_parameters() | parameters, "sensors": asdict(sensors), "seed": seed,
                "sampling_step": SAMPLING_STEP, "K_P": K_P, "tolerance": tolerance,
                "pass_speeds": list(pass_speeds),
                "programmes": {p.name: {"description": p.description, "duration": p.duration}
                               for p in programmes(duration, pass_speeds)},
                "recordings": [path.name for path in recordings]}, out / "experiment.json")
    return recordings
