"""Speed changes nothing else: the closed loop gives the numbers it gave before it was optimised.

tests/cosim/data/loop_reference.npz was recorded by the loop as it stood before the speed work (commit
6cfdb1b), for the paper's three scenarios and stiff_friction in every mode, noise-free and noisy
(24 runs); its 12 noisy runs were recorded afresh when the shared sensor-noise generator
(hydrocyl.control.noise) replaced numpy's, its noise-free runs kept. Per run and column of RunResult.data it holds 16 evenly spaced samples and the mean,
RMS, minimum and maximum over the whole run, and one SHA-256 digest of every column's bytes.

Two checks:
- Identical. Where the platform's numerics match the recording (the plant FMU gives the same
  outputs bit for bit for a fixed input sequence, numpy the same nominal and disturbance arrays,
  same Python minor version and C library: Python 3.12 made sum() of floats compensated, the C
  library provides pow and gamma), the digest of every run must match: the loop reproduces the
  reference bit for bit. Elsewhere this check is skipped, saying why.
- Close. Everywhere, every sample and statistic must agree within 1e-9 of the column's largest
  magnitude in the reference. Why that tolerance: moving the whole nominal trajectory by one
  unit in the last place (what a different libm or vectorised numpy exp/sin does) moves every
  column of every run by at most 1.2e-11 of its largest magnitude (measured on the recording
  machine), so 1e-9 leaves a margin of about 100 for rounding differences, while a change of the
  loop itself (a step out of place, another sign branch, a changed gain) moves the numbers by
  many orders more.

After a deliberate change to the plant, the scenarios or the controller, record a new reference
with ``.venv/bin/python tests/cosim/test_loop_equivalence.py --write`` and say so in the commit;
after a change of the sensor noise alone, ``--write-noisy`` records the noisy runs afresh and
keeps the noise-free ones (the sensor-noise generator of hydrocyl.control.noise replaced numpy's
that way).

numpy's vectorised sin and exp take other code paths on other CPUs (AVX-512 or AVX2), which give
nominal and disturbance arrays that differ in the last bits. The reference was recorded on a
machine of one kind; for each run whose arrays differ on a machine of the other kind (9 of the 24:
the noise-free runs of fig1, fig2 and stiff_friction), ``--write-alternative`` records on such
a machine, with the same fingerprint, a second pair of input and run digests beside the first.
Those of this file were recorded at commit fbb8e9b on a machine whose numpy found the X86_V3
(AVX2) extensions but not X86_V4, after the close check had passed there for every run: they pin
the loop as it then was on that kind of machine, as the first pair pins it on the other.
"""
import hashlib
import math
import multiprocessing
import os
import platform
import shutil
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from hydrocyl.cli import bench_loop
from hydrocyl.cosim import master, plant
from hydrocyl.control.controller import Controller, ControllerSettings
from hydrocyl.control.fractional import AdaptiveOrder, fractional_value, newest_from_fractional_value
from hydrocyl.cosim.master import simulate
from hydrocyl.paths import DEFAULT_FMU
from hydrocyl.control.pid import desired_jerk
from hydrocyl.cosim.plant import OUTPUTS, FmuPlant, PlantError
from hydrocyl.control.rough_model import RoughModel
from hydrocyl.cosim.scenario import load_scenario
from hydrocyl.control.symplectic import deformation_distance_1d, deformed_input_1d

REFERENCE = Path(__file__).with_name("data") / "loop_reference.npz"
SCENARIOS = ("fig1", "fig2", "fig3", "stiff_friction")
MODES = ("none", "fixed", "varying")
RUNS = [(name, mode, noisy) for name in SCENARIOS for mode in MODES for noisy in (False, True)]
SAMPLES = 16
TOLERANCE = 1e-9
# Computed before the loop starts (numpy's exp, sin, cos): they reveal the platform's numerics.
INPUT_COLUMNS = ("time", "y_nom", "v_nom", "a_nom", "jerk_nom", "F_d")

