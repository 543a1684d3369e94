"""``hydrocyl experiment --out DIR``: the identification's experiment programmes and what the
plant FMU records under them (docs/identification.md)."""
from __future__ import annotations

from pathlib import Path

from hydrocyl.cli.identify import assignments
from hydrocyl.cli.sweep import option
from hydrocyl.errors import UserError
from hydrocyl.models import ranges
from hydrocyl.models.parameters import check_parameters, default_parameters
from hydrocyl.paths import DEFAULT_FMU
from hydrocyl.studies.identification.design import (EXAMPLE_CYLINDER, PROGRAMME_DURATION,
                                                    SensorLevels, write_experiments)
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
    parser.add_argument("--position-resolution", type=float, default=data_sheet.position_resolution,
                        help=f"m (default: the data sheet's, {data_sheet.position_resolution:g})")
    parser.add_argument("--position-std", type=float, default=data_sheet.position_std,
                        help=f"white noise on the position, m (default: {data_sheet.position_std:g})")
    parser.add_argument("--pressure-std", type=float, default=data_sheet.pressure_std,
                        help=f"white noise on each pressure, Pa (default: {data_sheet.pressure_std:g})")
    parser.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"the plant FMU (default: {DEFAULT_FMU})")
    parser.set_defaults(func=main)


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
    for name in ("position_resolution", "position_std", "pressure_std"):
        option(f"noise.{name}", getattr(args, name))
    if not Path(args.fmu).exists():
        raise UserError(f"no FMU at {args.fmu} (build it with 'hydrocyl build-fmu')")
    out = output_folder(args.out)
    sensors = SensorLevels(args.position_resolution, args.position_std, args.pressure_std)
    paths = write_experiments(out, parameters, sensors, args.seed, args.duration, str(args.fmu), FIT_RTOL)
    print(f"wrote {', '.join(str(p) for p in paths)} (the programmes in {out / 'programmes'}, "
          f"what made them in {out / 'experiment.json'})")
    return 0
