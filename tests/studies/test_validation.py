"""hydrocyl validate: the cases exercise what they claim, the FMU passes, broken plants fail."""
import dataclasses
import json

import numpy as np
import pytest

from hydrocyl.models.parameters import default_parameters
from hydrocyl.models.reference_plant import ReferencePlant
from hydrocyl.models.validation_cases import validation_cases
from hydrocyl.studies import validation as validate
from hydrocyl.cli import main as cli_main
from hydrocyl.errors import UserError
from support import fmu_path

CASES = {case.name: case for case in validation_cases()}


@pytest.fixture(scope="module")
def reference_runs():
    return {name: ReferencePlant(case.parameters).simulate(case.step_size, case.U, case.F_d)
            for name, case in CASES.items()}


def test_cases_cover_the_regimes_of_issue_4(reference_runs):
    p = default_parameters()
    r = reference_runs
    assert CASES["step_positive"].U.max() > 0 and CASES["step_negative"].U.min() < 0
    assert np.sum(np.diff(np.sign(CASES["sign_reversals"].U)) != 0) >= 10
    assert np.sum(np.diff(np.sign(r["slow_ramp"]["v"])) != 0) >= 2      # through v = 0
    assert np.abs(CASES["chirp"].U).max() > 0.29
    assert np.abs(CASES["random"].U).max() > p["U_max"]                 # valve saturates
    assert p["p_0"] - r["pump_saturation"]["p_A"].max() < 0.03 * p["p_0"]
    assert r["end_stop"]["y"].min() < 0.0                               # in contact at y = 0
    assert CASES["stiff_oil"].parameters["E_oil"] == 1.8e9
    assert CASES["stiff_bristles"].parameters == {"sigma_0": 1e6, "sigma_1": 100.0}
    assert np.sum(np.diff(np.sign(r["stiff_bristles"]["v"])) != 0) >= 2


def test_random_case_is_seeded():
    again = {case.name: case for case in validation_cases()}["random"]
    np.testing.assert_array_equal(again.U, CASES["random"].U)
    np.testing.assert_array_equal(again.F_d, CASES["random"].F_d)


def test_the_fmu_passes_the_validation(tmp_path):
    report_path, table_path = tmp_path / "validation.json", tmp_path / "validation.md"
    assert cli_main(["validate", "--fmu", str(fmu_path()), "--case", "sign_reversals",
                     "stiff_oil", "--json", str(report_path), "--markdown", str(table_path)]) == 0
    report = json.loads(report_path.read_text())
    tables = markdown_tables(table_path.read_text())
    header = "| case | y | v | a | jerk | p_A | p_B | F_f | z |"
    (tight_title, tight), (default_title, default), (summary_title, summary) = tables
    assert tight_title.startswith("At the validation's rtol 1e-09") and tight[0] == header
    assert default_title.startswith("At the FMU's default rtol 1e-06 and atol 1e-08")
    assert len(tight) == len(default) == 4 and default[0] == header
    assert tight[2].split(" | ")[2] == f"{report['cases'][0]['outputs']['v']['max_relative']:.1e}"
    assert default[2].split(" | ")[2] == \
        f"{report['cases'][0]['at_default_rtol']['outputs']['v']['max_relative']:.1e}"
    assert summary_title.startswith("Each output's worst case") and len(summary) == 2 + 8
    assert report["passed"] and [c["name"] for c in report["cases"]] == ["sign_reversals",
                                                                         "stiff_oil"]
    for case in report["cases"]:
        for run in (case, case["at_default_rtol"]):
            assert set(run["outputs"]) == {"y", "v", "a", "jerk", "p_A", "p_B", "F_f", "z"}
            assert all(o["max_relative"] <= o["tolerance"] for o in run["outputs"].values())


def markdown_tables(text: str) -> list[tuple[str, list[str]]]:
    """(the line before it, its rows) of every table of a Markdown text."""
    tables, title = [], ""
    for block in text.split("\n\n"):
        lines = block.strip().splitlines()
        if lines and lines[0].startswith("|"):
            tables.append((title, lines))
        elif lines:
            title = lines[-1]
    return tables


def test_the_fmu_is_also_validated_at_its_default_rtol():
    """Through co-simulation each case runs again at the FMU's defaults (less accurately), its
    tolerances moved along the solver's order: 1e3 for Dormand-Prince from rtol 1e-9, 1e4 for
    ROS2 from 1e-12 (their ratio 1e6 to the power 2/3)."""
    for name, factor in (("end_stop", 1e3), ("stall_rosenbrock", 1e4)):
        entry = validate.validate_case(fmu_path(), CASES[name])
        default = entry["at_default_rtol"]
        assert default["tolerance_factor"] == pytest.approx(factor, rel=1e-12)
        assert entry["passed"] and default["passed"]
        for output, o in default["outputs"].items():
            assert o["tolerance"] == pytest.approx(factor * validate.OUTPUT_CHECKS[output].tolerance)
            assert o["max_relative"] > 10 * entry["outputs"][output]["max_relative"], output


def test_an_fmu_rtol_takes_effect_in_co_simulation_and_is_refused_in_model_exchange():
    case = CASES["step_positive"]
    tight = validate.validate_case(fmu_path(), case)
    loose = validate.validate_case(fmu_path(), case, {"rtol": 1e-6})
    assert loose["outputs"]["v"]["max_relative"] > 10 * tight["outputs"]["v"]["max_relative"]
    with pytest.raises(UserError, match="--fmu-parameter rtol: .* --me-rtol"):
        validate.validate(fmu_path(), ["step_positive"], {"rtol": 1e-6}, interface="me")


