"""The friction models of the FMU (the Enumeration friction_model: 0 LuGre, 1 static Stribeck, 2
Karnopp stick): each passes its validation cases against the reference plant; Karnopp's piston
really sticks (v held at exactly 0) and breaks away at the breakaway force, the event located, not
chattered through; a value outside 0, 1, 2, or one set as a Real, is refused; it is set by name or
value, kept in FMU states, and taken by fmpy as a start value."""
import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException

from hydrocyl.models.reference_plant import ReferencePlant
from hydrocyl.models.validation_cases import validation_cases
from hydrocyl.studies.validation import run_fmu, validate_case
from support import Plant, fmu_path

FRICTION_CASES = {case.name: case for case in validation_cases()
                  if "friction_model" in case.parameters}


@pytest.mark.parametrize("name", sorted(FRICTION_CASES))
def test_each_friction_model_case_passes_the_validation(name):
    entry = validate_case(fmu_path(), FRICTION_CASES[name])
    assert entry["passed"], {k: o["max_relative"] for k, o in entry["outputs"].items()}


def test_karnopp_piston_sticks_until_the_disturbance_exceeds_the_breakaway_force():
    case = FRICTION_CASES["karnopp_breakaway"]   # valve closed, F_d = 900 N/s * t, from rest
    p = ReferencePlant(case.parameters).parameters
    fmu = run_fmu(fmu_path(), case)
    moving = np.flatnonzero(fmu["v"] != 0.0)
    # fmu[...][k] is at the end of interval k, over which F_d[k] was held; the pressures
    # balance at rest, so the net force is the disturbance: the piston moves in the first
    # interval whose F_d exceeds F_C + F_S
    breakaway = p["F_C"] + p["F_S"]
    assert case.F_d[moving[0] - 1] <= breakaway < case.F_d[moving[0]]
    assert np.all(fmu["a"][:moving[0]] == 0.0)
    # while stuck the friction force holds the net force: here the disturbance
    stuck_before = slice(0, moving[0])
    np.testing.assert_allclose(-fmu["F_f"][stuck_before], case.F_d[stuck_before], atol=1e-6)
    # it sticks again later (the trapped oil takes the load), held at exactly v = 0
    restuck = np.flatnonzero(fmu["v"][moving[0]:] == 0.0)
    assert len(restuck) > 0


@pytest.mark.parametrize("name", ["karnopp_stick_slip", "karnopp_random"])
def test_karnopp_sticks_as_often_as_the_reference(name):
    """The FMU's stick episodes are the reference's (no chattering between them)."""
    case = FRICTION_CASES[name]
    reference = ReferencePlant(case.parameters).simulate(case.step_size, case.U, case.F_d)
    fmu = run_fmu(fmu_path(), case)

    def stick_starts(v):
        stuck = (np.asarray(v) == 0.0).astype(int)
        return int(np.count_nonzero(np.diff(stuck) == 1))

    assert stick_starts(fmu["v"]) == stick_starts(reference["v"][1:]) >= 2


def test_karnopp_stuck_friction_feeds_the_disturbance_through():
    """Sticking, F_f holds the net force: a new F_d shows in F_f at the same communication
    point (the direct feedthrough F_f <- F_d of the model description), and a stays 0."""
    plant = Plant().start({"friction_model": 2.0})
    plant.set(F_d=100.0)
    plant.step(0.01)
    before = dict(zip(("v", "a", "F_f"), plant.get("v", "a", "F_f")))
    plant.set(F_d=-200.0)
    after = dict(zip(("v", "a", "F_f"), plant.get("v", "a", "F_f")))
    assert before["v"] == after["v"] == 0.0 and before["a"] == after["a"] == 0.0
    assert before["F_f"] == pytest.approx(-100.0) and after["F_f"] == pytest.approx(200.0)
    plant.free()


@pytest.mark.parametrize("setter, code", [("setInteger", 3), ("setInteger", -1),
                                          ("setReal", 0.5), ("setReal", 2.0)])
