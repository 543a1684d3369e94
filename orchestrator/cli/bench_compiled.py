"""``hydrocyl bench compiled``: the closed loop stepped entirely in C against the Python master,
side by side in one run.

The C driver tests/c/closed_loop.c runs the scenario's SSP (hydrocyl export-ssp: its FMUs and
their bound parameters): it dlopens the binaries of the plant, controller and scenario-signals
FMUs and steps them in the master loop's order (Gauss-Seidel, delay 0); the Python master is
``hydrocyl run``'s loop with the Python controller. Both are timed over the stepping alone
(after set-up; the Python master's ``ClosedLoop.stepping_seconds``). One measurement is
``runs`` whole closed-loop runs of the scenario one after the other on each side (each run sets
up its FMUs afresh; their stepping times summed), so that a short scenario is not timed from a
few milliseconds; the repetitions of the measurement are interleaved over the modes and the
fastest of each side kept. The driver's last run's positions are compared with the Python
master's: bit for bit in the modes none and fixed (the controller FMU's validation,
docs/controller-fmu.md), in the varying mode within the rounding of eq. 17's Gamma function.
"""
from __future__ import annotations

import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Sequence
from pathlib import Path

import fmpy
import numpy as np
from fmpy.ssp.ssd import read_ssd
from tqdm import tqdm

from hydrocyl.cli.bench import positive_int
from hydrocyl.control.controller import ADAPTIVE_MODES
from hydrocyl.cosim.controller_fmu import INPUTS as CONTROLLER_INPUTS
from hydrocyl.cosim.master import ClosedLoop
from hydrocyl.cosim.scenario import NOISE_CASES, load_scenario
from hydrocyl.cosim.ssp import COMPONENTS, export_ssp
from hydrocyl.errors import UserError
from hydrocyl.fmu.build import FMI_HEADERS
from hydrocyl.paths import CHECKOUT

DRIVER = CHECKOUT / "tests" / "c" / "closed_loop.c" if CHECKOUT else None
# how the plan marks a parameter's type: set by fmi2SetReal or fmi2SetInteger (an Enumeration's
# item value, as export-ssp binds it)
PLAN_TYPES = {"Real": "R", "Integer": "I"}
# the value references the driver takes, in its order (see the driver's usage)
CONNECTORS = {"scenario": ("y_nom", "v_nom", "a_nom", "jerk_nom", "F_d"),
              "plant": ("U", "F_d", "y", "v", "a", "jerk", "p_A", "p_B"),
              "controller": CONTROLLER_INPUTS + ("U",)}


def write_plan(scenario, noisy: bool, folder: Path) -> Path:
    """The driver's plan in ``folder``, from the scenario's SSP (hydrocyl export-ssp, written
    and unpacked there): the steps, each component's binary, GUID and bound parameters, the
    connections. So the C loop runs what the SSP holds."""
    ssp = export_ssp(scenario, noisy, folder / "loop.ssp")
    bound = {name: {p.name: (p.type, p.value) for p in values.parameters}
             for name, values in _bindings(ssp)}
    steps = round(scenario.duration / scenario.controller.delta)
    lines = [f"{steps} {scenario.controller.delta!r}"]
    references = []
    with zipfile.ZipFile(ssp) as archive:
        archive.extractall(folder / "ssp")
    for component in ("scenario", "plant", "controller"):
        fmu = folder / "ssp" / "resources" / f"{COMPONENTS[component][0]}.fmu"
        description = fmpy.read_model_description(str(fmu))
        unzipped = Path(fmpy.extract(str(fmu), unzipdir=str(folder / component)))
        vr = {v.name: v.valueReference for v in description.modelVariables}
        binary = unzipped / "binaries" / "linux64" / f"{description.coSimulation.modelIdentifier}.so"
        lines.append(f"{binary} {description.guid} {len(bound[component])}")
        lines += [f"{PLAN_TYPES[kind]} {vr[name]} {value}"
                  for name, (kind, value) in bound[component].items()]
        references.append(" ".join(str(vr[name]) for name in CONNECTORS[component]))
    plan = folder / "plan.txt"
    plan.write_text("\n".join(lines + references) + "\n")
    return plan


def _bindings(ssp: Path):
    """(component, its parameter set) of each inline parameter binding of the SSD."""
    for component in read_ssd(str(ssp)).system.elements:
        for binding in component.parameterBindings:
            for values in binding.parameterValues:
                yield component.name, values


