"""docs/scenarios.md lists every key the scenario and sweep loaders accept, no other, with the
code's defaults and allowed values; its example files load and its --set examples parse. The
accepted keys come from the loaders' own tables, so a key added there fails here until the page
documents it."""
from __future__ import annotations

import dataclasses
import re
import shlex
import tomllib

import pytest

from hydrocyl.control.controller import (DISTURBANCE_HOLDS, DUMMY_SCALINGS, JERK_SOURCES,
                                         MASTER_SEMANTICS, MODES, ControllerSettings)
from hydrocyl.control.disturbance import Disturbance
from hydrocyl.control.rough_model import ROUGH_MODEL_PARAMETERS
from hydrocyl.control.trajectory import TRAJECTORY_KINDS
from hydrocyl.cosim.scenario import (BASE_KEY, FIGURE_ROWS, SCENARIO_KEYS, FigureLayout,
                                     SensorNoise, load_scenario, parse_setting)
from hydrocyl.models import ranges
from hydrocyl.models.parameters import input_names, output_names, plant_variables
from hydrocyl.paths import CHECKOUT
from hydrocyl.studies.sweep import expand_runs, load_sweep
from hydrocyl.studies.sweep.spec import (GRID_KINDS, PLOT_KEYS, RANDOM_KEYS, RANDOM_KINDS,
                                         REFERENCE_KEYS, SWEEP_KEYS)

PAGE = CHECKOUT / "docs" / "scenarios.md"
TEXT = PAGE.read_text()
PLANT = {v.name: v for v in plant_variables() if v.causality == "parameter"}
ANY_PLANT_KEY = "any key of `[plant]`"
# the dotted keys' prefix of each table of the page
PREFIXES = {"The top level": "", "`[trajectory]`": "trajectory.", "`[disturbance]`": "disturbance.",
            "`[plant]`": "plant.", "`[rough_model]`": "rough_model.", "`[controller]`": "controller.",
            "`[noise]`": "noise.", "`[figure]`": "figure.", "Sweep file: the top level": "",
            "Sweep file: `[random]`": "random."}


def sections() -> dict[str, list[list[str]]]:
    """Heading -> the rows of the table under it (cells stripped, header and rule dropped)."""
    result, heading = {}, None
    for line in re.sub(r"^```.*?^```", "", TEXT, flags=re.S | re.M).splitlines():
        if match := re.match(r"#+ (.+)", line):
            heading = match.group(1)
        elif line.startswith("| ") and heading is not None:
            cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
            if cells[0] != "key":
                result.setdefault(heading, []).append(cells)
    return result


def rows_by_key(heading: str) -> dict[str, list[str]]:
    """Every key the table under ``heading`` documents (a first cell may name several)."""
    rows = {}
    for cells in sections()[heading]:
        for key in ([ANY_PLANT_KEY] if cells[0] == ANY_PLANT_KEY else re.findall(r"`([^`]+)`", cells[0])):
            rows[key] = cells
    return rows


def fields(cls) -> dict[str, object]:
    return {f.name: f.default for f in dataclasses.fields(cls)}


EXPECTED = {
    "The top level": set(SCENARIO_KEYS) | {BASE_KEY},
    "`[trajectory]`": {"kind"} | {f.name for cls in TRAJECTORY_KINDS.values() for f in dataclasses.fields(cls)},
    "`[disturbance]`": set(fields(Disturbance)),
    "`[plant]`": set(PLANT),
    "`[rough_model]`": set(ROUGH_MODEL_PARAMETERS),
    "`[controller]`": set(fields(ControllerSettings)),
    "`[noise]`": set(fields(SensorNoise)),
    "`[variables]`": set(output_names()) | set(input_names()) | {ANY_PLANT_KEY},
    "`[figure]`": set(fields(FigureLayout)),
    "Sweep file: the top level": set(SWEEP_KEYS),
    "Sweep file: `[parameters]`": set(GRID_KINDS) | set(RANDOM_KINDS),
    "Sweep file: `[random]`": set(RANDOM_KEYS),
    "Sweep file: `[reference]`": set(REFERENCE_KEYS),
    "Sweep file: `[plot]`": set(PLOT_KEYS),
}


