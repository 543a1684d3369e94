"""`hydrocyl export-fmu`: the shipped FMUs (the plant, the controller, the scenario's signals)
copied out, one folder per FMI version."""
from __future__ import annotations

from hydrocyl.cli import main
from hydrocyl.fmu.model import CONTROLLER_MODEL, PLANT_MODEL, SCENARIO_SIGNALS_MODEL
from hydrocyl.fmu.release import RELEASE_FMUS
from hydrocyl.paths import built_fmu


def test_export_copies_each_fmu_into_its_fmi_version_folder(tmp_path, capsys):
    for release in RELEASE_FMUS:
        release.build(built_fmu(release.fmi_version, release.model))  # skipped when up to date
    assert main(["export-fmu", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    expected = []
    for model in (PLANT_MODEL, CONTROLLER_MODEL, SCENARIO_SIGNALS_MODEL):
        for version in (2, 3):
            exported = tmp_path / f"{version}.0" / f"{model.identifier}.fmu"
            assert exported.read_bytes() == built_fmu(version, model.identifier).read_bytes()
            assert f"wrote {exported}\n" in printed
            expected.append(f"{version}.0/{model.identifier}.fmu")
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")
                  if p.is_file()) == sorted(expected)
