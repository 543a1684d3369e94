"""``hydrocyl export-fmu --out DIR``: the shipped FMUs copied out, for other FMI tools."""
from __future__ import annotations

import shutil
from pathlib import Path

from hydrocyl.fmu.release import shipped_fmus


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "export-fmu", help="copy the FMUs (FMI 2.0 and 3.0) into a folder, for other FMI tools",
        description="Copy every FMU this installation ships (a wheel's prebuilt ones; in a "
        "checkout, those 'hydrocyl build-fmu' built) to OUT/<FMI version>/<model>.fmu: the plant "
        "(OUT/2.0/HydraulicCylinderLuGre.fmu, OUT/3.0/...), the adaptive controller "
        "(AdaptiveController.fmu) and the scenario's signals (ScenarioSignals.fmu), one folder "
        "per FMI version as the Modelica Reference FMUs are laid out, the file named after the "
        "model.")
    parser.add_argument("--out", type=Path, default=Path("."),
                        help="the folder to copy them into (default: the current directory)")
    parser.set_defaults(func=main)


def main(args) -> int:
    for relative, fmu in shipped_fmus():
        target = args.out / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(fmu, target)
        print(f"wrote {target}")
    return 0
