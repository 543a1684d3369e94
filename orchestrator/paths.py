"""Where the project's files are: the source tree and the default build output."""
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[1]
FMU_SOURCES = PROJECT_ROOT / "fmu_src"
BUILD_DIR = PROJECT_ROOT / "build"
MODEL_NAME = "HydraulicCylinderLuGre"
DEFAULT_FMU = BUILD_DIR / f"{MODEL_NAME}.fmu"
