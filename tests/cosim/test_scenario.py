"""Scenario files: the shipped ones load; broken ones give an error naming the file and key."""
import math

import pytest

from hydrocyl.cosim.scenario import (SCENARIO_DIR, ScenarioError, load_scenario, merge_tables,
                                     parse_setting)

SHIPPED = ("broecker", "fig1", "fig2", "fig3", "stiff_friction")


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenarios_load_and_start_static(name):
    scenario = load_scenario(name)
    values = scenario.plant_parameters()
    y0, v0, a0, _ = scenario.trajectory.evaluate(0.0)
    assert values["y_start"] == y0 and v0 == 0.0 and a0 == 0.0
    # eq. 6 at rest with z = 0 (no friction): the pressures balance the disturbance
    net = (values["p_A_start"] - values["p_B_start"] / values["phi"]) * values["A_A"] \
        - scenario.disturbance.force(0.0)
    assert math.isclose(net, 0.0, abs_tol=1e-6)
    assert 0 < values["p_A_start"] < values["p_0"] and 0 < values["p_B_start"] < values["p_0"]


def test_rough_model_is_imprecise_as_documented():
    scenario = load_scenario("fig1")
    rough = scenario.rough_model_parameters()
    plant = scenario.plant_parameters()
    assert rough["m"] != plant["m"] and rough["E_oil"] != plant["E_oil"]
    assert rough["A_A"] == plant["A_A"]


def write(tmp_path, text):
    base = (SCENARIO_DIR / "fig1.toml").read_text()
    path = tmp_path / "broken.toml"
    path.write_text(text + "\n" + base)  # before the first table: top level
    return path


@pytest.mark.parametrize("extra, key", [
    ("bogus = 1", "bogus"),
    ("solver = { x = 1 }", "solver"),
])
def test_unknown_top_level_key_is_named(tmp_path, extra, key):
    with pytest.raises(ScenarioError, match=rf"broken.toml: {key}: unknown key"):
        load_scenario(write(tmp_path, extra))


def test_unknown_key_in_a_table_is_named(tmp_path):
    path = tmp_path / "s.toml"
    text = (SCENARIO_DIR / "fig1.toml").read_text().replace("[disturbance]", "[disturbance]\nampl = 3.0")
    path.write_text(text)
    with pytest.raises(ScenarioError, match=r"s.toml: disturbance.ampl: unknown key"):
        load_scenario(path)


@pytest.mark.parametrize("override, message", [
    ({"duration": "long"}, r"duration: 'long' must be a number, not str"),
    ({"duration": -1.0}, r"duration: -1.0 is outside its range \[1e-05, 1e\+06\] s"),
    ({"plant.m": "heavy"}, r"plant.m: 'heavy' must be a number, not str"),
    ({"plant.mass": 3.0}, r"plant.mass: unknown key"),
    ({"plant.m": -3.0}, r"plant.m: -3.0 is outside its range \[0.01, 1e\+06\] kg"),
    ({"plant.y_start": 0.1}, r"plant.y_start: is set from the nominal trajectory"),
    ({"plant.friction_model": "Coulomb"}, r"plant.friction_model: must be one of LuGre, "
                                          r"Stribeck, Karnopp \(or their values 0 \(LuGre\)"),
    ({"plant.friction_model": 1.5}, r"plant.friction_model: must be 0 \(LuGre\), 1 \(Stribeck\) "
                                    r"or 2 \(Karnopp\), not 1.5"),
    ({"plant.solver": True}, r"plant.solver: must be 0 \(Dormand-Prince\) or 1 \(Rosenbrock\)"),
    ({"plant.solver": "Rosenbrock", "plant.friction_model": "Karnopp"},
     r"plant: plant parameter solver = 1 \(Rosenbrock\) does not locate"),
    ({"plant.z_start": 1e-3}, r"plant.z_start: is set from the nominal trajectory"),
    ({"rough_model.sigma_0": 1.0}, r"rough_model.sigma_0: unknown key"),
    ({"controller.mode": "clever"}, r"controller: .*mode"),
    ({"controller.gamma": "x"}, r"controller.gamma: must be a number"),
    ({"controller.no_such": 1}, r"controller.no_such: unknown key"),
    ({"noise.seed": 1.5}, r"noise.seed: must be an integer"),
    ({"noise.acceleration_std": -1.0}, r"noise.acceleration_std: -1.0 is outside its range"),
    ({"noise.pressure_std": -1.0}, r"noise.pressure_std: -1.0 is outside its range"),
    ({"noise.force_std": float("inf")}, r"noise.force_std: inf is outside its range"),
    ({"noise.position_resolution": "1 um"}, r"noise.position_resolution: must be a number"),
    ({"noise.seed": -1}, r"noise.seed: -1 is outside its range"),
    ({"noise.seed": 2 ** 64}, r"noise.seed: 184467\.\.\. \(20 digits\) is outside its range"),
    ({"controller.control_delay": -1}, r"controller.control_delay: -1 is outside its range"),
    ({"controller.control_delay": 1.5}, r"controller.control_delay: must be an integer"),
    ({"controller.pid_gains": [25.0, 0.02]}, r"controller: pid_gains = .* must be 3 numbers"),
    ({"controller.pid_gains": [25.0, 0.0, 0.03]}, r"controller: pid_gains: T_i = 0.0 must be positive"),
    ({"controller.pid_gains": [25.0, 0.02, -0.03]}, r"controller: pid_gains: T_d = -0.03 is outside its range"),
    ({"controller.feedforward_gains": [1.0, 200.0, 0.1]}, r"controller: feedforward_gains = .* must be 4"),
    ({"controller.feedforward_gains": [1.0, 200.0, 0.1, "x"]}, r"controller.feedforward_gains\[3\]: must be a number"),
    ({"controller.feedforward_gains": [1.0, -200.0, 0.1, 3e-6]}, r"controller.feedforward_gains\[1\]: -200.0 is outside its range"),
    ({"controller.lockup_threshold": 0.0}, r"controller.lockup_threshold: 0.0 is outside its range"),
    ({"controller.lockup_by_dummy": 1}, r"controller.lockup_by_dummy: must be true or false"),
    ({"figure.rows": ["tracking", "nonsense"]}, r"figure.rows: unknown row 'nonsense'"),
    ({"variables.y": 3}, r"variables.y: must be a string"),
    ({"variables.position": "x"}, r"variables.position: unknown plant variable"),
    ({"trajectory.kind": "zigzag"}, r"trajectory: .*zigzag"),
])
def test_bad_values_are_named(override, message):
    with pytest.raises(ScenarioError, match=r"fig1.toml: " + message):
        load_scenario("fig1", overrides=override)