@pytest.mark.parametrize("heading", EXPECTED)
def test_the_page_lists_every_key_the_loader_accepts_and_no_other(heading):
    documented = set(rows_by_key(heading))
    assert not EXPECTED[heading] - documented, f"{heading}: undocumented keys {sorted(EXPECTED[heading] - documented)}"
    assert not documented - EXPECTED[heading], f"{heading}: keys the loader refuses {sorted(documented - EXPECTED[heading])}"


def default_of(cells: list[str]):
    """The default cell's TOML value, or None when it is words ("(required)", "the plant's")."""
    match = re.fullmatch(r"`(.+)`", cells[2])
    return tomllib.loads(f"value = {match.group(1)}")["value"] if match else None


@pytest.mark.parametrize("heading, cls", [("`[disturbance]`", Disturbance), ("`[controller]`", ControllerSettings),
                                          ("`[noise]`", SensorNoise), ("`[figure]`", FigureLayout)])
def test_the_defaults_are_the_codes(heading, cls):
    for key, cells in rows_by_key(heading).items():
        default = fields(cls)[key]
        shown = default_of(cells)
        assert shown == (list(default) if isinstance(default, tuple) else default), f"{heading} {key}: {cells[2]}"


def test_the_plant_table_has_the_units_and_defaults_of_plant_toml():
    for key, (_, unit, default, allowed, _) in rows_by_key("`[plant]`").items():
        variable = PLANT[key]
        assert unit == (variable.unit or ""), key
        names = {value: name for name, value in variable.items}   # (an Enumeration's items)
        assert default_of([key, unit, default]) == names.get(variable.start, variable.start), key
        assert (allowed == "refused") == (key in ("y_start", "v_start", "z_start")), key
        if variable.type == "Enumeration":
            assert re.findall(r'`"([\w-]+)"`', allowed) == list(names.values()), key
            assert allowed.endswith(f"{', '.join(map(str, names))})"), key


@pytest.mark.parametrize("heading", PREFIXES)
def test_the_ranges_are_the_range_tables(heading):
    """Every key with a range in hydrocyl.models.ranges shows its bounds as allowed."""
    for key, cells in rows_by_key(heading).items():
        try:
            entry = ranges.range_of(PREFIXES[heading] + key)
        except KeyError:
            continue
        if cells[3] != "refused":
            bounds = entry.text().split("]")[0] + "]"
            assert bounds in cells[3], f"{heading} {key}: {cells[3]!r}, the range is {bounds}"


def test_the_allowed_names_are_the_codes():
    controller = rows_by_key("`[controller]`")
    for key, names in (("mode", MODES), ("jerk_source", JERK_SOURCES), ("dummy_scaling", DUMMY_SCALINGS),
                       ("disturbance_hold", DISTURBANCE_HOLDS), ("master", MASTER_SEMANTICS)):
        assert re.findall(r'`"(\w+)"`', controller[key][3]) == list(names), key
    assert re.findall(r"`(\w+)`", rows_by_key("`[figure]`")["rows"][3]) == list(FIGURE_ROWS)
    assert re.findall(r'`"(\w+)"`', rows_by_key("`[trajectory]`")["kind"][3]) == list(TRAJECTORY_KINDS)


def toml_blocks() -> list[str]:
    return re.findall(r"^```toml\n(.*?)^```", TEXT, flags=re.S | re.M)


def test_the_example_files_load(tmp_path):
    scenario, sweep = toml_blocks()
    (tmp_path / "heavy.toml").write_text(scenario)
    heavy = load_scenario(tmp_path / "heavy.toml")
    assert heavy.plant == {"m": 70.0} and heavy.controller.gamma == 1e-3
    assert heavy.controller.poles == load_scenario("fig2").controller.poles
    (tmp_path / "sweep.toml").write_text(sweep)
    runs = expand_runs(load_sweep(tmp_path / "sweep.toml"))
    assert "48 runs (gamma values, mass draws, modes, noise settings) and 2 reference" in " ".join(TEXT.split())
    assert len(runs) == 48 + 2 and sum(run.reference for run in runs) == 2


def test_the_set_examples_parse_and_load():
    commands = [line for block in re.findall(r"^```sh\n(.*?)^```", TEXT, flags=re.S | re.M)
                for line in block.splitlines() if line.startswith("hydrocyl run")]
    assert len(commands) == 2
    for command in commands:
        words = shlex.split(command)
        settings = dict(parse_setting(words[i + 1]) for i, word in enumerate(words) if word == "--set")
        assert settings and load_scenario(words[2], overrides=settings).overrides == settings
