"""Sweeps (orchestrator/studies/sweep/): spec parsing and errors, run expansion and seeding, identical
results serially, on a local pool and on a Dask LocalCluster, resume after an interrupt, failing
runs recorded without stopping the sweep."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hydrocyl import cli
from hydrocyl.cli.bench_sweep import bench_sweep
from hydrocyl.paths import DEFAULT_FMU
from hydrocyl.studies.sweep import (TABLE_NAME, DaskExecutor, LocalPoolExecutor, ResultTable,
                                SerialExecutor, SweepError, expand_runs, load_sweep,
                                run_sweep)

needs_fmu = pytest.mark.skipif(not DEFAULT_FMU.exists(), reason="the plant FMU is not built")


def write_spec(folder: Path, text: str, name: str = "study") -> Path:
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def canonical(rows: dict) -> str:
    """Rows compared as JSON text, so that NaN equals NaN and floats must match bit for bit."""
    return json.dumps(sorted(rows.values(), key=lambda row: row["run_id"]), sort_keys=True)


def table_lines(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / TABLE_NAME).read_text().splitlines()]


# --- the sweep file ----------------------------------------------------------------------------

def test_shipped_smoke_sweep_expands_to_its_runs():
    spec = load_sweep("smoke")
    runs = expand_runs(spec)
    # 3 gamma values x 1 mass draw x 2 modes x 2 noise settings, plus "none" per noise setting
    assert len(runs) == 14
    assert len({run.run_id for run in runs}) == 14
    assert sum(run.reference for run in runs) == 2
    assert {run.parameters["controller.gamma"] for run in runs if not run.reference} == {1e-5, 2.5e-4, 0.1}
    masses = {run.parameters["plant.m"] for run in runs if not run.reference}
    assert len(masses) == 1 and 45.0 <= masses.pop() < 55.0


def test_the_same_spec_gives_the_same_runs_and_the_seed_decides_the_draws(tmp_path):
    text = """
scenario = "fig1"
modes = ["fixed"]
[parameters]
"plant.m" = { uniform = [40.0, 60.0] }
"noise.seed" = { integers = [0, 1000] }
[random]
samples = 5
seed = {seed}
"""
    first = expand_runs(load_sweep(write_spec(tmp_path, text.replace("{seed}", "1"), "a")))
    again = expand_runs(load_sweep(write_spec(tmp_path, text.replace("{seed}", "1"), "b")))
    other = expand_runs(load_sweep(write_spec(tmp_path, text.replace("{seed}", "2"), "c")))
    assert first == again
    assert [r.parameters for r in first] != [r.parameters for r in other]
    assert all(isinstance(r.parameters["noise.seed"], int) for r in first)
    assert len({r.parameters["plant.m"] for r in first}) == 5

    # Another random parameter or more samples leave the existing draws as they were.
    grown = expand_runs(load_sweep(write_spec(tmp_path, text.replace("{seed}", "1").replace(
        "samples = 5", "samples = 8").replace(
        '"noise.seed"', '"plant.F_C" = { normal = [120.0, 10.0] }\n"noise.seed"'), "d")))
    assert [r.parameters["plant.m"] for r in grown[:5]] == [r.parameters["plant.m"] for r in first]
    assert [r.parameters["noise.seed"] for r in grown[:5]] == [r.parameters["noise.seed"] for r in first]


def test_grid_kinds_and_stable_run_ids(tmp_path):
    spec = load_sweep(write_spec(tmp_path, """
scenario = "fig1"
modes = ["varying", "fixed"]
noisy = [false, true]
[parameters]
"controller.gamma" = { logspace = [1e-6, 1.0, 7], values = [2.5e-4] }
"controller.A" = { range = [1, 2, 0.25] }
"rough_model.m" = { linspace = [30, 50, 3], values = [40] }
"""))
    gamma = spec.grid["controller.gamma"]
    assert len(gamma) == 8 and gamma[0] == 1e-6 and gamma[-1] == 1.0 and 2.5e-4 in gamma
    assert all(b / a == pytest.approx(10.0) for a, b in zip(gamma, gamma[1:]) if 2.5e-4 not in (a, b))
    assert spec.grid["controller.A"] == (1.0, 1.25, 1.5, 1.75, 2.0)
    assert spec.grid["rough_model.m"] == (30.0, 40.0, 50.0)  # the union holds 40 once
    assert len(expand_runs(spec)) == 8 * 5 * 3 * 2 * 2

    # 1 and 1.0 name the same run; the order of keys does not matter
    reordered = load_sweep(write_spec(tmp_path, """