pytestmark = pytest.mark.skipif(not DEFAULT_FMU.exists(), reason="the FMU is built by ci/setup.sh")


def run_key(name: str, mode: str, noisy: bool) -> str:
    return f"{name}/{mode}/{'noisy' if noisy else 'quiet'}"


def digest(data: dict, columns) -> str:
    h = hashlib.sha256()
    for column in columns:
        h.update(column.encode())
        h.update(np.ascontiguousarray(data[column], dtype="<f8").tobytes())
    return h.hexdigest()


def summary(data: dict) -> np.ndarray:
    """One row per column: the samples, then mean, RMS, min, max over the run."""
    steps = len(data["time"])
    rows = np.linspace(0, steps - 1, SAMPLES).round().astype(int)
    return np.array([np.concatenate([values[rows], [np.mean(values), np.sqrt(np.mean(values ** 2)),
                                                    np.min(values), np.max(values)]])
                     for values in data.values()])


def scales(data: dict) -> np.ndarray:
    """Each column's largest magnitude over the run."""
    return np.array([np.max(np.abs(values)) for values in data.values()])


def platform_fingerprint() -> str:
    """The plant's outputs for a fixed input sequence (how this FMU build computes, not its
    bytes: a change of its FMI glue leaves the numbers alone), the Python minor version and the
    C library."""
    h = hashlib.sha256()
    scenario = load_scenario("fig2")
    with FmuPlant(DEFAULT_FMU, scenario.plant_overrides(), scenario.variables) as probe:
        for k in range(500):
            t = k * 1e-3
            probe.set_inputs(0.3 * math.sin(6.0 * math.pi * t), 500.0 + 200.0 * math.sin(4.0 * math.pi * t))
            h.update(bytes(probe.outputs()))
            probe.step(t, 1e-3)
    h.update(f"{sys.version_info[:2]} {platform.machine()} {platform.libc_ver()}".encode())
    return h.hexdigest()


def recorded(name: str, mode: str, noisy: bool) -> dict[str, np.ndarray]:
    """The reference's entries of one run, as the loop gives them now."""
    result = simulate(load_scenario(name), mode=mode, noisy=noisy)
    assert result.status == "completed", result.message
    key = run_key(name, mode, noisy)
    return {key + "/digest": np.array(digest(result.data, result.data)),
            key + "/inputs": np.array(digest(result.data, INPUT_COLUMNS)),
            key + "/columns": np.array(list(result.data)),
            key + "/summary": summary(result.data),
            key + "/scale": scales(result.data)}


def record() -> dict[str, np.ndarray]:
    arrays = {"fingerprint": np.array(platform_fingerprint())}
    for run in RUNS:
        arrays |= recorded(*run)
    return arrays


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as stored:
        return {k: stored[k] for k in stored.files}


@pytest.fixture(scope="module")
def fingerprint():
    return platform_fingerprint()


@pytest.fixture(scope="module")
def runs():
    return {run_key(*run): simulate(load_scenario(run[0]), mode=run[1], noisy=run[2]) for run in RUNS}


@pytest.mark.parametrize("run", RUNS, ids=[run_key(*r) for r in RUNS])
def test_the_loop_gives_the_reference_numbers(reference, runs, run):
    key = run_key(*run)
    result = runs[key]
    assert result.status == "completed", result.message
    assert list(result.data) == list(reference[key + "/columns"])
    gaps = np.abs(summary(result.data) - reference[key + "/summary"])
    bounds = TOLERANCE * reference[key + "/scale"]
    for column, gap, bound in zip(result.data, gaps, bounds):
        assert np.all(gap <= bound), (f"{key} {column}: off by {gap.max():.3g} (allowed {bound:.3g}) "
                                      f"at summary entries {np.nonzero(gap > bound)[0]}")


