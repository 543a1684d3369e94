"""The FMU seen from an importer: ModelStructure, fmpy simulate with an input file, independent
instances, logging through the declared categories only when logging is on."""
from __future__ import annotations

import csv
from ctypes import c_char_p
import subprocess
import sys

import numpy as np
import pytest
from fmpy import simulate_fmu

from hydrocyl.models.parameters import default_parameters, plant_variables
from support import OUTPUTS, WARNING, Plant, fmu_path, model_description

KNOWNS = [v.name for v in plant_variables() if v.causality in ("input", "parameter")]
# each discrete parameter's values besides its default (every friction model, both solvers)
OTHER_VALUES = {v.name: [value for _, value in v.items if value != v.start]
                for v in plant_variables() if v.type == "Enumeration"}
# a start away from rest, so that every term of the equations is non-zero
MOVING_START = {"y_start": 0.2, "v_start": 0.05, "z_start": 0.01, "p_A_start": 5e6,
                "p_B_start": 3e6}
MOVING_INPUTS = {"U": 0.3, "F_d": 400.0}


def _perturbed(name: str, value: float) -> float:
    return value * 1.1 + (0.01 if name != "p_r" else 1.0)


def _dependencies(unknowns) -> dict[str, set[str]]:
    return {u.variable.name: {v.name for v in u.dependencies} for u in unknowns}


def _initial_outputs(values: dict[str, float]) -> list[float]:
    plant = Plant()
    plant.fmu.setupExperiment()
    plant.fmu.enterInitializationMode()
    plant.set(**values)
    outputs = plant.get()
    plant.free()
    return outputs


def test_initial_unknowns_depend_on_exactly_the_listed_knowns_at_most():
    declared = _dependencies(model_description().initialUnknowns)
    base = MOVING_START | MOVING_INPUTS
    reference = _initial_outputs(base)
    defaults = default_parameters() | {"U": 0.0, "F_d": 0.0} | base
    for known in KNOWNS:
        for value in OTHER_VALUES.get(known, [_perturbed(known, defaults[known])]):
            changed = _initial_outputs(base | {known: value})
            for name, before, after in zip(OUTPUTS, reference, changed):
                if known not in declared[name]:
                    assert after == before, f"{name} changes with {known} but does not list it"
    # and the lists are not empty claims: every output reacts to its own start value or inputs
    assert declared["y"] == {"y_start"} and declared["p_B"] == {"p_B_start"}
    assert "U" in declared["jerk"] and "F_d" in declared["a"]
    assert "friction_model" in declared["F_f"]   # (the probe visits every friction model)


def test_outputs_list_their_direct_feedthrough():
    # (the lists name the states too, known in model exchange; the inputs are what co-simulation
    # sees act at once)
    inputs = {"U", "F_d"}
    declared = {name: names & inputs
                for name, names in _dependencies(model_description().outputs).items()}
    assert declared["a"] == {"F_d"} and declared["jerk"] == {"U", "F_d"}
    plant = Plant().start(MOVING_START)
    plant.set(**MOVING_INPUTS)
    plant.step(0.01)
    before = dict(zip(OUTPUTS, plant.get()))
    for name, value in (("U", -0.2), ("F_d", -300.0)):
        plant.set(**{name: value})
        after = dict(zip(OUTPUTS, plant.get()))
        for output in OUTPUTS:
            if name not in declared[output]:
                assert after[output] == before[output]
            elif (output, name) != ("F_f", "F_d"):   # F_f sees F_d only in Karnopp's stick,
                assert after[output] != before[output]  # tests/fmu/test_friction_models.py
        before = after
    plant.free()


