"""A model the generic FMI layer hosts, as the Reference FMUs lay them out: the layer in
``fmu_src/generic/`` (no model in it), the model in a folder of its own named after its model
identifier (``fmu_src/HydraulicCylinderLuGre/``: its ``model.h``, its C files and the generated
``model_variables.h``), its variables in its table (``models/plant.toml``). Every function of
the build takes a model; a second model needs only its folder and its table.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hydrocyl.errors import UserError
from hydrocyl.models.parameters import PLANT
from hydrocyl.models.table import ModelTable
from hydrocyl.paths import (CONTROLLER_IDENTIFIER, CONTROLLER_SOURCES, GENERIC_SOURCES,
                            PLANT_SOURCES, SCENARIO_SIGNALS_IDENTIFIER, SCENARIO_SIGNALS_SOURCES)

GENERATED_HEADER = "model_variables.h"
# The generic layer's files in an FMU of either FMI version (each adds its own API layer).
GENERIC_SOURCE_FILES = ("variables.c", "solver.c", "rosenbrock.c", "cosimulation.c",
                        "instance.c", "fmu_state.c")
GENERIC_HEADER_FILES = ("model_interface.h", "solver.h", "rosenbrock.h", "cosimulation.h",
                        "instance.h", "fmu_state.h")
# each FMI version's API over the generic layer
FMI_LAYERS = {2: "fmi2Functions.c", 3: "fmi3Functions.c"}
# the build tool that derives the ModelStructure (structure.py); not in the FMU
PROBE_SOURCE = "dependencies.c"


@dataclass(frozen=True)
class FmuModel:
    """``sources``: the model's C folder, named after its model identifier; ``table``: its
    variables; ``generic``: the generic layer's folder."""

    sources: Path
    table: ModelTable
    generic: Path = GENERIC_SOURCES

    @property
    def identifier(self) -> str:
        """The modelIdentifier (and modelName) of its FMUs, the name of their binaries."""
        return self.sources.name

    @property
    def committed_header(self) -> Path:
        """The generated header kept in the model's folder, so that ``make -C fmu_src`` needs no
        Python step."""
        return self.sources / GENERATED_HEADER

    def model_source_files(self) -> tuple[str, ...]:
        """The model's own C files (every ``.c`` of its folder)."""
        return self._own("*.c")

    def model_header_files(self) -> tuple[str, ...]:
        """The model's own headers (every ``.h`` of its folder but the generated one)."""
        return tuple(name for name in self._own("*.h") if name != GENERATED_HEADER)

    def source_files(self, fmi_version: int) -> tuple[str, ...]:
        """The C files of its FMU of ``fmi_version``: the model's, the generic layer's, the
        version's API."""
        return self.model_source_files() + GENERIC_SOURCE_FILES + (FMI_LAYERS[fmi_version],)

    def header_files(self) -> tuple[str, ...]:
        """The hand-written headers of its FMU (the generated one comes on top)."""
        return self.model_header_files() + GENERIC_HEADER_FILES

    def path_of(self, name: str) -> Path:
        """Where the source file ``name`` of its FMU is: the model's folder or the generic one."""
        return self.generic / name if (self.generic / name).is_file() else self.sources / name

    def _own(self, pattern: str) -> tuple[str, ...]:
        if not self.sources.is_dir():
            raise UserError(f"no model folder {self.sources}")
        names = tuple(sorted(path.name for path in self.sources.glob(pattern)))
        clashes = [name for name in names if (self.generic / name).exists()]
        if clashes:
            raise UserError(f"{self.sources}: {', '.join(clashes)} would replace the generic "
                            f"layer's file of that name in the FMU's flat sources/: rename it")
        return names


PLANT_MODEL = FmuModel(PLANT_SOURCES, PLANT)
# the adaptive controller (docs/controller-fmu.md), its table beside the plant's
CONTROLLER_MODEL = FmuModel(CONTROLLER_SOURCES, ModelTable(PLANT.path.with_name("controller.toml"),
                                                           CONTROLLER_IDENTIFIER))
# a scenario's nominal trajectory and disturbance (the closed loop as an SSP, hydrocyl.cosim.ssp)
SCENARIO_SIGNALS_MODEL = FmuModel(SCENARIO_SIGNALS_SOURCES,
                                  ModelTable(PLANT.path.with_name("scenario_signals.toml"),
                                             SCENARIO_SIGNALS_IDENTIFIER))