scenario = "fig1"
modes = ["varying", "fixed"]
noisy = [false, true]
[parameters]
"rough_model.m" = { values = [30.0, 40.0, 50.0] }
"controller.A" = { values = [1.0, 1.25, 1.5, 1.75, 2] }
"controller.gamma" = { logspace = [1e-6, 1.0, 7], values = [2.5e-4] }
""", "reordered"))
    assert {r.run_id for r in expand_runs(spec)} == {r.run_id for r in expand_runs(reordered)}


@pytest.mark.parametrize("text, key", [
    ('scenario = "fig1"\nmodes = ["fixed"]\ncolour = 1', "colour"),
    ('scenario = "fig1"\nmodes = ["fast"]', "modes"),
    ('modes = ["fixed"]', "scenario"),
    ('scenario = "no_such_scenario"\nmodes = ["fixed"]', "scenario"),
    ('scenario = "fig1"\nmodes = ["fixed"]\nmetrics = ["speed"]', "metrics"),
    ('scenario = "fig1"\nmodes = ["fixed"]\n[parameters]\n"controller.gamma" = { logspace = [-6, 0, 7] }',
     "parameters.controller.gamma.logspace"),
    ('scenario = "fig1"\nmodes = ["fixed"]\n[parameters]\n"controller.gamma" = { grid = [1] }',
     "parameters.controller.gamma.grid"),
    ('scenario = "fig1"\nmodes = ["fixed"]\n[parameters]\n"plant.m" = { uniform = [40, 60] }', "random.samples"),
    ('scenario = "fig1"\nmodes = ["fixed"]\n[overrides]\nduration = 1.0\n[parameters]\nduration = { values = [1.0] }',
     "parameters.duration"),
    ('scenario = "fig1"\nmodes = ["fixed"]\n[parameters]\n"controller.gama" = { values = [1e-3] }',
     "controller.gama"),
    ('scenario = "fig1"\nmodes = ["fixed"]\n[parameters]\n"controller.gamma" = { values = [1e-3, -1.0] }',
     "controller.gamma = -1.0"),
    ('scenario = "fig1"\nmodes = ["fixed"]\n[plot]\nagainst = ["controller.A"]', "plot.against"),
    ('scenario = "fig1"\nmodes = ["fixed"]\n[fail_above]\nspeed = 1.0', "fail_above.speed"),
])
def test_spec_errors_name_the_file_and_the_key(tmp_path, text, key):
    path = write_spec(tmp_path, text)
    with pytest.raises(SweepError) as error:
        load_sweep(path)
    assert str(path) in str(error.value)
    assert key in str(error.value)


def test_cli_reports_a_bad_sweep_without_traceback(tmp_path, capsys):
    path = write_spec(tmp_path, 'scenario = "fig1"\nmodes = ["fast"]')
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert f"{path}: modes: unknown 'fast'" in capsys.readouterr().err


# --- running sweeps ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def smoke_serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke_serial")
    return run_sweep(load_sweep("smoke"), out, SerialExecutor()), out


@needs_fmu
def test_smoke_sweep_serially_completes_and_its_runs_differ(smoke_serial):
    report, out = smoke_serial
    assert report.ran == 14 and report.missing == 0 and not report.lost and not report.interrupted
    assert all(row["status"] == "completed" for row in report.rows.values())
    assert len(table_lines(out)) == 14
    by_key = {(row["mode"], row["noisy"], row["parameters"].get("controller.gamma")): row["metrics"]
              for row in report.rows.values()}
    # The sweep's parameters reach the runs: noise and the mode change the tracking error, gamma
    # changes the varying order's beta only where the noise makes the observed jerk hectic.
    assert by_key[("varying", True, 0.1)]["position_error_rms_m"] != by_key[("varying", False, 0.1)]["position_error_rms_m"]
    assert by_key[("none", False, None)]["position_error_rms_m"] > 10 * by_key[("fixed", False, 0.1)]["position_error_rms_m"]
    assert by_key[("varying", True, 0.1)]["beta.mean"] < by_key[("varying", True, 1e-5)]["beta.mean"] < 1.0
    assert by_key[("fixed", True, 0.1)]["beta.mean"] == 1.0


@needs_fmu
def test_results_identical_serial_local_pool_and_dask_cluster(smoke_serial, tmp_path):
    from distributed import LocalCluster
    serial, _ = smoke_serial
    spec = load_sweep("smoke")
    pool = run_sweep(spec, tmp_path / "pool", LocalPoolExecutor(2))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        executor = DaskExecutor(cluster.scheduler_address)
        try:
            assert executor.workers == 2
            dask = run_sweep(spec, tmp_path / "dask", executor)
        finally:
            executor.close()
    assert pool.ran == dask.ran == 14 and not pool.lost and not dask.lost
    assert canonical(pool.rows) == canonical(serial.rows)
    assert canonical(dask.rows) == canonical(serial.rows)


class InterruptAfter(SerialExecutor):
    """Ctrl-C arriving in the parent after a number of finished runs."""

    def __init__(self, runs: int):
        self.runs = runs

    def run(self, jobs):
        for done, item in enumerate(super().run(jobs)):
            if done == self.runs:
                raise KeyboardInterrupt
            yield item


class Counting(SerialExecutor):
    def __init__(self):
        self.asked = 0

    def run(self, jobs):
        self.asked += len(jobs)
        yield from super().run(jobs)


@needs_fmu
def test_interrupted_sweep_keeps_finished_runs_and_resumes_only_the_missing(smoke_serial, tmp_path):
    serial, _ = smoke_serial
    spec = load_sweep("smoke")
    interrupted = run_sweep(spec, tmp_path, InterruptAfter(5))
    assert interrupted.interrupted and interrupted.ran == 5 and interrupted.missing == 9
    assert len(table_lines(tmp_path)) == 5

    counting = Counting()
    resumed = run_sweep(spec, tmp_path, counting)
    assert counting.asked == 9 and resumed.already_done == 5 and resumed.ran == 9
    assert canonical(resumed.rows) == canonical(serial.rows)

    counting = Counting()
    again = run_sweep(spec, tmp_path, counting)
    assert counting.asked == 0 and again.already_done == 14
    assert len(table_lines(tmp_path)) == 14


@needs_fmu
def test_ctrl_c_on_the_local_pool_keeps_finished_runs(tmp_path):
    # runs of 12 s, four times fig1's, so that the sweep is still running when this test, polling
    # the table, sends the SIGINT (with fig1's 3 s, a busy machine once let all 40 finish first)
    spec = write_spec(tmp_path, """