@pytest.mark.parametrize("run", RUNS, ids=[run_key(*r) for r in RUNS])
def test_the_loop_is_identical_where_the_numerics_match(reference, runs, fingerprint, run):
    key = run_key(*run)
    result = runs[key]
    if str(reference["fingerprint"]) != fingerprint:
        pytest.skip("the plant FMU's numbers, the Python minor version or the C library differ "
                    "from the recording")
    recordings = {str(reference[key + "/inputs"]): str(reference[key + "/digest"])}
    if key + "/alternative_inputs" in reference:
        recordings[str(reference[key + "/alternative_inputs"])] = str(reference[key + "/alternative_digest"])
    inputs = digest(result.data, INPUT_COLUMNS)
    if inputs not in recordings:
        pytest.skip("numpy's nominal or disturbance arrays differ in the last bits from the recordings")
    assert digest(result.data, result.data) == recordings[inputs]


def test_bare_stepping_of_the_bench_is_the_plant_work_of_the_loop(monkeypatch):
    """hydrocyl bench loop's floor replays a run's inputs: the plant must pass through the same
    states, bit for bit, or the ratio would compare different solver work."""
    scenario = load_scenario("fig2", overrides={"duration": 0.5})
    run = simulate(scenario, mode="varying", noisy=True)
    seen = []

    class RecordingPlant(bench_loop.FmuPlant):
        def outputs(self):
            values = super().outputs()
            seen.append(list(values))
            return values

    monkeypatch.setattr(bench_loop, "FmuPlant", RecordingPlant)
    bench_loop.bare_stepping(scenario, run.data["U"].tolist(), run.data["F_d"].tolist(), DEFAULT_FMU)
    assert np.array_equal(np.array(seen), np.column_stack([run.data[name] for name in OUTPUTS]))


def extracted_directory(fmu: str) -> str:
    return str(plant.unpacked(Path(fmu)).directory)


def test_a_worker_process_removes_what_it_extracted(tmp_path):
    fmu = tmp_path / "worker.fmu"
    shutil.copy(DEFAULT_FMU, fmu)
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork")) as pool:
        directory = Path(pool.submit(extracted_directory, str(fmu)).result())
    assert directory.is_absolute() and not directory.exists()
    assert plant.unpacked(DEFAULT_FMU).directory.exists()  # the parent's own stays


def test_a_failed_read_keeps_the_steps_before_and_a_row_of_nan(monkeypatch):
    scenario = load_scenario("fig1", overrides={"duration": 0.2})
    complete = simulate(scenario, mode="varying", noisy=True)
    real_outputs = master.FmuPlant.outputs
    calls = []

    def failing_outputs(self):
        calls.append(None)
        if len(calls) > 100:
            raise PlantError("fmi2GetReal returned ERROR (test)")
        return real_outputs(self)

    monkeypatch.setattr(master.FmuPlant, "outputs", failing_outputs)
    failed = simulate(scenario, mode="varying", noisy=True)
    assert failed.status == "failed" and failed.steps == 101
    for name in failed.columns:
        assert np.array_equal(failed.data[name][:100], complete.data[name][:100]), name
    assert all(np.isnan(failed.data[name][100]) for name in OUTPUTS + Controller.SIGNALS)
    assert failed.data["time"][100] == complete.data["time"][100]


