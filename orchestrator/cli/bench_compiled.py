"""``hydrocyl bench compiled``: the closed loop stepped entirely in C against the Python master,
side by side in one run.

The C driver tests/c/closed_loop.c runs the scenario's SSP (hydrocyl export-ssp: its FMUs and
their bound parameters): it dlopens the binaries of the plant, controller and scenario-signals
FMUs and steps them in the master loop's order (Gauss-Seidel, delay 0); the Python master is
``hydrocyl run``'s loop with the Python controller. Both are timed over the stepping alone
(after set-up; the Python master's ``ClosedLoop.stepping_seconds``), the repetitions interleaved
and the fastest of each kept. The driver's positions are compared with the Python run's: bit for
bit in the modes none and fixed (the controller FMU's validation, docs/controller-fmu.md), in
the varying mode within the rounding of eq. 17's Gamma function.
"""
from __future__ import annotations

import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

import fmpy
import numpy as np
from fmpy.ssp.ssd import read_ssd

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


def bench_compiled(name: str, mode: str, noise: str, repeats: int) -> dict:
    if DRIVER is None:
        raise UserError("bench compiled compiles tests/c/closed_loop.c of a checkout; this is an "
                        "installed package")
    compiler = shutil.which("gcc")
    if compiler is None:
        raise UserError("gcc not found: bench compiled compiles its C driver")
    scenario = load_scenario(name).with_mode(mode).with_noise_case(noise)
    noisy = noise != "none"
    with tempfile.TemporaryDirectory(prefix="hydrocyl-compiled-") as temporary:
        folder = Path(temporary)
        driver = folder / "closed_loop"
        subprocess.run([compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror",
                        f"-I{FMI_HEADERS}", str(DRIVER), "-o", str(driver), "-ldl"], check=True)
        plan = write_plan(scenario, noisy, folder)
        compiled, python, positions = [], [], None
        for _ in range(repeats):
            result = subprocess.run([str(driver), str(plan), str(folder / "y.csv")],
                                    capture_output=True, text=True)
            if result.returncode:
                raise UserError(f"the C driver failed: {result.stderr.strip()}")
            compiled.append(float(result.stdout))
            loop = ClosedLoop(scenario, noisy=noisy)
            run = loop.run()
            python.append(loop.stepping_seconds)
            positions = np.loadtxt(folder / "y.csv", delimiter=",", skiprows=1)[:, 0]
    difference = float(np.max(np.abs(positions - run.data["y"])))
    steps = len(positions)
    return {"scenario": name, "mode": mode, "noise": noise, "steps": steps,
            "duration_s": scenario.duration, "repeats": repeats,
            "compiled_s": min(compiled), "python_s": min(python),
            "largest_position_difference_m": difference}


def register_bench(targets) -> None:
    parser = targets.add_parser(
        "compiled", help="the closed loop stepped entirely in C vs the Python master",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    parser.add_argument("--scenario", default="fig2", help="scenario to run (default: fig2)")
    parser.add_argument("--mode", choices=ADAPTIVE_MODES, default="varying",
                        help="adaptive mode (default: varying)")
    parser.add_argument("--noise", choices=NOISE_CASES, default="none", help="sensor noise case")
    parser.add_argument("--repeats", type=positive_int, default=3,
                        help="interleaved repetitions, fastest kept (default: 3)")
    parser.set_defaults(func=main)


def main(args) -> int:
    r = bench_compiled(args.scenario, args.mode, args.noise, args.repeats)
    c, p = r["compiled_s"], r["python_s"]
    print(f"{r['scenario']} {r['mode']} (noise {r['noise']}): {r['steps']} control steps, "
          f"stepping alone, fastest of {r['repeats']} interleaved repetitions")
    print(f"  C driver (plant, controller, scenario FMUs): {c * 1e6 / r['steps']:8.2f} us/step, "
          f"{r['duration_s'] / c:8.0f} x real time")
    print(f"  Python master (plant FMU, Python controller): {p * 1e6 / r['steps']:7.2f} us/step, "
          f"{r['duration_s'] / p:8.0f} x real time")
    print(f"  ratio of the real-time factors, C / Python: {p / c:.1f}")
    difference = r["largest_position_difference_m"]
    print("  positions: " + ("bit for bit the Python master's" if difference == 0 else
                             f"within {difference:.3g} m of the Python master's"))
    return 0
