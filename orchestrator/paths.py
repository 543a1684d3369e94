"""Where the project's files come from, and where its writes go (docs/install.md).

Read: the data of ``hydrocyl.models`` (plant table, scenarios, sweeps, validation cases), the C
sources ``fmu_src/`` and the prebuilt FMUs. ``RESOURCE_ROOT`` holds ``models/`` and ``fmu_src/``
in either of two places:

- a checkout (the package imported from ``orchestrator/`` of a source tree, as make setup's
  editable install does): the tree itself, and the FMUs are what ``hydrocyl build-fmu`` wrote
  to its ``build/``;
- an installed wheel: package data inside the package (found with importlib.resources), with
  the prebuilt FMUs in ``fmus/<FMI version>/<model>.fmu``.

Written: where the user says (``--out``), else the current directory. The default of
``hydrocyl build-fmu`` is ``build/`` of the checkout, or ``build/`` in the current directory
when installed; nothing is ever written into the installed package.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from hydrocyl.errors import UserError

PACKAGE = Path(str(resources.files("hydrocyl")))
CHECKOUT = PACKAGE.parent if PACKAGE.name == "orchestrator" else None
RESOURCE_ROOT = CHECKOUT or PACKAGE
FMU_SOURCES = RESOURCE_ROOT / "fmu_src"
# the FMI layer that knows no model; beside it one folder per model, named after its identifier
GENERIC_SOURCES = FMU_SOURCES / "generic"
PACKAGED_FMUS = PACKAGE / "fmus"
BUILD_DIR = CHECKOUT / "build" if CHECKOUT else Path("build")
PLANT_IDENTIFIER = "HydraulicCylinderLuGre"
PLANT_SOURCES = FMU_SOURCES / PLANT_IDENTIFIER
# the adaptive controller's FMU (docs/controller-fmu.md)
CONTROLLER_IDENTIFIER = "AdaptiveController"
CONTROLLER_SOURCES = FMU_SOURCES / CONTROLLER_IDENTIFIER
# a scenario's nominal trajectory and disturbance as an FMU, for the closed loop as an SSP
SCENARIO_SIGNALS_IDENTIFIER = "ScenarioSignals"
SCENARIO_SIGNALS_SOURCES = FMU_SOURCES / SCENARIO_SIGNALS_IDENTIFIER
FMI_VERSIONS = (2, 3)


def _fmi_version(fmi_version: int | str) -> int:
    version = str(fmi_version).removesuffix(".0")
    if version not in {str(v) for v in FMI_VERSIONS}:
        raise UserError(f"FMI version {fmi_version!r}: the FMUs are FMI 2.0 or 3.0 (give 2 or 3)")
    return int(version)


def built_fmu(fmi_version: int | str = 2, model: str = PLANT_IDENTIFIER, sanitize: bool = False) -> Path:
    """Where ``hydrocyl build-fmu`` writes an FMU unless told otherwise: ``build/<model>.fmu``
    (FMI 2.0), ``build/fmi3/<model>.fmu`` (3.0), the sanitizer builds under ``build/sanitize/``."""
    folder = BUILD_DIR / "sanitize" if sanitize else BUILD_DIR
    if _fmi_version(fmi_version) == 3:
        folder = folder / "fmi3"
    return folder / f"{model}.fmu"


def packaged_fmu_path(fmi_version: int | str, model: str) -> Path:
    """The wheel's prebuilt FMU: ``fmus/2.0/<model>.fmu`` or ``fmus/3.0/<model>.fmu``."""
    return PACKAGED_FMUS / f"{_fmi_version(fmi_version)}.0" / f"{model}.fmu"


def default_fmu(fmi_version: int | str = 2, model: str = PLANT_IDENTIFIER) -> Path:
    """The FMU the commands use unless given one: in a checkout the one built in ``build/``, in an
    installed wheel the prebuilt one of its package data."""
    return built_fmu(fmi_version, model) if CHECKOUT else packaged_fmu_path(fmi_version, model)


def fmu_path(fmi_version: int | str = 2, model: str = PLANT_IDENTIFIER) -> Path:
    """``default_fmu``, checked to exist: the path to hand to fmpy or any other importer."""
    path = default_fmu(fmi_version, model)
    if not path.is_file():
        if CHECKOUT:
            raise UserError(f"no FMU at {path}: build it with 'hydrocyl build-fmu'")
        shipped = sorted(f"{p.parent.name}/{p.stem}" for p in PACKAGED_FMUS.glob("*/*.fmu"))
        raise UserError(f"this installation ships no FMI {_fmi_version(fmi_version)}.0 FMU of "
                        f"{model!r} (it ships: {', '.join(shipped) or 'none'})")
    return path


def shown_path(path: str | Path) -> str:
    """A path among the resources relative to ``RESOURCE_ROOT`` (``models/scenarios/fig1.toml``
    from a checkout and from a wheel alike), any other path as it is."""
    try:
        return str(Path(path).resolve().relative_to(RESOURCE_ROOT.resolve()))
    except ValueError:
        return str(path)


DEFAULT_FMU = default_fmu(2)
BUILT_FMU = built_fmu(2)