def test_the_controllers_varying_step_is_eq_17_by_the_general_functions_bit_for_bit():
    """The step writes eq. 17's sums out in place and skips them at beta = 1; here the same
    step through pid.desired_jerk, fractional_value and newest_from_fractional_value."""
    settings = ControllerSettings(mode="varying")
    rough = RoughModel({"m": 60.0, "E_oil": 1.44e7})
    controller = Controller(settings, rough)
    count, dummy, delta = settings.memory_steps, settings.dummy, settings.delta
    order = AdaptiveOrder(settings.A, settings.gamma, delta, count)
    desired_h, observed_h, commanded_h = [0.0] * count, [0.0] * count, [0.0] * count
    rng = np.random.default_rng(4)
    previous_a, betas = None, set()
    for k in range(2000):
        y, v = 0.25 + 1e-3 * rng.standard_normal(), 0.05 * rng.standard_normal()
        # stretches of rising acceleration (one jerk sign, beta = 1) between noisy ones
        a = 0.01 * k + (0.0 if k % 200 < 60 else rng.standard_normal())
        p_A, p_B = rng.uniform(1.5e6, 3e6), rng.uniform(3e6, 5e6)
        y_nom, v_nom, a_nom, jerk_nom = 0.25, 0.0, 0.0, 20.0 * rng.standard_normal()
        U = controller.step(y, v, a, p_A, p_B, y_nom, v_nom, a_nom, jerk_nom)

        desired = desired_jerk(jerk_nom, y - y_nom, v - v_nom, a - a_nom, controller.gains)
        observed = 0.0 if previous_a is None else (a - previous_a) / delta
        previous_a = a
        weights = order.update(observed)
        desired_h, observed_h = [desired] + desired_h[:-1], [observed] + observed_h[:-1]
        x_d = fractional_value(weights.weights, desired_h)
        x_f = fractional_value(weights.weights, observed_h)
        scale = dummy * weights.total
        deformed = deformed_input_1d(x_d, x_f, fractional_value(weights.weights, commanded_h), scale)
        commanded = newest_from_fractional_value(deformed, weights.weights, commanded_h)
        U_expected, delivered = rough.valve_signal_and_jerk(commanded, y, v, p_A, p_B)
        commanded_h = [delivered] + commanded_h[:-1]
        assert controller.signals == (desired, observed, commanded, weights.beta,
                                      deformation_distance_1d(x_d, x_f, scale), U_expected), k
        assert U == U_expected
        betas.add(weights.beta)
    assert 1.0 in betas and len(betas) > 3


def valve_signal_and_jerk_by_the_general_methods(model: RoughModel, jerk, y, v, p_A, p_B):
    """RoughModel.valve_signal_and_jerk as it read before its helpers were written out in place."""
    V_A, V_B = model.chamber_volumes(y)
    E = model.E_oil
    need = model.m * jerk / model.A_A + E * model.A_A * v * (1.0 / V_A + 1.0 / (model.phi ** 2 * V_B))
    if not math.isfinite(need):
        return math.nan, math.nan
    scale = E * model.valve_gain
    a1, a2 = model.orifice_roots(True, p_A, p_B)
    gain_positive = scale * (a1 / V_A + a2 / (model.phi * V_B))
    a1, a2 = model.orifice_roots(False, p_A, p_B)
    gain_negative = scale * (a1 / V_A + a2 / (model.phi * V_B))
    U_positive = need / gain_positive if gain_positive != 0.0 else math.nan
    U_negative = need / gain_negative if gain_negative != 0.0 else math.nan
    positive_ok, negative_ok = U_positive >= 0.0, U_negative < 0.0
    if positive_ok and negative_ok:
        U = U_positive if U_positive <= -U_negative else U_negative
    elif positive_ok or negative_ok:
        U = U_positive if positive_ok else U_negative
    elif math.isnan(gain_positive) or math.isnan(gain_negative):
        return math.nan, math.nan
    else:
        U = 0.0
    if positive_ok or negative_ok:
        if -model.U_max <= U <= model.U_max:
            return U, jerk
        U = model.U_max if U > 0.0 else -model.U_max
    return U, model.jerk_of(U, y, v, p_A, p_B)