def test_fmpy_simulate_runs_open_loop_with_an_input_file(tmp_path):
    inputs = tmp_path / "inputs.csv"
    with open(inputs, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["time", "U", "F_d"])
        # valve closed until 0.5 s, then a step to 0.3; the repeated time makes it a step
        writer.writerows([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.3, 0.0], [2.0, 0.3, 0.0]])
    output = tmp_path / "out.csv"
    result = subprocess.run([sys.executable, "-m", "fmpy.cli", "simulate", str(fmu_path()),
                             "--input-file", str(inputs), "--output-file", str(output),
                             "--output-interval", "0.01"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    data = np.genfromtxt(output, delimiter=",", names=True)
    assert set(OUTPUTS) <= set(data.dtype.names)
    assert data["time"][-1] == pytest.approx(2.0)
    y_start = default_parameters()["y_start"]
    closed = data["time"] <= 0.49
    # static start, valve closed: nothing moves, exactly
    assert np.all(data["y"][closed] == y_start) and np.all(data["v"][closed] == 0.0)
    assert data["y"][-1] > y_start + 0.05 and np.all(np.isfinite(data["jerk"]))

    # the same through the API, with a structured input array
    signals = np.array([(0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.5, 0.3, 0.0), (2.0, 0.3, 0.0)],
                       dtype=[("time", float), ("U", float), ("F_d", float)])
    api = simulate_fmu(str(fmu_path()), input=signals, output_interval=0.01)
    assert api["y"][-1] == pytest.approx(data["y"][-1], rel=1e-9)


def _run(parameters, inputs, steps, plant=None):
    plant = plant or Plant().start(parameters)
    rows = []
    for k in range(steps):
        plant.set(**inputs(k))
        plant.step(1e-3)
        rows.append(plant.get())
    return rows


def test_two_instances_in_one_process_are_independent():
    stiff = {"E_oil": 1.8e9, "sigma_0": 1e6, "sigma_1": 100.0}

    def inputs_a(k):
        return {"U": 0.5 * np.sin(0.01 * k), "F_d": 500.0}

    def inputs_b(k):
        return {"U": -0.3, "F_d": 100.0 * np.cos(0.02 * k)}

    alone_a, alone_b = _run({}, inputs_a, 300), _run(stiff, inputs_b, 300)
    a, b = Plant(instance_name="a").start(), Plant(instance_name="b").start(stiff)
    together_a, together_b = [], []
    for k in range(300):
        together_a += _run(None, lambda _: inputs_a(k), 1, plant=a)
        together_b += _run(None, lambda _: inputs_b(k), 1, plant=b)
    a.free()
    b.free()
    assert together_a == alone_a and together_b == alone_b
    assert alone_a != alone_b


def _cavitating_run(plant: Plant) -> list[int]:
    """E_oil = 1.8e9, valve fully open from rest: p_A drops below 0 Pa once, early on."""
    plant.start({"E_oil": 1.8e9})
    plant.set(U=1.0)
    return [plant.step(1e-3) for _ in range(50)]


def test_cavitation_is_warned_once_per_excursion_in_its_category():
    plant = Plant()
    statuses = _cavitating_run(plant)
    warnings = plant.texts("logStatusWarning")
    assert statuses.count(WARNING) == 1 and len(warnings) == 1
    assert "p_A" in warnings[0] and "cavitation" in warnings[0]
    assert plant.get("p_A")[0] > 0.0  # the excursion is over by 50 ms
    plant.free()


def test_nothing_is_logged_when_logging_is_off():
    plant = Plant(logging_on=False)
    assert WARNING in _cavitating_run(plant)
    plant.fmu.terminate()
    with pytest.raises(Exception):
        plant.fmu.doStep(0.05, 1e-3)  # an error (terminated) with logging off: still silent
    assert plant.messages == []
    plant.free()


def test_only_enabled_categories_are_logged():
    plant = Plant()
    plant.fmu.setDebugLogging(True, ["logStatusError"])
    _cavitating_run(plant)
    plant.fmu.terminate()
    assert plant.messages == []  # the warning and the termination event are not enabled
    with pytest.raises(Exception):
        plant.fmu.doStep(0.05, 1e-3)
    assert [cat for _, cat, _ in plant.messages] == ["logStatusError"]
    plant.free()

    plant = Plant()
    plant.fmu.setDebugLogging(True, ["logAll"])
    _cavitating_run(plant)
    plant.fmu.terminate()
    categories = {cat for _, cat, _ in plant.messages}
    assert categories == {"logEvents", "logStatusWarning"}
    assert "right-hand-side evaluations" in plant.texts("logEvents")[-1]
    plant.free()


def test_unknown_log_category_is_a_warning():
    plant = Plant()
    status = plant.fmu.fmi2SetDebugLogging(plant.fmu.component, 1, 2,
                                           _strings(["noSuchCategory", "logStatusWarning"]))
    assert status == WARNING
    assert "noSuchCategory" in plant.texts("logStatusWarning")[0]
    plant.start()  # the instance is still usable
    plant.free()


def _strings(names):
    return (c_char_p * len(names))(*(name.encode() for name in names))