@pytest.mark.parametrize("given, value", [("Karnopp", 2), (2, 2), (1.0, 1), ("LuGre", 0)])
def test_an_enumeration_parameter_is_given_by_item_name_or_value(given, value):
    """plant.friction_model takes an item's name and (as before it was an Enumeration) its
    value; the scenario holds the value, which the FMU takes (fmi2SetInteger)."""
    scenario = load_scenario("fig1", overrides={"plant.friction_model": given})
    assert scenario.plant["friction_model"] == value
    assert type(scenario.plant["friction_model"]) is int


def test_not_toml_and_missing_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("duration = = 3")
    with pytest.raises(ScenarioError, match="bad.toml: not valid TOML"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match="shipped scenarios: broecker, fig1, fig2, fig3, stiff_friction"):
        load_scenario("fig9")


def test_overrides_reach_the_scenario():
    scenario = load_scenario("fig1", overrides={"rough_model.m": 12.5, "controller.mode": "none"})
    assert scenario.rough_model_parameters()["m"] == 12.5
    assert scenario.controller.mode == "none"


def test_a_folder_named_like_a_scenario_does_not_hide_it(tmp_path, monkeypatch):
    (tmp_path / "fig1").mkdir()
    monkeypatch.chdir(tmp_path)
    assert load_scenario("fig1").name == "fig1"


# --- base = "...": a scenario that starts from another ------------------------------------------

def test_a_base_gives_every_key_the_file_does_not(tmp_path):
    path = tmp_path / "heavy.toml"
    path.write_text('base = "fig2"\n[plant]\nm = 70.0\n[controller]\ngamma = 1e-3\n')
    heavy, fig2 = load_scenario(path), load_scenario("fig2")
    assert heavy.name == "heavy" and heavy.plant == {"m": 70.0}
    assert heavy.controller.gamma == 1e-3
    # the tables the file gives merge key by key: the rest of [controller] is fig2's
    assert heavy.controller.poles == fig2.controller.poles and heavy.controller.mode == fig2.controller.mode
    assert heavy.rough_model == fig2.rough_model and heavy.duration == fig2.duration
    assert heavy.trajectory == fig2.trajectory and heavy.disturbance == fig2.disturbance