def run_with(**shares: float) -> dict:
    return {"outputs": {name: {"max_relative": share * 1e-6, "tolerance": 1e-6}
                        for name, share in shares.items()}}


def test_the_summary_names_each_outputs_worst_case_and_flags_those_near_their_tolerance():
    entries = [{"name": "a"} | run_with(y=0.5, F_f=0.97) | {"at_default_rtol": run_with(y=0.1, F_f=0.2)},
               {"name": "b"} | run_with(y=0.6, F_f=0.1) | {"at_default_rtol": run_with(y=0.85, F_f=0.3)}]
    worst = validate.summary(entries)
    assert worst["validation"]["y"]["case"] == "b" and worst["validation"]["F_f"]["case"] == "a"
    assert worst["default"]["y"] == pytest.approx({"case": "b", "max_relative": 0.85e-6,
                                                   "tolerance": 1e-6, "share": 0.85})
    near = validate.near_tolerance(entries)
    assert [(n["case"], n["output"], n["accuracy"]) for n in near] == [
        ("a", "F_f", "validation"), ("b", "y", "default")]
    text = validate.format_summary(worst, near, {"validation": "tight", "default": "loose"})
    assert "* F_f    a" in text and "a F_f 97% (validation), b y 85% (default)" in text.splitlines()[-1]
    many = [{"name": "c"} | run_with(**{f"o{i}": 2.0 + i for i in range(validate.NEAR_LISTED + 2)})]
    last = validate.format_summary(validate.summary(many), validate.near_tolerance(many),
                                   {"validation": "tight"}).splitlines()[-1]
    assert last.count("(validation)") == validate.NEAR_LISTED and last.endswith(
        "and 2 more (the JSON report lists them)")


@pytest.mark.parametrize("override", [
    {"m": 51.0},                                    # mass 2 % heavier (eq. 6)
    {"F_v": 1.02 * 175.0},                          # viscous friction 2 % up (eq. 13)
    {"sigma_1": 0.0},                               # bristle damping term missing (eq. 13)
    {"F_S": 0.0},                                   # Stribeck term missing (eq. 12)
    {"K_v": 1.02 * 2e-7},                           # valve gain 2 % up (eqs. 7-8)
])
def test_a_broken_plant_fails_the_validation(override):
    entry = validate.validate_case(fmu_path(), CASES["step_positive"], override)
    assert not entry["passed"]


def test_a_sign_flipped_disturbance_fails_the_validation(reference_runs):
    case = CASES["step_positive"]
    flipped = dataclasses.replace(case, F_d=-case.F_d)
    outputs = validate.compare(case, reference_runs["step_positive"],
                               validate.run_fmu(fmu_path(), flipped))
    assert not outputs["y"]["passed"] and not outputs["a"]["passed"]


def test_end_stop_stiffness_is_checked_by_the_end_stop_case():
    assert not validate.validate_case(fmu_path(), CASES["end_stop"],
                                      {"k_stop": 1.02e8})["passed"]


def test_cli_exit_codes(tmp_path, capsys):
    assert cli_main(["validate", "--fmu", str(fmu_path()), "--case", "step_negative",
                     "--fmu-parameter", "m=51"]) == 1
    assert "validation FAILED" in capsys.readouterr().out
    assert cli_main(["validate", "--fmu", str(tmp_path / "none.fmu")]) == 2
    assert cli_main(["validate", "--fmu", str(fmu_path()), "--fmu-parameter", "mass=3"]) == 2
    assert "mass" in capsys.readouterr().err


def test_bench_plant_compares_at_comparable_accuracy(tmp_path):
    report_path = tmp_path / "bench.json"
    assert cli_main(["bench", "plant", "--repeats", "1", "--fmu", str(fmu_path()),
                     "--json", str(report_path)]) == 0
    report = json.loads(report_path.read_text())
    assert report["speedup"] == pytest.approx(report["reference"]["seconds"]
                                              / report["fmu"]["seconds"])
    # the reference is timed at a tolerance at least as accurate as the FMU's default
    assert report["reference"]["max_scaled_error"] <= report["fmu"]["max_scaled_error"]
    assert 0 < report["fmu"]["max_scaled_error"] < 1e-4
    assert report["by_accuracy"][0]["speedup"] == report["speedup"]
    for row in report["by_accuracy"]:
        assert row["reference"]["max_scaled_error"] <= row["fmu"]["max_scaled_error"]
    errors = [row["fmu"]["max_scaled_error"] for row in report["by_accuracy"]]
    assert errors == sorted(errors, reverse=True)  # tighter tolerances, smaller errors


@pytest.mark.parametrize("text, parsed", [("friction_model=Karnopp", ("friction_model", 2)),
                                          ("friction_model=2", ("friction_model", 2)),
                                          ("m=51", ("m", 51.0))])
def test_fmu_parameter_takes_an_enumeration_by_item_name_or_value(text, parsed):
    assert validate.parse_override(text) == parsed


@pytest.mark.parametrize("text, message", [
    ("friction_model=Coulomb", "must be one of LuGre, Stribeck, Karnopp"),
    ("friction_model=1.5", r"must be 0 \(LuGre\), 1 \(Stribeck\) or 2 \(Karnopp\), not 1.5"),
    ("m=heavy", "expected NAME=VALUE"),
])
def test_fmu_parameter_refuses_what_the_parameter_does_not_take(text, message):
    with pytest.raises(UserError, match=message):
        validate.parse_override(text)