def test_a_friction_model_outside_its_items_or_set_as_a_real_is_refused(setter, code):
    """friction_model is an Enumeration: fmi2SetInteger refuses a value that is no item's, and
    fmi2SetReal refuses it at all, naming the functions to use and the items."""
    plant = Plant()
    with pytest.raises(FMICallException):
        getattr(plant.fmu, setter)([plant.vr["friction_model"]], [code])
    text = plant.texts("logStatusError")[-1]
    assert "friction_model" in text and "0 (LuGre), 1 (Stribeck) or 2 (Karnopp)" in text
    if setter == "setReal":
        assert text.startswith("fmi2SetReal: friction_model is an Enumeration variable: use "
                               "fmi2GetInteger and fmi2SetInteger")
    plant.free()


def _karnopp_run(parameters: dict) -> list[list[float]]:
    """A valve sine that sticks Karnopp's piston now and then: the outputs at every 10 ms."""
    plant = Plant().start(parameters)
    rows = []
    for k in range(50):
        plant.set(U=0.02 * np.sin(2 * np.pi * 2.0 * k * 0.01), F_d=500.0)
        plant.step(0.01)
        rows.append(plant.get())
    plant.free()
    return rows


def test_the_friction_model_is_set_by_item_name_or_value_and_read_back():
    """The Python side sets the Enumeration by item name or value (fmi2SetInteger), and
    fmi2GetInteger reads the value back; Karnopp's run is not LuGre's."""
    by_name, by_value = _karnopp_run({"friction_model": "Karnopp"}), _karnopp_run(
        {"friction_model": 2})
    assert by_name == by_value != _karnopp_run({})
    plant = Plant().start({"friction_model": "Stribeck"})
    assert plant.fmu.getInteger([plant.vr["friction_model"], plant.vr["solver"]]) == [1, 0]
    plant.free()


def test_a_serialized_state_holds_the_friction_model():
    """An FMU state restored into an instance that runs LuGre brings Karnopp back with it (the
    discrete parameters are part of the serialization)."""
    karnopp = Plant().start({"friction_model": "Karnopp"})
    karnopp.set(U=0.01, F_d=500.0)
    karnopp.step(0.05)
    blob = karnopp.fmu.serializeFMUstate(karnopp.fmu.getFMUstate())
    lugre = Plant().start()
    lugre.fmu.setFMUstate(lugre.fmu.deSerializeFMUstate(blob))
    lugre.time = karnopp.time
    assert lugre.fmu.getInteger([lugre.vr["friction_model"]]) == [2]
    for plant in (karnopp, lugre):
        plant.set(U=-0.02, F_d=900.0)
        plant.step(0.05)
    assert lugre.get() == karnopp.get()
    karnopp.free()
    lugre.free()


def test_fmpy_simulate_takes_the_friction_model_as_a_start_value():
    """fmpy's simulate_fmu sets an Enumeration's start value by its value (fmi2SetInteger)."""
    signals = np.array([(0.0, 0.02, 500.0), (1.0, -0.02, 500.0)],
                       dtype=[("time", float), ("U", float), ("F_d", float)])
    runs = [simulate_fmu(str(fmu_path()), stop_time=0.3, output_interval=0.01, input=signals,
                         start_values=start, output=["F_f"])["F_f"]
            for start in ({"friction_model": 2}, {})]
    assert not np.array_equal(*runs)
    # Karnopp's, as stepped here: from the first step on (at t = 0 fmpy reads F_f after setting
    # F_d, which the stuck piston feeds through), to 1e-9 N (fmpy's clock sums its steps, so its
    # valve ramp differs from the one at k * 10 ms in the last bits)
    np.testing.assert_allclose(runs[0][1:], np.array([row[6] for row in _simulated(signals)])[1:],
                               rtol=0, atol=1e-9)


def _simulated(signals) -> list[list[float]]:
    """The same run stepped here: co-simulation at 10 ms with the inputs of each step's start."""
    plant = Plant().start({"friction_model": 2})
    rows = [plant.get()]
    for k in range(30):
        t = k * 0.01
        plant.set(U=float(np.interp(t, signals["time"], signals["U"])), F_d=500.0)
        plant.step(0.01)
        rows.append(plant.get())
    plant.free()
    return rows
