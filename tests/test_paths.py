"""hydrocyl.paths: where resources come from (the checkout, or the package data of an
installed wheel) and where writes go (build/ of the checkout, else the current directory)."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import hydrocyl
from hydrocyl import paths
from hydrocyl.errors import UserError
from support import fmu_path

ROOT = Path(__file__).resolve().parents[1]


def test_a_checkout_reads_its_tree_and_builds_into_its_build_folder():
    assert paths.CHECKOUT == ROOT and paths.RESOURCE_ROOT == ROOT
    assert paths.FMU_SOURCES == ROOT / "fmu_src"
    assert paths.built_fmu(2) == ROOT / "build" / "HydraulicCylinderLuGre.fmu"
    assert paths.built_fmu(3) == ROOT / "build" / "fmi3" / "HydraulicCylinderLuGre.fmu"
    assert paths.built_fmu(3, sanitize=True) == (ROOT / "build" / "sanitize" / "fmi3"
                                                 / "HydraulicCylinderLuGre.fmu")
    assert paths.default_fmu(2) == paths.DEFAULT_FMU == paths.built_fmu(2)
    assert hydrocyl.fmu_path() == hydrocyl.fmu_path(fmi_version="2.0") == fmu_path()
    assert paths.shown_path(ROOT / "models" / "scenarios" / "fig1.toml") == "models/scenarios/fig1.toml"
    assert paths.shown_path("/elsewhere/fig1.toml") == "/elsewhere/fig1.toml"


def test_an_fmi_version_other_than_2_or_3_is_refused():
    with pytest.raises(UserError, match=r"FMI version 4: the FMUs are FMI 2.0 or 3.0"):
        hydrocyl.fmu_path(fmi_version=4)


def test_an_installed_package_reads_its_package_data_and_writes_where_it_runs(tmp_path):
    # the layout of an installed wheel: the package, its models/ and one prebuilt FMU
    site = tmp_path / "site-packages"
    shutil.copytree(ROOT / "orchestrator", site / "hydrocyl",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "models", site / "hydrocyl" / "models",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (site / "hydrocyl" / "fmus" / "2.0").mkdir(parents=True)
    shutil.copy(fmu_path(), site / "hydrocyl" / "fmus" / "2.0")
    work = tmp_path / "work"
    work.mkdir()
    probe = """
import json
import hydrocyl
from hydrocyl import paths
from hydrocyl.errors import UserError
try:
    hydrocyl.fmu_path(fmi_version=3)
except UserError as error:
    missing = str(error)
from argparse import Namespace
from hydrocyl.cli import build_fmu
try:
    build_fmu._run(Namespace(list=False, write_header=True, model=None, table=None))
except UserError as error:
    refused = str(error)
print(json.dumps({"checkout": paths.CHECKOUT, "fmu": str(hydrocyl.fmu_path()),
                  "build": str(paths.built_fmu(2).resolve()), "missing": missing,
                  "sources": str(paths.FMU_SOURCES), "refused": refused,
                  "shown": paths.shown_path(paths.PACKAGE / "models" / "plant.toml")}))
"""
    run = subprocess.run([sys.executable, "-c", probe], cwd=work, capture_output=True, text=True,
                         env={"PYTHONPATH": str(site), "PATH": ""})
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout)
    assert found["checkout"] is None
    assert found["fmu"] == str(site / "hydrocyl" / "fmus" / "2.0" / "HydraulicCylinderLuGre.fmu")
    assert found["build"] == str(work / "build" / "HydraulicCylinderLuGre.fmu")
    assert found["missing"] == ("this installation ships no FMI 3.0 FMU of "
                                "'HydraulicCylinderLuGre' (it ships: 2.0/HydraulicCylinderLuGre)")
    assert found["shown"] == "models/plant.toml"
    assert found["sources"] == str(site / "hydrocyl" / "fmu_src")
    # the committed header is the checkout's: an installed package is never written to
    assert found["refused"].startswith("--write-header rewrites fmu_src/ of a checkout")


def test_the_wheel_lists_every_sub_package_of_the_source_tree():
    """pyproject.toml names the packages one by one (the layout maps folders to import names):
    a sub-package missing there is missing from the wheel, and only ci/wheel.sh would notice."""
    import tomllib
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    in_tree = {"hydrocyl" + "".join(f".{part}" for part in init.parent.relative_to(ROOT / "orchestrator").parts)
               for init in (ROOT / "orchestrator").rglob("__init__.py")}
    assert in_tree - listed == set()
