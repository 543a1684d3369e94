"""hydrocyl identify and experiment refuse bad input before any work: one line naming the file,
line, column or option, exit 2, nothing written."""
from __future__ import annotations

import pytest

from hydrocyl import cli

HEADER = "time [s],U [1],F_d [N],y [m],p_A [Pa],p_B [Pa]\n"


def recording(tmp_path, text: str, name: str = "rec"):
    path = tmp_path / f"{name}.csv"
    path.write_text(text)
    return path


def rows(count: int = 30, step: float = 1e-3) -> list[str]:
    return [f"{k * step!r},0.1,0,{0.25 + 1e-6 * k!r},{2e6 + 37.0 * (k % 7)!r},{4e6 + 11.0 * (k % 5)!r}\n"
            for k in range(count)]


def refused(tmp_path, capsys, argv: list[str], *expected: str) -> None:
    out = tmp_path / "fit"
    assert cli.main(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hydrocyl: error: ") and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    for text in expected:
        assert text in err, err
    assert not out.exists()


def test_a_missing_input_column(tmp_path, capsys):
    lines = [line.replace(",0,", ",", 1) for line in rows()]
    path = recording(tmp_path, "time [s],U [1],y [m],p_A [Pa],p_B [Pa]\n" + "".join(lines))
    refused(tmp_path, capsys, ["identify", str(path), "--parameters", "F_C"], str(path), "has no column 'F_d'")


def test_time_that_does_not_increase(tmp_path, capsys):
    lines = rows()
    lines[10], lines[11] = lines[11], lines[10]
    path = recording(tmp_path, HEADER + "".join(lines))
    refused(tmp_path, capsys, ["identify", str(path), "--parameters", "F_C"], str(path),
            "time does not increase at line 13 (0.011 s, then 0.01 s)")


def test_a_nan_in_the_data(tmp_path, capsys):
    lines = rows()
    lines[5] = lines[5].replace("0.1,", "nan,", 1)
    path = recording(tmp_path, HEADER + "".join(lines))
    refused(tmp_path, capsys, ["identify", str(path), "--parameters", "F_C"], f"{path}: line 7, column 'U'",
            "not a finite number")


@pytest.mark.parametrize("names, expected", [
    ("F_C,mass", "--parameters: 'mass' is no plant parameter (fittable: m, "),
    ("F_C,y_start", "'y_start' is an initial state, estimated in every fit"),
    ("F_C,F_C", "'F_C' is named twice"),
])
def test_a_parameter_that_cannot_be_fitted(tmp_path, capsys, names, expected):
    path = recording(tmp_path, HEADER + "".join(rows()))
    refused(tmp_path, capsys, ["identify", str(path), "--parameters", names], expected)


def test_other_bad_options(tmp_path, capsys):
    path = recording(tmp_path, HEADER + "".join(rows()))
    base = ["identify", str(path), "--parameters", "F_C"]
    refused(tmp_path, capsys, base + ["--noise", "z=1"], "--noise z: no fitted signal")
    refused(tmp_path, capsys, base + ["--start", "F_C=-3"], "--start F_C=-3.0")
    refused(tmp_path, capsys, base + ["--set", "m=abc"], "--set m: 'abc' is not a number")
    refused(tmp_path, capsys, base + ["--set", "F_C=3"], "F_C is fitted (--parameters), not fixed")
    refused(tmp_path, capsys, base + ["--set", "friction_model=5"], "friction_model")
    refused(tmp_path, capsys, base + ["--shooting", "0"], "--shooting 0.0 is outside its range")
    refused(tmp_path, capsys, base + ["--shooting", "nan"], "--shooting nan is outside its range")
    refused(tmp_path, capsys, base + ["--shooting", "1e-4"], "--shooting 0.0001: shorter than",
            "sampling step 0.001 s")
    no_p_B = recording(tmp_path, "time [s],U [1],F_d [N],y [m],p_A [Pa]\n" + "".join(
        row.rsplit(",", 1)[0] + "\n" for row in rows()), "no_p_B")
    refused(tmp_path, capsys, ["identify", str(no_p_B), "--parameters", "F_C", "--shooting", "0.01"],
            "--shooting needs y, p_A, p_B recorded", "'p_B' is not")


def test_wrong_units_and_uneven_sampling(tmp_path, capsys):
    path = recording(tmp_path, HEADER.replace("p_A [Pa]", "p_A [bar]") + "".join(rows()))
    refused(tmp_path, capsys, ["identify", str(path), "--parameters", "F_C"], "column 'p_A' is in [bar], must be in [Pa]")
    lines = rows()
    lines[20] = lines[20].replace("0.02,", "0.0205,", 1)
    path = recording(tmp_path, HEADER + "".join(lines), "uneven")
    refused(tmp_path, capsys, ["identify", str(path), "--parameters", "F_C"], "the sampling step is not constant")


def test_experiment_refuses_a_bad_setting(tmp_path, capsys):
    refused(tmp_path, capsys, ["experiment", "--set", "m=-1"], "plant.m")
    refused(tmp_path, capsys, ["experiment", "--duration", "0"], "--duration 0.0 is outside its range")


@pytest.mark.parametrize("speeds, expected", [
    ("0.01,fast", "--pass-speeds: 'fast' is not a number"),
    ("0.01,-0.02", "--pass-speeds: -0.02 must be a speed above 0 m/s"),
    ("inf", "--pass-speeds: inf must be a speed above 0 m/s"),
    (",".join(["0.01"] * 11), "--pass-speeds: 11 speeds; at most 10"),
    # 0.4 m/s over the nominal valve speed K_v sqrt(p_0/2)/A_A = 0.323 m/s: U_ff 1.24 > U_max
    ("0.4", "needs a valve signal of 1.24, above U_max = 1"),
    # one speed: legs of (8 - 3 * 0.2) / 2 = 3.7 s, 0.3 m/s of them 1.11 m beyond the 0.5 m stroke
    ("0.3", "a leg of 3.7 s at 0.3 m/s goes 1.11 m from y_start = 0.25 m, beyond the stroke H = 0.5 m"),
])
def test_experiment_refuses_bad_pass_speeds(tmp_path, capsys, speeds, expected):
    refused(tmp_path, capsys, ["experiment", "--pass-speeds", speeds], expected)


def test_bad_numbers_of_bootstrap_refits(tmp_path, capsys):
    path = recording(tmp_path, HEADER + "".join(rows()))
    fit = ["identify", str(path), "--parameters", "F_C"]
    refused(tmp_path, capsys, fit + ["--bootstrap", "2"], "--bootstrap 2: give 3 refits or more (0: none)")
    refused(tmp_path, capsys, fit + ["--bootstrap", "-1"], "--bootstrap -1 is outside its range [0, 1000]")
    refused(tmp_path, capsys, fit + ["--bootstrap", "5", "--shooting", "0.01"], "--bootstrap: not with --shooting")
    refused(tmp_path, capsys, ["identify-study", "--static-bootstrap", "1"],
            "--static-bootstrap 1: give 3 refits or more")


def test_bad_numbers_of_starts(tmp_path, capsys):
    path = recording(tmp_path, HEADER + "".join(rows()))
    fit = ["identify", str(path), "--parameters", "F_C"]
    refused(tmp_path, capsys, fit + ["--starts", "0"], "--starts 0 is outside its range [1, 100]")
    refused(tmp_path, capsys, fit + ["--starts", "101"], "--starts 101 is outside its range [1, 100]")
    refused(tmp_path, capsys, ["identify-study", "--static-starts", "0"],
            "--static-starts 0 is outside its range [1, 100]")


def test_identify_study_refuses_bad_static_pass_speeds(tmp_path, capsys):
    refused(tmp_path, capsys, ["identify-study", "--static-pass-speeds", "0.01,0"],
            "--static-pass-speeds: 0 must be a speed above 0 m/s")


def test_identify_study_refuses_a_second_friction_model(tmp_path, capsys):
    refused(tmp_path, capsys, ["identify-study", "--set", "friction_model=1"],
            "--static-fits: the static model's Monte Carlo sets friction_model itself")
    refused(tmp_path, capsys, ["identify-study", "--static-fits", "-1"], "--static-fits -1: must be 0 or more")
