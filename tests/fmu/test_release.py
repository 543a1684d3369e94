"""The release FMUs (hydrocyl.fmu.release): the set that is shipped, what a release build must
hold, and the wheel's platform tag read from the binaries."""
from __future__ import annotations

import re
import shutil
import zipfile
from pathlib import Path

import pytest

from hydrocyl.errors import UserError
from hydrocyl.fmu import cross_compile, release
from hydrocyl.fmu.fmi3 import build_fmu3
from hydrocyl.fmu.release import (RELEASE_FMUS, build_release, release_problems,
                                  shipped_fmus, wheel_platform_tag)
from hydrocyl.paths import (CONTROLLER_IDENTIFIER, PLANT_IDENTIFIER, SCENARIO_SIGNALS_IDENTIFIER,
                            built_fmu)
from support import fmu_path

needs_mingw = pytest.mark.skipif(cross_compile.WIN64 not in cross_compile.available_targets(),
                                 reason="mingw-w64 is not installed (ci/setup.sh installs it)")
RELEASE_2, RELEASE_3 = RELEASE_FMUS[:2]   # the plant's


@pytest.fixture(scope="module")
def built() -> dict[int, Path]:
    """FMI version -> the FMU `hydrocyl build-fmu` built (each skipped when up to date)."""
    build_fmu3(built_fmu(3))
    return {2: fmu_path(), 3: built_fmu(3)}


def without(fmu: Path, out: Path, dropped) -> Path:
    """A copy of ``fmu`` without the archive members ``dropped`` says."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(out, "w") as copy:
        for name in source.namelist():
            if not dropped(name):
                copy.writestr(name, source.read(name))
    return out


def test_the_release_is_the_plant_controller_and_scenario_in_both_fmi_versions_for_linux_and_windows():
    assert [(r.model, r.fmi_version, str(r.relative_path)) for r in RELEASE_FMUS] == [
        (model, version, f"{version}.0/{model}.fmu")
        for model in (PLANT_IDENTIFIER, CONTROLLER_IDENTIFIER, SCENARIO_SIGNALS_IDENTIFIER)
        for version in (2, 3)]
    for release in RELEASE_FMUS:
        assert release.platforms == {2: ("linux64", "win64"),
                                     3: ("x86_64-linux", "x86_64-windows")}[release.fmi_version]
    # a checkout ships what build-fmu built
    assert shipped_fmus() == [(r.relative_path, built_fmu(r.fmi_version, r.model))
                              for r in RELEASE_FMUS]


def test_a_checkout_without_its_fmus_built_says_to_build_them(monkeypatch, tmp_path):
    monkeypatch.setattr(release, "built_fmu", lambda version, model: tmp_path / f"{model}.fmu")
    with pytest.raises(UserError, match=rf"no FMU at {tmp_path}/{PLANT_IDENTIFIER}.fmu: build it with "
                                        "'hydrocyl build-fmu'"):
        release.shipped_fmus()


@needs_mingw
def test_the_built_fmus_are_release_builds(built):
    for release in RELEASE_FMUS:
        assert release_problems(built_fmu(release.fmi_version, release.model), release) == []


def test_release_problems_name_what_a_release_build_lacks(built, tmp_path):
    stripped = without(built[2], tmp_path / "stripped.fmu",
                       lambda name: name.startswith(("binaries/win64/", "sources/")))
    assert release_problems(stripped, RELEASE_2) == [
        f"{stripped}: no binaries/win64/{PLANT_IDENTIFIER}.dll", f"{stripped}: no sources/"]
    wrong_version = release_problems(built[2], RELEASE_3)
    assert f"{built[2]}: not an FMI 3.0 FMU" in wrong_version
    assert f"{built[2]}: no binaries/x86_64-linux/{PLANT_IDENTIFIER}.so" in wrong_version
    assert release_problems(tmp_path / "none.fmu", RELEASE_2) == [f"{tmp_path / 'none.fmu'}: missing"]


@needs_mingw
def test_the_wheel_tag_is_the_platforms_every_fmu_has_a_binary_for(built, tmp_path):
    tag = wheel_platform_tag([built[2], built[3]])
    assert re.fullmatch(r"manylinux_2_\d+_x86_64\.win_amd64", tag), tag
    # the library asks for glibc symbol versions up to that of the tag, none newer
    with zipfile.ZipFile(built[2]) as fmu:
        library = fmu.read(f"binaries/linux64/{PLANT_IDENTIFIER}.so")
    newest = max((int(m), int(n)) for m, n in re.findall(rb"GLIBC_(\d+)\.(\d+)", library))
    assert tag.startswith(f"manylinux_{newest[0]}_{newest[1]}_")
    linux_only = without(built[3], tmp_path / "linux.fmu",
                         lambda name: name.startswith("binaries/x86_64-windows/"))
    assert wheel_platform_tag([built[2], linux_only]) == tag.split(".")[0]


def test_build_release_keeps_what_is_up_to_date_and_removes_other_fmus(built, tmp_path):
    for release in RELEASE_FMUS:
        (tmp_path / release.relative_path).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(built_fmu(release.fmi_version, release.model), tmp_path / release.relative_path)
    stale = tmp_path / "2.0" / "Removed.fmu"
    stale.write_bytes(b"")
    before = {p: p.stat().st_mtime_ns for p in tmp_path.glob("*/*.fmu")}
    written = build_release(tmp_path)
    assert written == [tmp_path / r.relative_path for r in RELEASE_FMUS]
    assert not stale.exists()
    assert all(p.stat().st_mtime_ns == before[p] for p in written)   # up to date: not rebuilt
