"""The range table (hydrocyl.models.ranges) covers every number a scenario or sweep file sets,
nothing else, and agrees with plant.toml's checks and every default."""
from __future__ import annotations

import dataclasses

import pytest

from hydrocyl.control.controller import ControllerSettings
from hydrocyl.control.disturbance import Disturbance
from hydrocyl.control.rough_model import ROUGH_MODEL_PARAMETERS
from hydrocyl.control.trajectory import TRAJECTORY_KINDS
from hydrocyl.cosim.scenario import FigureLayout, SensorNoise
from hydrocyl.models import parameters, ranges


def numeric_fields(prefix: str, cls) -> set[str]:
    return {f"{prefix}.{f.name}" for f in dataclasses.fields(cls)
            if isinstance(f.default, (int, float, tuple)) and not isinstance(f.default, bool)
            and not (isinstance(f.default, tuple) and f.default and isinstance(f.default[0], str))}


def scenario_number_keys() -> set[str]:
    """Every key of a scenario file whose value is a number (or an array of numbers)."""
    keys = {"duration"}
    keys |= {f"plant.{v.name}" for v in parameters.plant_variables()
             if v.causality == "parameter" and not v.discrete}
    keys |= {f"rough_model.{name}" for name in ROUGH_MODEL_PARAMETERS}
    keys |= {f"trajectory.{f.name}" for cls in TRAJECTORY_KINDS.values() for f in dataclasses.fields(cls)}
    keys |= {f"disturbance.{f.name}" for f in dataclasses.fields(Disturbance)}
    keys |= numeric_fields("controller", ControllerSettings) | numeric_fields("noise", SensorNoise)
    return keys | numeric_fields("figure", FigureLayout)


def test_every_number_a_scenario_sets_has_a_range_and_every_range_a_setting():
    keys = scenario_number_keys()
    missing = sorted(key for key in keys if not _has_range(key))
    assert not missing, f"settings without a range in hydrocyl.models.ranges: {missing}"
    sweep_and_options = {"random.samples", "random.seed", "fail_above", "--workers",
                         "--cluster local:N", "--worker-timeout", "--duration", "--seed",
                         "--max-evaluations", "--noise", "--fits", "--shooting", "--bootstrap",
                         "--starts"}
    stale = sorted(set(ranges.RANGES) - keys - sweep_and_options)
    assert not stale, f"ranges of no setting: {stale}"


def _has_range(key: str) -> bool:
    try:
        ranges.range_of(key)
    except KeyError:
        return False
    return True


def test_plant_ranges_lie_within_plant_toml_checks_and_hold_the_defaults():
    for variable in parameters.plant_variables():
        if variable.causality != "parameter" or variable.discrete:
            continue
        entry = ranges.PLANT[variable.name]
        if variable.check == "positive":
            assert entry.low > 0, variable.name
        if variable.check == "non_negative":
            assert entry.low >= 0, variable.name
        assert entry.problem(variable.start) == "", variable.name
        assert entry.unit == variable.unit, variable.name


def test_the_defaults_of_the_settings_lie_in_their_ranges():
    for prefix, cls in (("controller", ControllerSettings), ("noise", SensorNoise),
                        ("figure", FigureLayout), ("disturbance", Disturbance)):
        for field in dataclasses.fields(cls):
            key = f"{prefix}.{field.name}"
            if _has_range(key):
                values = field.default if isinstance(field.default, tuple) else (field.default,)
                assert all(ranges.problem(key, value) == "" for value in values), key


@pytest.mark.parametrize("value, problem", [
    (float("nan"), "nan is outside its range [1e-09, 10]"),
    (1e300, "1e+300 is outside its range"),
    (10 ** 400, "100000... (401 digits) is outside its range"),
    ("1", "'1' must be a number, not str"),
    (True, "True must be a number, not bool"),
])
def test_a_value_outside_says_what_and_why_in_a_short_line(value, problem):
    message = ranges.problem("controller.gamma", value)
    assert message.startswith(problem) and len(message) < 200, message


def test_integer_settings_take_whole_numbers_only_and_long_values_are_cut():
    assert ranges.problem("noise.seed", 1.0) == "1.0 must be an integer (written without a decimal point)"
    assert ranges.problem("noise.seed", -1).startswith("-1 is outside its range [0, 9223372036854775807]")
    assert ranges.short([-1.0] * 10 ** 5).endswith("... (600000 characters)")


def test_docs_quote_the_table_as_it_is():
    from hydrocyl.paths import CHECKOUT
    assert ranges.markdown_table() in (CHECKOUT / "docs" / "errors.md").read_text()
