"""hydrocyl: co-simulation of a servo-valve driven differential hydraulic cylinder with LuGre
friction (FMI 2.0 and 3.0 plant FMUs) under the adaptive controller of Tar, Rudas, Bito and
Kosuge.

``hydrocyl.fmu_path(fmi_version=2 | 3)`` is the plant FMU (``PLANT_IDENTIFIER``) for fmpy or any
other importer: the prebuilt one of an installed wheel, or the one ``hydrocyl build-fmu`` built
in a checkout. ``hydrocyl.fmu_path(fmi_version, CONTROLLER_IDENTIFIER)`` is the adaptive
controller's FMU, ``fmu_path(fmi_version, SCENARIO_SIGNALS_IDENTIFIER)`` that of a scenario's
nominal trajectory and disturbance (docs/controller-fmu.md)."""
from hydrocyl.paths import (CONTROLLER_IDENTIFIER, PLANT_IDENTIFIER, SCENARIO_SIGNALS_IDENTIFIER,
                            fmu_path)

# The one place of the version: pyproject.toml reads it from here (a wheel being built from the
# sources has no installed metadata to ask).
__version__ = "0.1.0"

__all__ = ["CONTROLLER_IDENTIFIER", "PLANT_IDENTIFIER", "SCENARIO_SIGNALS_IDENTIFIER", "__version__",
           "fmu_path"]