def bench_compiled(name: str, modes: Sequence[str], noise: str, repeats: int,
                   runs: int) -> list[dict]:
    """One report per mode of ``modes``: steps, fastest measurements of either side (seconds of
    ``runs`` whole runs' stepping), the largest position difference."""
    if DRIVER is None:
        raise UserError("bench compiled compiles tests/c/closed_loop.c of a checkout; this is an "
                        "installed package")
    compiler = shutil.which("gcc")
    if compiler is None:
        raise UserError("gcc not found: bench compiled compiles its C driver")
    scenarios = {mode: load_scenario(name).with_mode(mode).with_noise_case(noise) for mode in modes}
    noisy = noise != "none"
    compiled = {mode: [] for mode in modes}
    python = {mode: [] for mode in modes}
    difference, steps = {}, {}
    with tempfile.TemporaryDirectory(prefix="hydrocyl-compiled-") as temporary:
        folder = Path(temporary)
        driver = folder / "closed_loop"
        subprocess.run([compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror",
                        f"-I{FMI_HEADERS}", str(DRIVER), "-o", str(driver), "-ldl"], check=True)
        plans = {}
        for mode in modes:
            (folder / mode).mkdir()
            plans[mode] = write_plan(scenarios[mode], noisy, folder / mode)
        with tqdm(total=repeats * len(modes), desc="bench compiled", unit="measurement",
                  disable=None, leave=False) as bar:
            for _ in range(repeats):
                for mode in modes:
                    compiled[mode].append(_compiled_seconds(driver, plans[mode], runs))
                    seconds, run = _python_seconds(scenarios[mode], noisy, runs)
                    python[mode].append(seconds)
                    y = np.loadtxt(folder / mode / "y.csv", delimiter=",", skiprows=1)[:, 0]
                    difference[mode] = float(np.max(np.abs(y - run.data["y"])))
                    steps[mode] = len(y)
                    bar.update()
    return [{"scenario": name, "mode": mode, "noise": noise, "steps": steps[mode],
             "duration_s": scenarios[mode].duration, "repeats": repeats, "runs": runs,
             "compiled_s": min(compiled[mode]), "python_s": min(python[mode]),
             "largest_position_difference_m": difference[mode]} for mode in modes]


def _compiled_seconds(driver: Path, plan: Path, runs: int) -> float:
    """The C driver's stepping seconds over ``runs`` whole runs of ``plan``; the last run's
    positions in y.csv beside the plan."""
    result = subprocess.run([str(driver), str(plan), str(plan.parent / "y.csv"), str(runs)],
                            capture_output=True, text=True)
    if result.returncode:
        raise UserError(f"the C driver failed: {result.stderr.strip()}")
    return float(result.stdout)


def _python_seconds(scenario, noisy: bool, runs: int):
    """The Python master's stepping seconds over ``runs`` whole runs, and the last run."""
    seconds = 0.0
    for _ in range(runs):
        loop = ClosedLoop(scenario, noisy=noisy)
        run = loop.run()
        seconds += loop.stepping_seconds
    return seconds, run


def register_bench(targets) -> None:
    parser = targets.add_parser(
        "compiled", help="the closed loop stepped entirely in C vs the Python master",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    parser.add_argument("--scenario", default="fig2", help="scenario to run (default: fig2)")
    parser.add_argument("--mode", choices=ADAPTIVE_MODES + ("all",), default="all",
                        help="adaptive mode (default: all: none, fixed and varying in one run)")
    parser.add_argument("--noise", choices=NOISE_CASES, default="none", help="sensor noise case")
    parser.add_argument("--repeats", type=positive_int, default=3,
                        help="interleaved repetitions, fastest kept (default: 3)")
    parser.add_argument("--runs", type=positive_int, default=20,
                        help="whole closed-loop runs per measurement on each side (default: 20)")
    parser.set_defaults(func=main)


def main(args) -> int:
    modes = ADAPTIVE_MODES if args.mode == "all" else (args.mode,)
    reports = bench_compiled(args.scenario, modes, args.noise, args.repeats, args.runs)
    first = reports[0]
    runs = f"{first['runs']} whole run" + ("s" if first["runs"] > 1 else "")
    print(f"{first['scenario']} (noise {first['noise']}): {first['steps']} control steps per run, "
          f"stepping alone; one measurement = {runs} on each side, the fastest of "
          f"{first['repeats']} interleaved over the modes kept")
    print(f"{'':>8}  {'C driver':^20}  {'Python master':^20}".rstrip())
    print(f"{'mode':>8}  {'us/step':>8} {'x real time':>11}  {'us/step':>8} {'x real time':>11}  "
          f"{'ratio':>5}  positions")
    for r in reports:
        steps, duration = r["steps"] * r["runs"], r["duration_s"] * r["runs"]
        c, p = r["compiled_s"], r["python_s"]
        difference = r["largest_position_difference_m"]
        print(f"{r['mode']:>8}  {c * 1e6 / steps:8.2f} {duration / c:11.0f}  "
              f"{p * 1e6 / steps:8.2f} {duration / p:11.0f}  {p / c:5.1f}  "
              + ("bit for bit the Python master's" if difference == 0 else
                 f"within {difference:.3g} m of the Python master's"))
    print("C driver: the plant, controller and scenario FMUs; Python master: the plant FMU under "
          "the Python controller; ratio: of the real-time factors, C / Python")
    return 0
