"""The contest (hydrocyl contest, orchestrator/studies/contest/): the reduced case through the real
command, its files and columns, the fronts marked as they are, each family's tuned setting
unbeaten by the scalings of its own poles or gains, the same tables from the same seed on
another executor, and one-line errors for bad input."""
from __future__ import annotations

import csv
import math
import re
import tomllib
from pathlib import Path

import pytest

from hydrocyl import cli
from hydrocyl.paths import DEFAULT_FMU
from hydrocyl.studies.contest import CONTEST_FILE, load_contest

needs_fmu = pytest.mark.skipif(not DEFAULT_FMU.exists(), reason="the plant FMU is not built")
ISSUE_COLUMNS = ["scenario", "noise", "controller", "setting", "position_error_rms_m",
                 "valve_total_variation"]
ROBUSTNESS_COLUMNS = ["controller", "scenario", "sample", "position_error_rms_m", "status"]


def read(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def number(text: str) -> float:
    return float(text) if text else math.nan


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("contest")
    assert cli.main(["contest", "--out", str(out), "--quick", "--workers", "1", "--no-progress"]) == 0
    return out


def cases(rows: list[dict]) -> dict[tuple, list[dict]]:
    grouped = {}
    for row in rows:
        grouped.setdefault((row["plant"], row["scenario"], row["noise"]), []).append(row)
    return grouped


def completed(rows):
    return [r for r in rows if r["status"] == "completed" and r["stage"] != "ziegler_nichols"]


def dominates(a: dict, b: dict) -> bool:
    ea, eb = number(a["position_error_rms_m"]), number(b["position_error_rms_m"])
    va, vb = number(a["valve_total_variation_per_s"]), number(b["valve_total_variation_per_s"])
    return ea <= eb and va <= vb and (ea < eb or va < vb)


@needs_fmu
def test_the_quick_contest_writes_every_file_with_its_columns(quick):
    spec = load_contest(quick=True)
    fronts, robustness = read(quick / "fronts.csv"), read(quick / "robustness.csv")
    assert set(ISSUE_COLUMNS) <= set(fronts[0])
    assert set(ROBUSTNESS_COLUMNS) <= set(robustness[0]) and set(spec.robustness_ranges) <= set(robustness[0])
    for plant in spec.plants:
        for noise in spec.noise_cases:
            assert (quick / f"fronts_{plant}_{noise}.png").stat().st_size > 0
    assert (quick / "robustness.png").stat().st_size > 0
    assert (quick / "contest.md").read_text().startswith("# The contest of controllers")
    # every family, every case: the same number of runs of seeded search; the ZN point apart
    for rows in cases(fronts).values():
        searched = {}
        for row in rows:
            if row["stage"] not in ("scaling", "ziegler_nichols"):
                searched[row["controller"]] = searched.get(row["controller"], 0) + 1
        assert searched == dict.fromkeys(spec.families, spec.search_runs)
        assert [r["setting"] for r in rows if r["stage"] == "ziegler_nichols"] == ["Ziegler-Nichols"]
    # the robustness runs: each family's setting tuned for the budget, on the same sampled plants
    by_sample = {}
    for row in robustness:
        assert row["status"] in ("completed", "diverged", "saturated")
        key = (row["plant"], row["scenario"], row["sample"])
        draws = {k: row[k] for k in spec.robustness_ranges}
        assert by_sample.setdefault(key, draws) == draws


def on_front(row: dict, group: list[dict]) -> bool:
    """Not dominated by a row of ``group``, nor equal to one listed before it (ties: the first)."""
    same = [o for o in group if (o["position_error_rms_m"], o["valve_total_variation_per_s"])
            == (row["position_error_rms_m"], row["valve_total_variation_per_s"])]
    return not any(dominates(o, row) for o in group) and same[0] is row


@needs_fmu
def test_the_fronts_are_the_non_dominated_settings_as_marked(quick):
    for rows in cases(read(quick / "fronts.csv")).values():
        done = completed(rows)
        for row in done:
            family = [r for r in done if r["controller"] == row["controller"]]
            assert (row["family_front"] == "True") == on_front(row, family)
            assert (row["overall_front"] == "True") == on_front(row, done)
        assert any(r["overall_front"] == "True" for r in done)
        assert all(r["family_front"] == "True" for r in done if r["overall_front"] == "True")


@needs_fmu
def test_a_tuned_setting_is_the_best_within_its_budget_and_unbeaten_by_its_own_scalings(quick):
    spec = load_contest(quick=True)
    tuned = tomllib.loads((quick / "tuned.toml").read_text())["tuned"]
    fronts = cases(read(quick / "fronts.csv"))
    seen = 0
    for entry in tuned:
        rows = completed(fronts[(entry["plant"], entry["scenario"], entry["noise"])])
        family = [r for r in rows if r["controller"] == entry["controller"]]
        budget = entry["budget_per_s"]
        (best,) = [r for r in family if f"{budget:g}" in r["best_at_budget_per_s"].split(";")]
        assert best["setting"] == entry["setting"]
        assert number(best["valve_total_variation_per_s"]) <= budget
        within = [r for r in family if number(r["valve_total_variation_per_s"]) <= budget]
        assert min(number(r["position_error_rms_m"]) for r in within) == number(best["position_error_rms_m"])
        scalings = [r for r in within if r["stage"] == "scaling"]
        assert all(number(r["position_error_rms_m"]) >= number(best["position_error_rms_m"]) for r in scalings)
        seen += bool(scalings)
    assert seen, "no tuned setting had a scaling of its family within its budget to compare with"
    # a best of the search had its poles or gains scaled by every factor
    scaled = [r for rows in fronts.values() for r in rows if r["stage"] == "scaling"]
    assert {r["search_budget_per_s"] for r in scaled} == {repr(b) for b in spec.budgets}


TINY = """
[families]
none = ["w", "s"]
pid = ["K_p", "T_i", "T_d"]
"""


@needs_fmu
def test_the_same_seed_gives_the_same_tables_serially_and_on_a_pool(tmp_path):
    text = CONTEST_FILE.read_text()
    families = re.search(r"\n\[families\]\n(.*?)\n\n", text, re.S)
    text = text.replace(families.group(0), TINY + "\n")
    text = re.sub(r'noise_cases = \["all_sensors"\]', 'noise_cases = ["accelerometer"]', text)
    text = re.sub(r'plants = \{ paper = "", broecker = "broecker" \}\nnoise_cases = \["accelerometer"\]',
                  'plants = { paper = "" }\nnoise_cases = ["accelerometer"]', text)
    text = text.replace('noise = "all_sensors"', 'noise = "accelerometer"')
    spec_path = tmp_path / "tiny.toml"
    spec_path.write_text(text)
    tables = []
    for workers in ("1", "2"):
        out = tmp_path / workers
        assert cli.main(["contest", "--spec", str(spec_path), "--quick", "--out", str(out),
                         "--workers", workers, "--no-progress"]) == 0
        tables.append(((out / "fronts.csv").read_text(), (out / "robustness.csv").read_text()))
    assert tables[0] == tables[1]
    assert len(read(tmp_path / "1" / "fronts.csv")) > 10


def test_bad_input_is_one_line_before_any_work(tmp_path, capsys):
    assert cli.main(["contest", "--spec", str(tmp_path / "missing.toml"), "--out", str(tmp_path)]) == 2
    assert "missing.toml: no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(CONTEST_FILE.read_text().replace("budgets = [2.0, 10.0, 50.0]", "budgets = [10.0, 2.0]"))
    assert cli.main(["contest", "--spec", str(bad), "--out", str(tmp_path)]) == 2
    assert "budgets: must be positive numbers in increasing order" in capsys.readouterr().err
    assert cli.main(["contest", "--out", str(tmp_path / "none"), "--rewrite"]) == 2
    assert "--rewrite: no " in capsys.readouterr().err
    (tmp_path / "file").write_text("")
    assert cli.main(["contest", "--out", str(tmp_path / "file")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
