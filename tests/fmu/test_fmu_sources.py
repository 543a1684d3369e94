"""fmu_src/ on its own: the committed generated header is current, `make -C fmu_src` builds the
binary the FMU ships, the generic FMI layer (fmu_src/generic/) knows no cylinder, and the
ModelStructure derived from the equations finds every branch's dependencies."""
from __future__ import annotations

import re
import shutil
import subprocess
import zipfile

import pytest

from hydrocyl.models.parameters import plant_variables
from hydrocyl.fmu import build as builder
from hydrocyl.fmu.header import SOLVER_PARAMETERS, header_is_current
from hydrocyl.fmu.model import (CONTROLLER_MODEL, GENERIC_HEADER_FILES, PLANT_MODEL, PROBE_SOURCE,
                                SCENARIO_SIGNALS_MODEL, FmuModel)
from hydrocyl.fmu.structure import derive_model_structure
from hydrocyl.paths import (CONTROLLER_IDENTIFIER, FMU_SOURCES, GENERIC_SOURCES, PLANT_IDENTIFIER,
                            PLANT_SOURCES, SCENARIO_SIGNALS_IDENTIFIER)
from support import Plant, fmu_path

GENERIC_FILES = sorted(path.name for path in GENERIC_SOURCES.iterdir())


@pytest.mark.parametrize("model", [PLANT_MODEL, CONTROLLER_MODEL, SCENARIO_SIGNALS_MODEL],
                         ids=lambda m: m.identifier)
def test_committed_header_is_current(model):
    assert header_is_current(model), (
        f"{model.committed_header} is not what {model.table.path.name} gives: run "
        "`.venv/bin/hydrocyl build-fmu --write-header` (with the model's --model and --table) "
        "and commit it")


def test_fmu_src_holds_the_generic_layer_and_one_folder_per_model():
    assert sorted(p.name for p in FMU_SOURCES.iterdir() if p.is_dir() and p.name != "build") == \
        sorted(["generic", PLANT_IDENTIFIER, CONTROLLER_IDENTIFIER, SCENARIO_SIGNALS_IDENTIFIER])
    # every file is the generic layer's or the model's, and each FMU version takes all of them
    # but the other version's API and the build's dependency probe
    for model in (PLANT_MODEL, CONTROLLER_MODEL, SCENARIO_SIGNALS_MODEL):
        assert set(model.source_files(2) + model.source_files(3)
                   + model.header_files()) | {PROBE_SOURCE} == \
            set(GENERIC_FILES) | {"model.c", "model.h"}
    assert set(GENERIC_HEADER_FILES) <= set(GENERIC_FILES)


def test_the_generic_layer_names_no_variable_and_no_name_of_the_cylinder():
    # (one-letter names such as v and a are also C identifiers and words; the states are caught
    # by their STATE_ indices; the table's generic macros MODEL_STATES, MODEL_STATE_SCALES are not)
    names = {v.name for v in plant_variables() if len(v.name) > 1} - set(SOLVER_PARAMETERS)
    for file_name in GENERIC_FILES:
        text = (GENERIC_SOURCES / file_name).read_text()
        found = {name for name in names if re.search(rf"\b{re.escape(name)}\b", text)}
        assert not found, f"{file_name} names the model's variables {sorted(found)}"
        states = {v.name for v in plant_variables() if v.state}
        assert not any(re.search(rf"\bSTATE_{name.upper()}\b", text) for name in states), \
            f"{file_name} names a state of the model"
        assert PLANT_IDENTIFIER not in text and "plant.toml" not in text, file_name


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
    shutil.copy(tmp_path / "out" / f"{PLANT_IDENTIFIER}.so",
                unzipped / "binaries" / "linux64" / f"{PLANT_IDENTIFIER}.so")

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


def _staged_sources(tmp_path, model=PLANT_MODEL):
    sources, _ = builder.stage(model, tmp_path, model.source_files(2), builder.PLATFORM)
    return sources


def test_derived_structure_finds_the_dependencies_of_every_branch(tmp_path):
    structure = derive_model_structure(PLANT_MODEL, _staged_sources(tmp_path))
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
    # friction reads neither pressure nor valve; the probe visits every friction model's branch,
    # so the choice itself and the static models' regularisation velocity are found too
    assert set(structure.outputs["F_f"]) == {"v", "z", "sigma_0", "sigma_1", "F_C", "F_S", "F_v",
                                             "v_s", "friction_model", "v_reg"}


def test_a_model_change_changes_the_derived_structure(tmp_path):
    """The lists follow the equations: a model whose friction also reads p_A gets p_A listed."""
    folder = tmp_path / PLANT_IDENTIFIER
    shutil.copytree(PLANT_SOURCES, folder)
    changed = FmuModel(folder, PLANT_MODEL.table)
    model = folder / "model.c"
    text = model.read_text()
    marker = "out[OUTPUT_F_f] = algebraics.F_f;"
    assert marker in text
    model.write_text(text.replace(marker, "out[OUTPUT_F_f] = algebraics.F_f + 1e-9 * x[STATE_P_A];"))
    (tmp_path / "staged").mkdir()
    structure = derive_model_structure(changed, _staged_sources(tmp_path / "staged", changed))
    assert "p_A" in structure.outputs["F_f"] and "p_A_start" in structure.initial("F_f")
