"""``hydrocyl experiment --out DIR``: the identification's experiment programmes and what the
plant FMU records under them (docs/identification.md)."""
from __future__ import annotations

import math
from pathlib import Path

from hydrocyl.cli.identify import assignments
from hydrocyl.cli.sweep import option
from hydrocyl.errors import UserError
from hydrocyl.models import ranges
from hydrocyl.models.parameters import FRICTION_MODELS, check_parameters, default_parameters
from hydrocyl.paths import DEFAULT_FMU
from hydrocyl.studies.identification.design import (EXAMPLE_CYLINDER, PASS_SPEEDS,
                                                    PROGRAMME_DURATION, SensorLevels,
                                                    falling_friction_speed, nominal_valve_speed,
                                                    pass_leg, write_experiments)
from hydrocyl.studies.identification.fit import FIT_RTOL
from hydrocyl.studies.run import output_folder


def register(subparsers) -> None:
    data_sheet = SensorLevels.data_sheet()
    parser = subparsers.add_parser(
        "experiment", help="write identification experiments: programmes and synthetic recordings",
        description="Write the programmes that make the plant's parameters identifiable (slow "
        "constant-velocity passes both ways; small motions, reference steps and a valve chirp), "
        "under a local position controller, to OUT/programmes/, and what the plant FMU records "
        "under them (time, U, F_d, y, p_A, p_B with seeded sensor noise) to OUT/passes.csv and "
        "OUT/dynamic.csv, for hydrocyl identify; OUT/experiment.json says what made them.")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="settings",
                        help="a plant parameter of the recorded cylinder (default: the example "
                        "cylinder, plant.toml's values but " + ", ".join(
                            f"{k}={v:g}" for k, v in EXAMPLE_CYLINDER.items()) + "); repeatable")
    parser.add_argument("--duration", type=float, default=PROGRAMME_DURATION,
                        help=f"each programme's duration, s (default: {PROGRAMME_DURATION:g})")
    parser.add_argument("--seed", type=int, default=1, help="the sensor noise's seed (default: 1)")
    parser.add_argument("--pass-speeds", default=speeds_text(PASS_SPEEDS), metavar="V,V,...",
                        help="the passes' speeds, m/s; for the static friction model all faster "
                        "than the band where its force falls with speed, e.g. 0.06,0.08,0.12,0.16,0.24 "
                        f"(default: {speeds_text(PASS_SPEEDS)})")
    parser.add_argument("--position-resolution", type=float, default=data_sheet.position_resolution,
                        help=f"m (default: the data sheet's, {data_sheet.position_resolution:g})")
    parser.add_argument("--position-std", type=float, default=data_sheet.position_std,
                        help=f"white noise on the position, m (default: {data_sheet.position_std:g})")
    parser.add_argument("--pressure-std", type=float, default=data_sheet.pressure_std,
                        help=f"white noise on each pressure, Pa (default: {data_sheet.pressure_std:g})")
    parser.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"the plant FMU (default: {DEFAULT_FMU})")
    parser.set_defaults(func=main)


def speeds_text(speeds) -> str:
    return ",".join(f"{v:g}" for v in speeds)


MOST_PASS_SPEEDS = 10  # the rests between 2 n legs must leave them time


def parse_pass_speeds(option_name: str, text: str, parameters: dict[str, float],
                      duration: float) -> tuple[float, ...]:
    """The passes' speeds (m/s) of ``text``, checked: numbers above 0, a valve feed-forward
    within U_max, each leg inside the stroke from y_start on the plant of ``parameters``."""
    speeds = []
    for item in text.split(","):
        try:
            speed = float(item)
        except ValueError:
            raise UserError(f"{option_name}: {item.strip()[:40]!r} is not a number") from None
        if not (math.isfinite(speed) and speed > 0):
            raise UserError(f"{option_name}: {item.strip()[:40]} must be a speed above 0 m/s")
        speeds.append(speed)
    if len(speeds) > MOST_PASS_SPEEDS:
        raise UserError(f"{option_name}: {len(speeds)} speeds; at most {MOST_PASS_SPEEDS}")
    plant = default_parameters() | parameters
    fastest, leg = max(speeds), pass_leg(duration, speeds)
    if fastest / nominal_valve_speed() > plant["U_max"]:
        raise UserError(f"{option_name}: {fastest:g} m/s needs a valve signal of "
                        f"{fastest / nominal_valve_speed():.3g}, above U_max = {plant['U_max']:g} "
                        f"(the nominal valve speed is {nominal_valve_speed():.3g} m/s)")
    if plant["y_start"] + fastest * leg > plant["H"]:
        raise UserError(f"{option_name}: a leg of {leg:.3g} s at {fastest:g} m/s goes "
                        f"{fastest * leg:.3g} m from y_start = {plant['y_start']:g} m, beyond the "
                        f"stroke H = {plant['H']:g} m (slower passes, or a shorter --duration)")
    return tuple(speeds)


def main(args) -> int:
    settings = assignments("--set", args.settings)
    for name, value in settings.items():
        if name not in default_parameters():
            raise UserError(f"--set {name}: no plant parameter {name!r}")
        if f"plant.{name}" in ranges.RANGES:  # a code has none: check_parameters checks it
            option(f"plant.{name}", value)
    parameters = EXAMPLE_CYLINDER | settings
    try:
        check_parameters(parameters)
    except ValueError as error:
        raise UserError(f"--set: {error}") from None
    option("--duration", args.duration)
    option("--seed", args.seed)
    pass_speeds = parse_pass_speeds("--pass-speeds", args.pass_speeds, parameters, args.duration)
    for name in ("position_resolution", "position_std", "pressure_std"):
        option(f"noise.{name}", getattr(args, name))
    if not Path(args.fmu).exists():
        raise UserError(f"no FMU at {args.fmu} (build it with 'hydrocyl build-fmu')")
    out = output_folder(args.out)
    sensors = SensorLevels(args.position_resolution, args.position_std, args.pressure_std)
    paths = write_experiments(out, parameters, sensors, args.seed, args.duration, str(args.fmu), FIT_RTOL,
                              pass_speeds)
    plant = default_parameters() | parameters
    band = falling_friction_speed(plant)
    slow = [v for v in pass_speeds if v < band]
    if FRICTION_MODELS.get(plant["friction_model"]) == "Stribeck" and slow:
        print(f"note: the recorded static friction law falls with speed below {band:.3g} m/s, so "
              f"the passes at {speeds_text(slow)} m/s stick and slip (docs/identification.md)")
    print(f"wrote {', '.join(str(p) for p in paths)} (the programmes in {out / 'programmes'}, "
          f"what made them in {out / 'experiment.json'})")
    return 0