scenario = "fig1"
modes = ["fixed", "varying"]
noisy = true
metrics = ["position_error_rms_m"]
[overrides]
duration = 12.0
[parameters]
"noise.seed" = { range = [1, 20, 1] }
""")
    out = tmp_path / "out"
    command = [sys.executable, "-m", "hydrocyl", "sweep", str(spec), "--workers", "2",
               "--out", str(out), "--no-plot"]
    # its own session, so that the SIGINT goes to the whole group, as Ctrl-C in a terminal does
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    table = out / TABLE_NAME
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and process.poll() is None:
        if table.exists() and len(table.read_text().splitlines()) >= 3:
            break
        time.sleep(0.005)
    os.killpg(process.pid, signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stdout + stderr
    kept = table_lines(out)
    assert 3 <= len(kept) < 40
    assert all(row["status"] == "completed" for row in kept)

    counting = Counting()
    resumed = run_sweep(load_sweep(spec), out, counting)
    assert counting.asked == 40 - len(kept) and resumed.missing == 0


@needs_fmu
def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    spec = load_sweep(write_spec(tmp_path, """
scenario = "fig1"
modes = ["fixed"]
metrics = ["position_error_rms_m", "position_error_max_m"]
[overrides]
duration = 0.2
[parameters]
# A 5 cm stroke cannot hold Fig. 1's trajectory from 0.10 m: the run is refused, the sweep goes on.
"plant.H" = { values = [0.05, 0.4, 0.5] }
"""))
    report = run_sweep(spec, tmp_path / "out", LocalPoolExecutor(2))
    rows = {row["parameters"]["plant.H"]: row for row in report.rows.values()}
    assert report.ran == 3 and report.failed_now == 1
    assert rows[0.05]["status"] == "failed" and "outside the cylinder's stroke" in rows[0.05]["message"]
    assert rows[0.4]["status"] == rows[0.5]["status"] == "completed"
    assert len(table_lines(tmp_path / "out")) == 3

    counting = Counting()
    assert run_sweep(spec, tmp_path / "out", counting).already_done == 3 and counting.asked == 0
    counting = Counting()
    retried = run_sweep(spec, tmp_path / "out", counting, retry_failed=True)
    assert counting.asked == 1 and retried.rows[rows[0.05]["run_id"]]["status"] == "failed"


@needs_fmu
def test_a_metric_over_the_sweeps_limit_fails_the_run_as_diverged(tmp_path):
    spec = load_sweep(write_spec(tmp_path, """