def test_the_rough_models_step_path_is_its_general_methods_bit_for_bit():
    model = RoughModel({"m": 60.0, "E_oil": 1.44e7})
    rng = np.random.default_rng(8)
    p_0, p_r = model.p_0, model.p_r
    # pressures within [p_r, p_0] and beyond (cavitation, spikes), jerks up to saturation
    for _ in range(20000):
        y = rng.uniform(0.0, model.H)
        v = rng.choice([0.0, rng.normal(0.0, 0.3)])
        p_A, p_B = rng.uniform(p_r - 0.2 * p_0, 1.2 * p_0, 2)
        jerk = rng.choice([0.0, rng.normal(0.0, 50.0), rng.normal(0.0, 1e4)])
        state = (float(jerk), float(y), float(v), float(p_A), float(p_B))
        assert model.valve_signal_and_jerk(*state) == valve_signal_and_jerk_by_the_general_methods(model, *state)


def test_an_fmu_is_extracted_once_per_version_and_removed_at_exit(tmp_path):
    fmu = tmp_path / "plant.fmu"
    shutil.copy(DEFAULT_FMU, fmu)
    first = plant.unpacked(fmu)
    assert plant.unpacked(fmu) is first and (first.directory / "modelDescription.xml").exists()
    os.utime(fmu, ns=(fmu.stat().st_atime_ns, fmu.stat().st_mtime_ns + 10 ** 9))  # "rebuilt"
    assert plant.unpacked(fmu).directory != first.directory
    script = ("import sys; from pathlib import Path; from hydrocyl.cosim.master import simulate; "
              "from hydrocyl.cosim.plant import unpacked; from hydrocyl.cosim.scenario import load_scenario; "
              "simulate(load_scenario('fig1', overrides={'duration': 0.01}), fmu=Path(sys.argv[1])); "
              "print(unpacked(Path(sys.argv[1])).directory)")
    child = subprocess.run([sys.executable, "-c", script, str(fmu)], capture_output=True, text=True,
                           check=True)
    directory = Path(child.stdout.strip())
    assert directory.is_absolute() and directory != first.directory and not directory.exists()


def record_noisy(stored: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The stored reference with its noisy runs recorded afresh (after a deliberate change of the
    sensor noise alone), its noise-free runs and fingerprint as they were: only on the machine
    the reference was recorded on (same fingerprint), so the file stays one machine's numbers."""
    if str(stored["fingerprint"]) != platform_fingerprint():
        sys.exit("this machine's numerics differ from the recording's: record the whole reference (--write)")
    fresh = dict(stored)
    for run in RUNS:
        if run[2]:
            fresh |= recorded(*run)
    return fresh


def record_alternative(stored: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The stored reference with a second pair of input and run digests for each run whose
    nominal or disturbance arrays differ here from the recording's (numpy's other SIMD code
    paths), on a machine of the same fingerprint only."""
    if str(stored["fingerprint"]) != platform_fingerprint():
        sys.exit("this machine's numerics differ from the recording's: record the whole reference (--write)")
    fresh = dict(stored)
    for run in RUNS:
        key = run_key(*run)
        entries = recorded(*run)
        if str(entries[key + "/inputs"]) != str(stored[key + "/inputs"]):
            fresh[key + "/alternative_inputs"] = entries[key + "/inputs"]
            fresh[key + "/alternative_digest"] = entries[key + "/digest"]
            print(f"{key}: an alternative recorded")
    return fresh


if __name__ == "__main__":
    writers = {"--write-noisy": record_noisy, "--write-alternative": record_alternative}
    if sys.argv[1:] not in (["--write"], *([w] for w in writers)):
        sys.exit(f"usage: {sys.argv[0]} --write | --write-noisy | --write-alternative   (records "
                 f"{REFERENCE} from the loop as it is now: every run, the noisy runs only, or the "
                 "digests of the runs whose inputs differ here)")
    REFERENCE.parent.mkdir(exist_ok=True)
    if sys.argv[1] == "--write":
        arrays = record()
    else:
        with np.load(REFERENCE) as stored:
            arrays = writers[sys.argv[1]]({k: stored[k] for k in stored.files})
    np.savez_compressed(REFERENCE, **arrays)
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size} bytes)")