def test_a_base_of_a_base_and_a_base_by_path(tmp_path):
    (tmp_path / "middle.toml").write_text('base = "fig1"\nduration = 1.5\n[noise]\nseed = 7\n')
    (tmp_path / "sub").mkdir()
    top = tmp_path / "sub" / "top.toml"
    top.write_text('base = "../middle.toml"\n[noise]\nacceleration_std = 0.5\n')   # relative to its folder
    scenario = load_scenario(top)
    assert scenario.duration == 1.5 and scenario.noise.seed == 7 and scenario.noise.acceleration_std == 0.5
    assert scenario.controller == load_scenario("fig1").controller


def test_a_trajectory_of_another_kind_replaces_the_bases():
    raw = merge_tables({"trajectory": {"kind": "asymptotic", "y_start": 0.1, "y_end": 0.3,
                                       "time_constant": 0.25}, "duration": 3.0},
                       {"trajectory": {"kind": "periodic", "y_start": 0.1, "amplitude": 0.2,
                                       "frequency": 0.5}})
    assert raw["trajectory"] == {"kind": "periodic", "y_start": 0.1, "amplitude": 0.2, "frequency": 0.5}
    same_kind = merge_tables(raw, {"trajectory": {"frequency": 1.0}})
    assert same_kind["trajectory"]["frequency"] == 1.0 and same_kind["trajectory"]["amplitude"] == 0.2
    assert merge_tables({"figure": {"rows": ["U", "beta"]}}, {"figure": {"rows": ["U"]}}) == {"figure": {"rows": ["U"]}}


@pytest.mark.parametrize("files, message", [
    ({"a.toml": 'base = "b.toml"', "b.toml": 'base = "a.toml"'},
     r"b.toml: base: leads back to a file of the chain \(a.toml -> b.toml -> a.toml\)"),
    ({"a.toml": 'base = "a.toml"'}, r"a.toml: base: leads back to a file of the chain"),
    ({"a.toml": 'base = "fig9"'}, r"a.toml: base: no scenario file 'fig9' \(shipped scenarios: broecker"),
    ({"a.toml": 'base = "missing.toml"'}, r"a.toml: base: .*missing.toml: no such file"),
    ({"a.toml": "base = 2"}, r"a.toml: base: must be a string"),
    ({"a.toml": 'base = "b.toml"', "b.toml": "duration = = 1"}, r"a.toml: base: .*b.toml: not valid TOML"),
    ({"a.toml": 'base = "fig1"\n[plant]\nmass = 3.0'}, r"a.toml: plant.mass: unknown key"),
])
def test_a_bad_base_is_named(tmp_path, files, message):
    for name, text in files.items():
        (tmp_path / name).write_text(text + "\n")
    with pytest.raises(ScenarioError, match=message):
        load_scenario(tmp_path / "a.toml")


# --- KEY=VALUE of hydrocyl run --set -------------------------------------------------------------

@pytest.mark.parametrize("text, expected", [
    ("plant.m=70", ("plant.m", 70)),
    ("duration = 0.5", ("duration", 0.5)),
    ("controller.poles=[-20, -25.5, -30]", ("controller.poles", [-20, -25.5, -30])),
    ('controller.mode="fixed"', ("controller.mode", "fixed")),
    ("controller.mode=fixed", ("controller.mode", "fixed")),        # a bare word is a string
    ("noise.seed=3", ("noise.seed", 3)),
    ("figure.title=", None),
    ("duration", None),
    ("=3", None),
    ("plant..m=3", None),
    ("duration=5x", None),
    ("controller.poles=[1, 2", None),
    ("figure.rows=" + "[" * 20 + "]" * 20, None),          # deeper than MAX_TOML_DEPTH
    ("figure.rows=" + "[" * 5000 + "]" * 5000, None),      # deeper than tomllib's recursion
])
def test_settings_are_dotted_keys_and_toml_values(text, expected):
    if expected is None:
        with pytest.raises(ScenarioError, match=r"^--set "):
            parse_setting(text)
    else:
        assert parse_setting(text) == expected


def test_settings_are_checked_as_the_files_keys_are():
    scenario = load_scenario("fig2", overrides=dict(map(parse_setting, ["plant.m=70", "duration=0.5"])))
    assert scenario.plant == {"m": 70} and scenario.duration == 0.5
    assert scenario.overrides == {"plant.m": 70, "duration": 0.5}
    with pytest.raises(ScenarioError, match=r"fig2.toml: noise.seed: must be an integer, not float"):
        load_scenario("fig2", overrides=dict([parse_setting("noise.seed=1.5")]))
    with pytest.raises(ScenarioError, match=r"fig2.toml: override 'duration.x': 'duration' is not a table"):
        load_scenario("fig2", overrides={"duration.x": 1})
