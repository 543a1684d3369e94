"""`hydrocyl build-fmu`: the FMU's contents, model description, binary and sources-only build."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

from hydrocyl.models.parameters import derivative_variables, plant_variables
from hydrocyl.fmu import build as builder
from hydrocyl.cli import main
from hydrocyl.errors import UserError
from hydrocyl.fmu.cross_compile import available_targets
from hydrocyl.fmu.model import PLANT_MODEL, FmuModel
from hydrocyl.paths import FMU_SOURCES, PLANT_IDENTIFIER
from support import (FMI2_CS_FUNCTIONS, FMI2_ME_FUNCTIONS, OUTPUTS, Plant, fmu_path,
                     model_description)

BINARY = f"binaries/linux64/{PLANT_IDENTIFIER}.so"


def test_fmu_holds_description_binary_and_every_source():
    with zipfile.ZipFile(fmu_path()) as fmu:
        names = set(fmu.namelist())
    expected_sources = {f"sources/{name}" for name in PLANT_MODEL.source_files(2)
                        + PLANT_MODEL.header_files()}
    # a cross-compiled binary for every target whose compiler is installed (CI installs mingw-w64)
    cross_binaries = {f"binaries/{t.platform}/{PLANT_IDENTIFIER}{t.suffix}"
                      for t in available_targets()}
    assert names == ({"modelDescription.xml", BINARY, "sources/model_variables.h"}
                     | expected_sources | cross_binaries)
    # the FMI headers come from fmpy at build time, never from a copy in the repository
    assert not list(FMU_SOURCES.rglob("fmi2*.h")) and not list(FMU_SOURCES.rglob("fmi3*.h"))


def test_fmpy_validate_finds_no_problem():
    assert validate_fmu(str(fmu_path())) == []
    result = subprocess.run([sys.executable, "-m", "fmpy.cli", "validate", str(fmu_path())],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "No problems found" in result.stdout


def test_model_description_is_the_table_of_plant_toml():
    md = model_description()
    table = plant_variables()
    derivatives = derivative_variables()
    assert [v.name for v in md.modelVariables] == [v.name for v in table + derivatives]
    assert [v.valueReference for v in md.modelVariables] == list(
        range(1, len(table) + len(derivatives) + 1))
    # after the table, der(x) of every state x, the model exchange interface's derivatives
    states = [v.name for v in table if v.state]
    assert states == ["y", "v", "p_A", "p_B", "z"]
    for variable, state in zip(md.modelVariables[len(table):], states):
        assert variable.name == f"der({state})" and variable.causality == "local"
        assert variable.derivative.name == state and variable.initial == "calculated"
    assert [u.variable.name for u in md.derivatives] == [f"der({s})" for s in states]
    for variable, entry in zip(md.modelVariables, table):
        assert variable.causality == entry.causality
        assert variable.type == entry.type
        assert variable.unit == entry.unit
        assert variable.description == entry.description
        if entry.causality == "parameter":
            assert variable.variability == "fixed" and variable.initial == "exact"
            assert variable._python_type(variable.start) == entry.start
        elif entry.causality == "input":
            assert float(variable.start) == entry.start
        else:
            assert variable.start is None and variable.initial == "calculated"
    assert [u.variable.name for u in md.outputs] == list(OUTPUTS)
    assert [u.variable.name for u in md.initialUnknowns] == list(OUTPUTS) + [
        v.name for v in derivatives]
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    source_set = md.buildConfigurations[0].sourceFileSets[0]
    assert source_set.sourceFiles == list(PLANT_MODEL.source_files(2))
    assert source_set.preprocessorDefinitions == []


def test_units_are_si_with_pressures_displayed_in_bar():
    md = model_description()
    units = {u.name: u for u in md.unitDefinitions}
    pascal = units["Pa"]
    assert (pascal.baseUnit.kg, pascal.baseUnit.m, pascal.baseUnit.s) == (1, -1, -2)
    assert [(d.name, d.factor) for d in pascal.displayUnits] == [("bar", 1e-5)]
    assert (units["N"].baseUnit.kg, units["N"].baseUnit.m, units["N"].baseUnit.s) == (1, 1, -2)
    assert units["m/s3"].baseUnit.m == 1 and units["m/s3"].baseUnit.s == -3
    for name in ("p_A", "p_B", "p_0", "p_r", "E_oil"):
        assert next(v for v in md.modelVariables if v.name == name).displayUnit == "bar"


def test_log_categories_and_default_experiment():
    md = model_description()
    assert [c.name for c in md.logCategories] == [
        "logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal",
        "logStatusPending", "logAll"]
    experiment = md.defaultExperiment
    assert (float(experiment.startTime), float(experiment.stopTime)) == (0.0, 2.0)
    assert float(experiment.stepSize) == 1e-3
    # the tolerance an importer passes to fmi2SetupExperiment (overriding the parameter rtol) is
    # rtol's own default, so the default experiment runs the solver as the FMU's default does
    rtol = next(v for v in plant_variables() if v.name == "rtol")
    assert float(experiment.tolerance) == rtol.start == 1e-6


def test_hand_written_c_holds_no_copy_of_a_default():
    # (solver.c is left out: its Dormand-Prince coefficients are numbers like 500.0 / 1113.0)
    text = "\n".join(PLANT_MODEL.path_of(name).read_text()
                     for name in PLANT_MODEL.source_files(2) + PLANT_MODEL.source_files(3)
                     + PLANT_MODEL.header_files() if name != "solver.c")
    for variable in plant_variables():
        # small integers (the 2 of phi, the 1 of U_max) are everywhere in code
        if variable.start is None or (float(variable.start).is_integer()
                                      and abs(variable.start) < 10):
            continue
        for spelling in {repr(variable.start), f"{variable.start:g}"}:
            assert not re.search(rf"(?<![\w.]){re.escape(spelling)}(?![\w.])", text), \
                f"default of {variable.name} ({spelling}) written into fmu_src"


def test_binary_exports_every_fmi2_function_and_nothing_else(tmp_path):
    with zipfile.ZipFile(fmu_path()) as fmu:
        binary = Path(fmu.extract(BINARY, tmp_path))
    symbols = subprocess.run(["nm", "-D", "--defined-only", str(binary)], capture_output=True,
                             text=True, check=True).stdout
    exported = {line.split()[-1] for line in symbols.splitlines() if " T " in line}
    assert exported == FMI2_CS_FUNCTIONS | FMI2_ME_FUNCTIONS
    dynamic = subprocess.run(["readelf", "-d", str(binary)], capture_output=True, text=True,
                             check=True).stdout
    needed = set(re.findall(r"\(NEEDED\)\s+Shared library: \[(.+?)\]", dynamic))
    assert needed == {"libc.so.6", "libm.so.6"}


def _copied_plant(tmp_path: Path) -> FmuModel:
    """The plant with its folder and the generic layer copied to ``tmp_path``."""
    sources = tmp_path / "fmu_src"
    shutil.copytree(FMU_SOURCES, sources, ignore=shutil.ignore_patterns("build"))
    return FmuModel(sources / PLANT_IDENTIFIER, PLANT_MODEL.table, generic=sources / "generic")


def test_any_compiler_warning_fails_the_build(tmp_path):
    copied = _copied_plant(tmp_path)
    model = copied.sources / "model.c"
    model.write_text(model.read_text() + "\nstatic int unused_helper(void) { return 0; }\n")
    with pytest.raises(UserError, match="unused_helper"):
        builder.build_fmu(tmp_path / "x.fmu", model=copied)


def test_build_is_skipped_when_nothing_changed_and_redone_when_a_source_changed(tmp_path):
    copied = _copied_plant(tmp_path)
    out = tmp_path / "plant.fmu"
    assert builder.build_fmu(out, model=copied) is True
    assert builder.build_fmu(out, model=copied) is False
    solver = copied.generic / "solver.c"
    solver.write_text(solver.read_text() + "\n/* changed */\n")
    assert builder.build_fmu(out, model=copied) is True
    # the model's own files count as the generic layer's do
    before = builder.build_hash(copied, 2, sanitize=False)
    model = copied.sources / "model.c"
    model.write_text(model.read_text() + "\n/* changed */\n")
    assert builder.build_hash(copied, 2, sanitize=False) != before


def test_a_model_file_named_as_a_generic_one_is_refused(tmp_path):
    copied = _copied_plant(tmp_path)
    (copied.sources / "solver.c").write_text("/* would replace the generic solver */\n")
    with pytest.raises(UserError, match="solver.c would replace the generic layer's file"):
        builder.build_fmu(tmp_path / "x.fmu", model=copied)


def test_cli_builds_lists_and_sanitizes(tmp_path, capsys):
    assert main(["build-fmu", "--out", str(tmp_path / "a.fmu"), "--force"]) == 0
    assert "built" in capsys.readouterr().out
    assert main(["build-fmu", "--list"]) == 0
    listing = capsys.readouterr().out
    for variable in plant_variables():
        assert f"`{variable.name}`" in listing
    sanitized = tmp_path / "sanitize.fmu"
    assert main(["build-fmu", "--sanitize", "--out", str(sanitized)]) == 0
    with zipfile.ZipFile(sanitized) as fmu:
        binary = Path(fmu.extract(BINARY, tmp_path / "s"))
    dynamic = subprocess.run(["readelf", "-d", str(binary)], capture_output=True, text=True,
                             check=True).stdout
    assert "libasan" in dynamic and "libubsan" in dynamic


def test_sources_alone_compile_with_fmpy_and_run(tmp_path):
    """Remove the binary, rebuild it with `fmpy compile` (only the listed sources, no defines,
    all warnings as errors), and check the result steps like the original."""
    stripped = tmp_path / f"{PLANT_IDENTIFIER}.fmu"
    with zipfile.ZipFile(fmu_path()) as original, zipfile.ZipFile(stripped, "w") as copy:
        for item in original.infolist():
            if not item.filename.startswith("binaries/"):
                copy.writestr(item, original.read(item))
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    result = subprocess.run([sys.executable, "-m", "fmpy.cli", "compile", "--all-warnings",
                             "--warning-as-error", str(stripped)], capture_output=True,
                            text=True, env=env)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    with zipfile.ZipFile(stripped) as fmu:
        assert BINARY in fmu.namelist()
        unzip_directory = tmp_path / "unzipped"
        fmu.extractall(unzip_directory)

    def run(unzip):
        plant = Plant(unzip_directory=unzip).start()
        plant.set(U=0.4, F_d=300.0)
        for _ in range(200):
            plant.step(1e-3)
        values = plant.get()
        plant.free()
        return values

    rebuilt, reference = run(str(unzip_directory)), run(None)
    # other compiler flags (CMake's -O3) may change the last bits, nothing more
    assert rebuilt == pytest.approx(reference, rel=1e-9, abs=1e-12)