scenario = "fig1"
modes = ["none", "fixed"]
metrics = ["position_error_rms_m"]
[overrides]
duration = 0.5
[fail_above]
position_error_max_m = 1e-4   # m: the non-adaptive mode's error exceeds it, the adaptive one's does not
"""))
    report = run_sweep(spec, tmp_path, SerialExecutor())
    status = {row["mode"]: row for row in report.rows.values()}
    assert status["none"]["status"] == "failed" and "diverged: position_error_max_m" in status["none"]["message"]
    assert status["fixed"]["status"] == "completed"


def table_row(run_id: str, status: str = "completed", **changes) -> dict:
    """A row as execute_run writes it."""
    return {"run_id": run_id, "sweep": "study", "scenario": "fig1", "mode": "fixed", "noisy": False,
            "reference": False, "sample": None, "parameters": {}, "status": status, "message": "",
            "metrics": {"position_error_rms_m": 1e-4}} | changes


def test_a_line_cut_short_is_skipped_and_the_next_row_starts_afresh(tmp_path):
    table = ResultTable(tmp_path / TABLE_NAME)
    (tmp_path / TABLE_NAME).write_text(json.dumps(table_row("a")) + '\n{"run_id": "b", "sta')
    assert set(table.load()) == {"a"}
    assert table.problems == [f"{tmp_path / TABLE_NAME}:2: not a JSON line (cut short?)"]
    with table.appending() as append:
        append(table_row("c", "failed"))
    assert set(table.load()) == {"a", "c"}


@needs_fmu
def test_cli_sweep_writes_table_csv_and_plot_and_a_rerun_runs_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["sweep", "smoke", "--workers", "1", "--out", str(out)]
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    assert "0 already in the table, 14 ran now (0 failed)" in printed
    csv_lines = (out / "runs.csv").read_text().splitlines()
    assert len(csv_lines) == 15 and csv_lines[0].startswith("run_id,mode,noisy,reference,sample,controller.gamma,plant.m,status")
    plot = out / "position_error_rms_m+beta.mean_vs_controller.gamma.png"
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert cli.main(argv + ["--plot", "valve_total_variation", "--against", "plant.m"]) == 0
    assert "14 already in the table, 0 ran now" in capsys.readouterr().out
    assert (out / "valve_total_variation_vs_plant.m.png").exists()
    assert cli.main(argv + ["--plot", "speed"]) == 2
    assert "--plot 'speed': not collected" in capsys.readouterr().err


@needs_fmu
def test_bench_sweep_reports_the_ratio_and_identical_results():
    report = bench_sweep("smoke", workers=2, repeats=1)
    assert report["identical_results"] is True
    assert report["workers"] == 2 and report["runs"] == 14
    assert report["efficiency"] == pytest.approx(report["serial_s"] / (report["parallel_s"] * 2))


@needs_fmu
def test_findings_give_the_median_per_grid_value_and_mode(tmp_path):
    from statistics import median

    from hydrocyl.studies.sweep import findings
    spec = load_sweep(write_spec(tmp_path, """
scenario = "fig1"
modes = ["fixed", "varying"]
noisy = true
metrics = ["position_error_rms_m"]
[overrides]
duration = 0.2
[parameters]
"noise.acceleration_std" = { values = [0.001, 0.05] }
"noise.seed" = { integers = [0, 1000] }
[random]
samples = 3
seed = 7
"""))
    report = run_sweep(spec, tmp_path / "out", SerialExecutor())
    lines = findings(spec, report, "position_error_rms_m")
    header = [i for i, line in enumerate(lines) if line.startswith("median position_error_rms_m by noise.acceleration_std")]
    assert len(header) == 1
    table = lines[header[0] + 1: header[0] + 3]
    for line, level in zip(table, (0.001, 0.05)):
        values = [row["metrics"]["position_error_rms_m"] for row in report.rows.values()
                  if row["parameters"]["noise.acceleration_std"] == level and row["mode"] == "fixed"]
        assert len(values) == 3
        assert line.split(":")[0].strip() == f"{level:.4g} (3 runs each)"
        assert float(line.split(":")[1].split("|")[0]) == pytest.approx(median(values), rel=1e-3)
