"""The identification end to end through the command line: synthetic recordings of the plant FMU
with known parameters and seeded sensor noise (hydrocyl experiment, short programmes), fitted by
hydrocyl identify; the truth within the 95 % intervals, the intervals narrow, the output's
schema, the scenario of the identified plant; Karnopp data fitted with LuGre flagged; the noise
estimate."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hydrocyl import cli
from hydrocyl.cosim.scenario import load_scenario
from hydrocyl.models.parameters import default_parameters
from hydrocyl.studies.identification.data import noise_level, quantisation_step
from hydrocyl.studies.identification.design import EXAMPLE_CYLINDER, PASS_SPEEDS, STATIC_PASS_SPEEDS
from support import fmu_path

SEVEN = ("m", "E_oil", "K_v", "F_C", "F_S", "F_v", "v_s")
DURATION = "2"  # s per programme: a reduced case of the documented 8 s


def experiment(tmp_path, *settings: str, duration: str = DURATION, extra: tuple[str, ...] = ()):
    out = tmp_path / "data"
    argv = ["experiment", "--out", str(out), "--duration", duration, "--fmu", str(fmu_path()), *extra]
    for setting in settings:
        argv += ["--set", setting]
    assert cli.main(argv) == 0
    return sorted(out.glob("*.csv"))


def identify(tmp_path, recordings, names, *extra: str) -> dict:
    out = tmp_path / "fit"
    argv = ["identify", *map(str, recordings), "--parameters", ",".join(names), "--out", str(out),
            "--fmu", str(fmu_path()), *extra]
    assert cli.main(argv) == 0
    return json.loads((out / "identified.json").read_text())


def test_lugre_seven_parameters_from_position_and_pressures(tmp_path):
    recordings = experiment(tmp_path)
    info = identify(tmp_path, recordings, SEVEN, "--workers", "2")
    assert info["converged"]
    for name in SEVEN:
        entry = info["parameters"][name]
        low, high = entry["ci95"]
        truth = EXAMPLE_CYLINDER[name]
        assert low <= truth <= high, (name, entry)
        assert entry["start"] == default_parameters()[name] != truth
        # an interval that says something: within 5 % of the value (F_S, the widest, is at 3 %)
        assert high - low < 0.1 * entry["value"], (name, entry)
    assert not info["structure"]["flagged"]
    for signals in info["residuals"].values():
        assert set(signals) == {"y", "p_A", "p_B"}
        for entry in signals.values():
            assert 0.7 < entry["rms_over_noise"] < 1.15 and entry["rms"] > 0
    # the mass and the oil stiffness act through E_oil/m: the pair is reported as such
    assert any(set(p["parameters"]) == {"m", "E_oil"} and abs(p["correlation"]) > 0.95
               for p in info["poorly_identifiable"])
    _check_schema(info, SEVEN, recordings)
    # the scenario written beside it runs the identified plant, with its rough model
    scenario = load_scenario(tmp_path / "fit" / "identified.toml")
    for name in SEVEN:
        assert scenario.plant_parameters()[name] == info["parameters"][name]["value"]
    for name in ("m", "E_oil", "K_v"):
        assert scenario.rough_model_parameters()[name] == info["parameters"][name]["value"]
    assert sorted(p.name for p in (tmp_path / "fit").glob("*.png")) == ["dynamic_fit.png", "passes_fit.png"]


@pytest.mark.parametrize("seed, starts, refits", [(1, 1, 0), (3, 2, 4)])
def test_the_static_model_from_passes_faster_than_its_falling_band(tmp_path, capsys, seed, starts, refits):
    # the static Monte Carlo's case (2 s programmes, STATIC_PASS_SPEEDS) through the command
    # line: the fit converges, its intervals are marked unchecked (fewer starts than the Monte
    # Carlo's), and it ends within 1 % of the truth or is flagged. Seed 1 from plant.toml's start
    # ends 0.02 % off. Seed 3 from there ends in a pit 0.13 % off, its position's residual 1.29
    # times its noise, unflagged (the cost is rough): its second start ends at the noise level
    # near the truth, at a lower cost, and is kept; its bootstrap's intervals cover the truth.
    speeds = ",".join(f"{v:g}" for v in STATIC_PASS_SPEEDS)
    recordings = experiment(tmp_path, "friction_model=1", extra=("--seed", str(seed), "--pass-speeds", speeds))
    info = identify(tmp_path, recordings, SEVEN, "--set", "friction_model=1", "--workers", "2", "--no-plot",
                    "--starts", str(starts), "--bootstrap", str(refits))
    assert info["converged"] and not info["intervals_checked"]
    printed = capsys.readouterr().out
    method = "bootstrap" if refits else "jacobian"
    assert f"the intervals ({method}) are not checked for the Stribeck friction model" in printed
    errors = {name: abs(info["parameters"][name]["value"] / EXAMPLE_CYLINDER[name] - 1) for name in SEVEN}
    assert info["structure"]["flagged"] or max(errors.values()) < 0.01, errors
    assert ("  start 2: cost " in printed) == (starts > 1) and ("(kept)" in printed) == (starts > 1)
    if starts > 1:
        first, second = info["starts"]
        assert first["worst_rms_over_noise"] > 1.2 and second["worst_rms_over_noise"] < 1.1
        assert second["cost"] < first["cost"]
        assert {name: info["parameters"][name]["start"] for name in SEVEN} == second["start"]
        assert info["fmu_runs"] == first["fmu_runs"] + second["fmu_runs"]
        assert max(errors.values()) < 1e-3, errors
        assert "with fewer than 4 starts (--starts)" in printed
    if refits:
        assert info["intervals"]["method"] == "bootstrap"
        for name in SEVEN:
            low, high = info["parameters"][name]["ci95"]
            assert low <= EXAMPLE_CYLINDER[name] <= high, (name, info["parameters"][name])


def _check_schema(info: dict, names, recordings) -> None:
    units = {"m": "kg", "E_oil": "Pa", "K_v": "m3/(s.Pa0.5)", "F_C": "N", "F_S": "N", "F_v": "N.s/m",
             "v_s": "m/s"}
    assert list(info["parameters"]) == list(names)
    for name, entry in info["parameters"].items():
        assert set(entry) == {"value", "ci95", "unit", "start"} and entry["unit"] == units[name]
        assert entry["ci95"][0] < entry["value"] < entry["ci95"][1]
    labels = info["correlation"]["names"]
    matrix = np.array(info["correlation"]["matrix"])
    assert labels[:len(names)] == list(names) and matrix.shape == (len(labels), len(labels))
    assert np.allclose(np.diag(matrix), 1.0) and np.allclose(matrix, matrix.T)
    assert set(info["initial_states"]) == {path.stem for path in recordings}
    for states in info["initial_states"].values():
        assert set(states) == {"y_start", "p_A_start", "p_B_start"}
        assert abs(states["y_start"]["value"] - default_parameters()["y_start"]) < 1e-5
    assert isinstance(info["fmu_runs"], int) and info["fmu_runs"] > 0 and info["time_s"] > 0
    assert info["intervals_checked"] is True  # LuGre's, by the Monte Carlo
    assert [e["name"] for e in info["experiments"]] == [path.stem for path in recordings]


def test_karnopp_data_fitted_with_lugre_is_flagged(tmp_path, capsys):
    # the documented fit (plant.toml's start, the default 60 evaluations) run to its end on
    # programmes of 0.5 s (the documented 8 s run for minutes): Karnopp's stick cannot be
    # explained by LuGre, the residual stays far above the noise and the report flags it
    recordings = experiment(tmp_path, "friction_model=2", duration="0.5")
    info = identify(tmp_path, recordings, SEVEN, "--workers", "2", "--no-plot")
    assert info["converged"], info["message"]
    assert all(entry["start"] == default_parameters()[name] for name, entry in info["parameters"].items())
    structure = info["structure"]
    assert structure["flagged"] and structure["worst"]["rms_over_noise"] > 3 * structure["limit"]
    # a flagged fit's intervals are about the wrong model: not marked checked, and the report says so
    assert info["intervals_checked"] is False
    assert "note: the fit is flagged, so its intervals mean nothing and are not checked" in capsys.readouterr().out


def test_the_quantisation_step_of_a_quantised_signal_and_none_of_noise():
    q = 1e-6
    rng = np.random.default_rng(4)
    smooth = 0.25 + 0.01 * np.sin(np.linspace(0, 6, 2000))
    # a grid off the zero and the decimals of a CSV file: still whole numbers of steps
    quantised = np.array([float(f"{v:.17g}") for v in q * np.floor((smooth - 0.3 * q) / q + 0.5) + 0.3 * q])
    assert quantisation_step(quantised) == pytest.approx(q, rel=1e-6)
    assert quantisation_step(smooth + 2.5e4 * rng.standard_normal(len(smooth))) is None
    assert quantisation_step(smooth) is None
    assert quantisation_step(np.full(100, 0.25)) is None


def test_the_noise_level_of_white_noise_on_a_smooth_signal():
    rng = np.random.default_rng(3)
    t = np.arange(8000) * 1e-3
    smooth = 2e6 + 1e6 * np.sin(2 * math.pi * 2 * t)
    assert noise_level(smooth + 2.5e4 * rng.standard_normal(len(t))) == pytest.approx(2.5e4, rel=0.05)
    # a position at rest most of the time, quantised to 1 um: the quantisation's q / sqrt(12)
    resting = np.round((0.25 + np.where(t > 7.0, 1e-3 * (t - 7.0), 0.0)) / 1e-6) * 1e-6
    assert noise_level(resting) == pytest.approx(1e-6 / math.sqrt(12), rel=1e-6)
    assert noise_level(np.full(100, 0.25)) == 0.0


def test_the_coverage_study_counts_what_its_fits_cover(tmp_path):
    out = tmp_path / "study"
    assert cli.main(["identify-study", "--out", str(out), "--fits", "3", "--parameters", "F_C,F_v",
                     "--duration", "1", "--no-timing", "--static-fits", "1", "--workers", "2",
                     "--fmu", str(fmu_path())]) == 0
    coverage = json.loads((out / "coverage.json").read_text())
    assert [row["seed"] for row in coverage["rows"]] == [1, 2, 3]
    truths = [("parameters", "coverage", "normalised_error", {n: EXAMPLE_CYLINDER[n] for n in ("F_C", "F_v")}),
              ("initial_states", "initial_state_coverage", "initial_state_normalised_error",
               {f"{recording}:{name}": default_parameters()[name] for recording in ("passes", "dynamic")
                for name in ("y_start", "p_A_start", "p_B_start")})]
    for kind, shares, errors, truth in truths:
        assert set(coverage[shares]) == set(truth)
        for label, value in truth.items():
            covered = []
            for row in coverage["rows"]:
                entry = row[kind][label]
                low, high = entry["ci95"]
                assert entry["covered"] == (low <= value <= high)
                covered.append(entry["covered"])
            assert coverage[shares][label] == sum(covered) / 3
            assert coverage[errors][label]["sd"] > 0
    low, high = coverage["expected_range"]
    assert low < 0.95 < high == 1.0
    assert (out / "coverage.png").stat().st_size > 0
    # the same counts over the fits the structure check lets through
    unflagged = [row for row in coverage["rows"] if not row["structure_flagged"]]
    assert coverage["unflagged"]["fits"] == len(unflagged) == 3 - coverage["structure_flagged"]
    for name, truth in coverage["truth"].items():
        errors = [abs(row["parameters"][name]["value"] / truth - 1) for row in unflagged]
        assert coverage["unflagged"]["largest_relative_error"][name] == (max(errors) if errors else None)
        if unflagged:
            covered = [row["parameters"][name]["covered"] for row in unflagged]
            assert coverage["unflagged"]["coverage"][name] == sum(covered) / len(unflagged)
    # the same Monte Carlo on the static friction model, in its own folder, its passes faster
    # than the band where the static law falls
    static = json.loads((out / "static" / "coverage.json").read_text())
    assert static["fixed"] == {"friction_model": 1.0} and coverage["fixed"] == {}
    assert coverage["pass_speeds"] == list(PASS_SPEEDS) and static["pass_speeds"] == list(STATIC_PASS_SPEEDS)
    assert [row["seed"] for row in static["rows"]] == [1]
    assert set(static["initial_state_coverage"]) == set(truths[1][3])
    assert (out / "static" / "coverage.png").stat().st_size > 0


def test_the_timing_runs_one_jacobian_serial_and_parallel(tmp_path):
    from hydrocyl.studies.identification.coverage import timing
    from hydrocyl.studies.sweep.executors import LocalPoolExecutor
    timed = timing(("F_v",), {}, 1, 0.5, str(fmu_path()), LocalPoolExecutor(2))
    # one column per experiment for F_v, one run per initial state for the others
    assert timed["jacobian_fmu_runs"] == 2 + 2 * 3
    assert set(timed["jacobian_seconds"]) == {"serial", "parallel"} and timed["speed_up"] > 0
    assert timed["converged"] and timed["covered"] == {"F_v": True}
