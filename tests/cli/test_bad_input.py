"""Bad input through the real command line: each class of mistake is refused before the run
starts, in one or two lines naming the file and key, exit 2, no traceback, nothing written; a
full disk while running ends the run cleanly (exit 1), keeping what was written."""
from __future__ import annotations

import json
import resource
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest


from hydrocyl import cli
from hydrocyl.cosim.scenario import SCENARIO_DIR
from hydrocyl.studies.results import csv_run_info, read_csv
from hydrocyl.studies.run import check_run_files
from support import controller_fmu_path, fmu_path

FIG1 = (SCENARIO_DIR / "fig1.toml").read_text()


def refused(argv: list[str], capsys, *expected: str) -> str:
    """Run the CLI, assert exit 2 and a message of at most two lines holding every ``expected``."""
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("hydrocyl: error: ") and "Traceback" not in err
    assert len(err.strip().splitlines()) <= 2, err
    for text in expected:
        assert text in err, err
    return err


def scenario_file(tmp_path: Path, text: str, name: str = "bad") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def short(text: str, duration: float = 0.05) -> str:
    return text.replace("duration = 3.0", f"duration = {duration}")


# --- scenarios ---------------------------------------------------------------------------------

def test_a_scenario_that_is_not_utf8(tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes(FIG1.replace("Fig. 1", "Fig. 1 \u00e9").encode("latin-1"))
    refused(["run", str(path), "--out", str(tmp_path / "out")], capsys, str(path), "not UTF-8 text")
    assert not (tmp_path / "out").exists()


def test_a_negative_noise_seed(tmp_path, capsys):
    path = scenario_file(tmp_path, FIG1.replace("seed = 1", "seed = -1"))
    refused(["run", str(path), "--out", str(tmp_path)], capsys, f"{path}: noise.seed: -1 is outside its range [0, 9223372036854775807]",
            "unsigned 64-bit seed")


def test_a_negative_control_delay_and_bad_gains(tmp_path, capsys):
    refused(["run", "fig1", "--control-delay", "-1", "--out", str(tmp_path)], capsys,
            "--control-delay -1: must be 0 or more control periods")
    path = scenario_file(tmp_path, FIG1.replace("gamma = 2.5e-4 ", "gamma = 2.5e-4\npid_gains = [25.0, 0.0, 0.03]"))
    refused(["run", str(path), "--mode", "pid", "--out", str(tmp_path)], capsys,
            f"{path}: controller: pid_gains: T_i = 0.0 must be positive")
    assert not list(tmp_path.glob("*.csv"))


def test_an_unknown_master(tmp_path, capsys):
    refused(["run", "fig1", "--set", 'controller.master="seidel"', "--out", str(tmp_path)], capsys,
            "master = 'seidel' must be one of gauss_seidel, jacobi, libcosim, fmpy")
    refused(["export-ssp", "fig1", "--set", 'controller.master="jacobi"', "--out",
             str(tmp_path / "loop.ssp")], capsys,
            "master = 'jacobi': in the SSP the master that runs it decides its semantics")
    assert not list(tmp_path.iterdir())


def test_a_controller_fmu_for_a_baseline_or_missing(tmp_path, capsys):
    refused(["run", "fig1", "--mode", "pid", "--controller-fmu", str(controller_fmu_path()),
             "--out", str(tmp_path)], capsys,
            "mode 'pid': the controller FMU has the adaptive modes none, fixed, varying only")
    missing = tmp_path / "nosuch.fmu"
    refused(["run", "fig1", "--controller-fmu", str(missing), "--out", str(tmp_path)], capsys,
            f"no FMU at {missing} (build it with 'hydrocyl build-fmu --model fmu_src/AdaptiveController")
    assert not list(tmp_path.iterdir())


def test_running_the_ssp_in_omsimulator_without_its_binary(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("OMSIMULATOR", str(tmp_path / "OMSimulator"))
    refused(["export-ssp", "fig1", "--out", str(tmp_path / "loop.ssp"), "--run", "omsimulator"],
            capsys, "--run omsimulator: no OMSimulator binary", "set OMSIMULATOR to its path")
    assert not list(tmp_path.iterdir())


def test_a_rough_model_of_zero_mass(tmp_path, capsys):
    path = scenario_file(tmp_path, FIG1.replace("m = 60.0", "m = 0.0"))
    refused(["run", str(path), "--out", str(tmp_path)], capsys,
            f"{path}: rough_model.m: 0.0 is outside its range [0.01, 1e+06] kg")


def test_a_disturbance_the_pump_pressure_cannot_hold(tmp_path, capsys):
    path = scenario_file(tmp_path, FIG1 + "\n[plant]\np_0 = 2.0e5\n")
    # 2 bar on 19.6 cm2 holds at most 294 N; Fig. 1's disturbance is 500 N
    refused(["run", str(path), "--out", str(tmp_path)], capsys, f"{path}: disturbance",
            "F_d reaches 500 N, more than the 294 N the pump pressure can hold", "plant.p_0 = 2 bar")
    assert not list(tmp_path.glob("*.csv"))


def test_a_duration_the_disk_cannot_hold_is_refused_at_once(tmp_path, capsys):
    # 1e6 s (the longest duration) at 10 us: 1e11 steps, 50 TB of CSV
    text = FIG1.replace("duration = 3.0", "duration = 1e6").replace("memory = 0.02", "memory = 0.01")
    path = scenario_file(tmp_path, text.replace("[controller]", "[controller]\ndelta = 1e-5"), "forever")
    refused(["run", str(path), "--out", str(tmp_path)], capsys, "the run's 100000000000 steps need up to",
            "GB free")
    assert not list(tmp_path.glob("forever_*"))


# --- the FMU -----------------------------------------------------------------------------------

def rewritten_fmu(tmp_path: Path, name: str, change) -> Path:
    """A copy of the plant FMU with ``change(member name, bytes) -> bytes or None`` applied (None
    drops the member)."""
    target = tmp_path / f"{name}.fmu"
    with zipfile.ZipFile(fmu_path()) as source, zipfile.ZipFile(target, "w") as copy:
        for item in source.infolist():
            data = change(item.filename, source.read(item))
            if data is not None:
                copy.writestr(item, data)
    return target


def test_an_fmu_whose_guid_does_not_match_its_binary(tmp_path, capsys):
    def other_guid(name, data):
        return data.replace(b'guid="{', b'guid="{0') if name == "modelDescription.xml" else data
    fmu = rewritten_fmu(tmp_path, "foreign", other_guid)
    refused(["run", "fig1", "--fmu", str(fmu), "--out", str(tmp_path / "out")], capsys,
            f"{fmu}: the FMU could not be instantiated", "GUID")
    assert not list((tmp_path / "out").glob("*"))


def test_an_fmu_without_a_binary_for_this_platform(tmp_path, capsys):
    fmu = rewritten_fmu(tmp_path, "windows_only", lambda name, data: None if name.startswith("binaries/") else data)
    refused(["run", "fig1", "--fmu", str(fmu), "--out", str(tmp_path / "out")], capsys,
            f"{fmu}: its binary cannot be loaded on this platform")


def test_a_file_that_is_no_fmu_and_a_missing_one(tmp_path, capsys):
    broken = tmp_path / "broken.fmu"
    broken.write_text("not a zip file")
    refused(["run", "fig1", "--fmu", str(broken), "--out", str(tmp_path)], capsys, f"{broken} is not a readable FMU")
    refused(["run", "fig1", "--fmu", str(tmp_path / "none.fmu"), "--out", str(tmp_path)], capsys, "no FMU at")


# --- paths -------------------------------------------------------------------------------------

def test_an_output_name_that_is_a_folder(tmp_path, capsys):
    (tmp_path / "fig1_varying.csv").mkdir()
    refused(["run", "fig1", "--out", str(tmp_path)], capsys,
            f"{tmp_path / 'fig1_varying.csv'}: is a folder")
    assert not (tmp_path / "fig1_varying.json").exists()


def test_an_output_folder_that_is_a_file(tmp_path, capsys):
    (tmp_path / "taken").write_text("")
    refused(["run", "fig1", "--out", str(tmp_path / "taken")], capsys, "is a file, not a folder")


# --- resources while running: a full disk ------------------------------------------------------

def _limit_file_size(limit: int):
    def apply() -> None:
        # A file larger than the limit fails its write with EFBIG, as a full disk fails with
        # ENOSPC; the signal the kernel sends too is ignored, as its default would kill.
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_a_full_disk_ends_the_run_cleanly_keeping_what_was_written(tmp_path):
    path = scenario_file(tmp_path, FIG1.replace("duration = 3.0", "duration = 20.0"), "long")
    limit = 2_000_000  # bytes: a few thousand rows of CSV, far less than the run's 20000
    run = subprocess.run([sys.executable, "-m", "hydrocyl", "run", str(path), "--out", str(tmp_path),
                          "--fmu", str(fmu_path())], capture_output=True, text=True, timeout=300,
                         preexec_fn=_limit_file_size(limit), cwd=tmp_path)
    assert run.returncode == 1, run.stderr
    assert "Traceback" not in run.stderr
    assert "hydrocyl: run failed: writing the results failed (File too large); the" in run.stderr
    info = json.loads((tmp_path / "long_varying.json").read_text())
    assert info["status"] == "failed" and 0 < info["series_rows"] < info["steps_planned"]
    assert info["steps_done"] == info["series_rows"]
    # the time series stays in its part file, named by the JSON
    assert info["series"].startswith("long_varying.") and info["series"].endswith(".part.csv")
    assert not (tmp_path / "long_varying.csv").exists()
    kept = read_csv(tmp_path / info["series"])
    # every block the JSON counts is in the CSV, complete (a part of the failed block may follow)
    assert len(kept["time"]) >= info["series_rows"]
    assert "no end, cut short" in check_run_files(tmp_path / "long_varying.json")


# --- a run's files belong together -------------------------------------------------------------

def test_a_runs_csv_and_json_carry_the_same_id_and_a_second_run_a_new_one(tmp_path, capsys):
    path = scenario_file(tmp_path, short(FIG1), "brief")
    assert cli.main(["run", str(path), "--out", str(tmp_path)]) == 0
    info = json.loads((tmp_path / "brief_varying.json").read_text())
    csv = csv_run_info(tmp_path / "brief_varying.csv")
    assert csv == {"run_id": info["run_id"], "status": "completed", "rows": info["series_rows"]}
    assert check_run_files(tmp_path / "brief_varying.json") == ""
    first_csv = (tmp_path / "brief_varying.csv").read_bytes()
    assert cli.main(["run", str(path), "--out", str(tmp_path)]) == 0
    second = json.loads((tmp_path / "brief_varying.json").read_text())
    assert second["run_id"] != info["run_id"]
    # the previous run's CSV beside the new JSON is told apart
    (tmp_path / "brief_varying.csv").write_bytes(first_csv)
    assert "not the same run" in check_run_files(tmp_path / "brief_varying.json")


def test_a_killed_run_is_recognisable(tmp_path):
    path = scenario_file(tmp_path, FIG1.replace("duration = 3.0", "duration = 600.0"), "long")
    run = subprocess.Popen([sys.executable, "-m", "hydrocyl", "run", str(path), "--out", str(tmp_path),
                            "--fmu", str(fmu_path())], stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, cwd=tmp_path)
    deadline = time.monotonic() + 300  # (a guard against a hung run, not a measurement)
    try:
        # killed once it has written two blocks of rows to the part file its JSON names
        while run.poll() is None and time.monotonic() < deadline:
            parts = list(tmp_path.glob("long_varying.*.part.csv"))
            if parts and len(parts[0].read_bytes().splitlines()) > 2 * 4096 + 2:
                break
            time.sleep(0.1)
        run.send_signal(signal.SIGKILL)
    finally:
        run.wait(timeout=60)
    info = json.loads((tmp_path / "long_varying.json").read_text())
    assert info["status"] == "running"
    csv_path = tmp_path / info["series"]
    assert csv_path == parts[0] and not (tmp_path / "long_varying.csv").exists()
    assert csv_run_info(csv_path) == {"run_id": info["run_id"], "status": None, "rows": None}
    assert "did not end (killed?)" in check_run_files(tmp_path / "long_varying.json")
    assert len(read_csv(csv_path)["time"]) >= 2 * 4096


# --- sweeps ------------------------------------------------------------------------------------

def sweep_file(tmp_path: Path, parameters: str) -> Path:
    path = tmp_path / "study.toml"
    path.write_text(f'scenario = "fig1"\nmodes = ["fixed"]\nmetrics = ["position_error_rms_m"]\n'
                    f'[overrides]\nduration = 0.05\n[parameters]\n{parameters}\n')
    return path


def test_a_grid_too_large_to_run_is_refused_at_once_with_its_size(tmp_path, capsys):
    spec = sweep_file(tmp_path, '"controller.gamma" = { logspace = [1e-6, 1e-2, 1e7] }')
    refused(["sweep", str(spec), "--out", str(tmp_path / "out")], capsys,
            f"{spec}: parameters.controller.gamma.logspace: 1e+07 values: more than the 100000 runs")
    spec = sweep_file(tmp_path, '"controller.gamma" = { logspace = [1e-6, 1e-2, 1000] }\n'
                      '"plant.m" = { linspace = [40, 60, 1000] }')
    refused(["sweep", str(spec), "--out", str(tmp_path / "out")], capsys,
            "parameters: 1e+06 runs (1000 x 1000 x 1 x 1: grid values, samples, modes, noise settings)")


def test_a_second_sweep_into_the_same_folder_is_refused(tmp_path, capsys):
    import fcntl
    spec = sweep_file(tmp_path, '"controller.gamma" = { values = [1e-4, 1e-3] }')
    out = tmp_path / "out"
    out.mkdir()
    with open(out / "runs.lock", "a+") as held:  # as a sweep running in another process holds it
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        held.write("pid 12345 on elsewhere\n")
        held.flush()
        refused(["sweep", str(spec), "--workers", "1", "--out", str(out)], capsys,
                f"{out}: another sweep is writing to this folder (pid 12345 on elsewhere)")
    assert not (out / "runs.jsonl").exists()


def test_bad_rows_of_a_table_are_reported_and_run_again(tmp_path, capsys):
    spec = sweep_file(tmp_path, '"controller.gamma" = { values = [1e-4, 1e-3] }')
    out = tmp_path / "out"
    argv = ["sweep", str(spec), "--workers", "1", "--out", str(out), "--no-plot"]
    assert cli.main(argv) == 0
    capsys.readouterr()
    lines = (out / "runs.jsonl").read_text().splitlines()
    damaged = json.loads(lines[0])
    del damaged["metrics"]
    untrusted = json.loads(lines[1])
    untrusted["metrics"]["position_error_rms_m"] = float("nan")  # as an older table could hold it
    (out / "runs.jsonl").write_text(json.dumps(damaged) + "\n" + json.dumps(untrusted) + "\n[1, 2]\n")
    assert cli.main(argv) == 0
    captured = capsys.readouterr()
    assert "0 already in the table, 2 ran now (0 failed)" in captured.out
    assert f"{out / 'runs.jsonl'}:1: missing 'metrics'" in captured.err
    assert (f"{out / 'runs.jsonl'}:2: metric 'position_error_rms_m' is nan in a completed run"
            in captured.err)
    assert f"{out / 'runs.jsonl'}:3: not a JSON object but list" in captured.err
    # the rows written are strict JSON
    for line in (out / "runs.jsonl").read_text().splitlines()[3:]:
        json.loads(line, parse_constant=lambda name: pytest.fail(f"{name} in the table"))


def test_a_sweep_into_a_file(tmp_path, capsys):
    spec = sweep_file(tmp_path, '"controller.gamma" = { values = [1e-4] }')
    (tmp_path / "taken").write_text("")
    refused(["sweep", str(spec), "--out", str(tmp_path / "taken")], capsys, "--out", "is a file, not a folder")
