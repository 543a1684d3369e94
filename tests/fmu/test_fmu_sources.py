"""fmu_src/ on its own: the committed generated header is current, `make -C fmu_src` builds the
binary the FMU ships, the FMI layers know no cylinder, and the ModelStructure derived from the
equations finds every branch's dependencies."""
from __future__ import annotations

import re
import shutil
import subprocess
import zipfile

import pytest

from hydrocyl.models.parameters import plant_variables
from hydrocyl.fmu import build as builder
from hydrocyl.fmu import fmi3
from hydrocyl.fmu.header import COMMITTED_HEADER, generate_header
from hydrocyl.fmu.structure import derive_model_structure
from hydrocyl.paths import FMU_SOURCES, MODEL_NAME
from support import Plant, fmu_path

# The files of fmu_src that know no model (model_interface.h documents the split).
GENERIC_FILES = ("model_interface.h", "variables.c", "solver.h", "solver.c", "rosenbrock.h",
                 "rosenbrock.c", "cosimulation.h", "cosimulation.c", "instance.h", "instance.c",
                 "fmu_state.h", "fmu_state.c", "fmi2Functions.c", "fmi3Functions.c")
# Parameters every hosted model has: the embedded solver's tolerances and method.
SOLVER_PARAMETERS = {"rtol", "atol", "solver"}


def test_committed_header_is_current():
    assert COMMITTED_HEADER.read_text() == generate_header(), (
        "fmu_src/model_variables.h is not what models/plant.toml gives: run "
        "`.venv/bin/hydrocyl build-fmu --write-header` and commit it")


def test_the_fmi_layers_name_no_variable_of_the_cylinder():
    # (one-letter names such as v and a are also C identifiers and words; the states are caught
    # by their STATE_ indices; the table's generic macros MODEL_STATES, MODEL_STATE_SCALES are not)
    names = {v.name for v in plant_variables() if len(v.name) > 1} - SOLVER_PARAMETERS
    for file_name in GENERIC_FILES:
        text = (FMU_SOURCES / file_name).read_text()
        found = {name for name in names if re.search(rf"\b{re.escape(name)}\b", text)}
        assert not found, f"{file_name} names the model's variables {sorted(found)}"
        assert not re.search(r"\bSTATE_[A-Z]", text), f"{file_name} names a state of the model"
    assert set(GENERIC_FILES) | {"model.c", "model.h"} == \
        set(builder.SOURCE_FILES + builder.HEADER_FILES + fmi3.SOURCE_FILES)


def test_make_builds_the_binary_the_fmu_ships(tmp_path):
    """`make -C fmu_src` (no Python step but finding fmpy's FMI headers) gives a binary that
    steps bit for bit like the one `hydrocyl build-fmu` packed."""
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    sources = tmp_path / "fmu_src"
    shutil.copytree(FMU_SOURCES, sources, ignore=shutil.ignore_patterns("build"))
    result = subprocess.run(["make", "-C", str(sources), f"FMI_HEADERS={builder.FMI_HEADERS}",
                             f"OUT={tmp_path / 'out'}"], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    unzipped = tmp_path / "unzipped"
    with zipfile.ZipFile(fmu_path()) as fmu:
        fmu.extractall(unzipped)
    shutil.copy(tmp_path / "out" / f"{MODEL_NAME}.so",
                unzipped / "binaries" / "linux64" / f"{MODEL_NAME}.so")

    def run(unzip):
        plant = Plant(unzip_directory=unzip).start({"E_oil": 1.8e9})
        rows = []
        for k in range(300):
            plant.set(U=0.6 * (-1) ** (k // 100), F_d=200.0)
            plant.step(1e-3)
            rows.append(plant.get())
        plant.free()
        return rows

    assert run(str(unzipped)) == run(None)


def test_derived_structure_finds_the_dependencies_of_every_branch(tmp_path):
    sources = tmp_path / "sources"
    sources.mkdir()
    for name in builder.SOURCE_FILES + builder.HEADER_FILES:
        shutil.copy(FMU_SOURCES / name, sources / name)
    (sources / "model_variables.h").write_text(generate_header())
    structure = derive_model_structure(sources, FMU_SOURCES)
    # states are outputs of themselves only
    for state in ("y", "v", "p_A", "p_B", "z"):
        assert structure.outputs[state] == (state,)
        assert structure.start[state] == (f"{state}_start",)
    # the end stops act on a only outside [0, H]: found all the same
    assert {"k_stop", "d_stop", "H", "y"} <= set(structure.outputs["a"])
    # the valve's saturation acts only for |U| > U_max
    assert {"U", "U_max", "p_0", "p_r"} <= set(structure.derivatives["p_A"])
    assert "U" not in structure.outputs["a"] and structure.direct_feedthrough("jerk") == ("U", "F_d")
    assert structure.derivatives["y"] == ("v",)
    assert not {"rtol", "atol"} & set(structure.initial("jerk"))
    # friction reads neither pressure nor valve
    assert set(structure.outputs["F_f"]) == {"v", "z", "sigma_0", "sigma_1", "F_C", "F_S", "F_v",
                                             "v_s"}


def test_a_model_change_changes_the_derived_structure(tmp_path):
    """The lists follow the equations: a model whose friction also reads p_A gets p_A listed."""
    sources = tmp_path / "sources"
    sources.mkdir()
    for name in builder.SOURCE_FILES + builder.HEADER_FILES:
        shutil.copy(FMU_SOURCES / name, sources / name)
    (sources / "model_variables.h").write_text(generate_header())
    model = sources / "model.c"
    text = model.read_text()
    marker = "out[OUTPUT_F_f] = algebraics.F_f;"
    assert marker in text
    model.write_text(text.replace(marker, "out[OUTPUT_F_f] = algebraics.F_f + 1e-9 * x[STATE_P_A];"))
    structure = derive_model_structure(sources, FMU_SOURCES)
    assert "p_A" in structure.outputs["F_f"] and "p_A_start" in structure.initial("F_f")
