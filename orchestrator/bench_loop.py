"""``hydrocyl bench loop``: the closed loop against bare FMU stepping, side by side in one run.

Bare stepping makes the same FMU calls per control period as the master loop (set the inputs,
read the outputs, set the inputs, doStep), replaying the valve signal that a closed-loop run
recorded, so that the plant's solver does the same work; the difference is the controller and
the loop's bookkeeping. The repetitions are interleaved and the fastest of each is kept, the
usual defence against a shared, noisy machine.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

from orchestrator.master import simulate
from orchestrator.paths import DEFAULT_FMU
from orchestrator.plant import FmuPlant
from orchestrator.scenario import MODES, load_scenario


def bare_stepping(scenario, valve_signals, disturbance, fmu: Path) -> float:
    """Seconds for stepping the plant through the run with recorded inputs, no controller."""
    delta = scenario.controller.delta
    with FmuPlant(fmu, scenario.plant_overrides(), scenario.variables) as plant:
        start = time.perf_counter()
        previous = 0.0
        for k, (U, F_d) in enumerate(zip(valve_signals, disturbance)):
            plant.set_inputs(previous, F_d)
            plant.outputs()
            plant.set_inputs(U, F_d)
            plant.step(k * delta, delta)
            previous = U
        return time.perf_counter() - start


def bench_loop(scenario_name: str = "fig1", repeats: int = 3, fmu: Path = DEFAULT_FMU) -> dict:
    scenario = load_scenario(scenario_name)
    delta = scenario.controller.delta
    reference = simulate(scenario, mode="varying", fmu=fmu)
    if reference.status != "completed":
        raise RuntimeError(f"the closed loop did not complete: {reference.message}")
    steps = reference.steps
    valve = [float(u) for u in reference.data["U"]]
    disturbance = [float(f) for f in reference.data["F_d"]]
    best = {"bare": float("inf")} | {mode: float("inf") for mode in MODES}
    for _ in range(repeats):
        best["bare"] = min(best["bare"], bare_stepping(scenario, valve, disturbance, fmu))
        for mode in MODES:
            start = time.perf_counter()
            simulate(scenario, mode=mode, fmu=fmu)
            best[mode] = min(best[mode], time.perf_counter() - start)

    def entry(seconds):
        return {"us_per_step": seconds / steps * 1e6, "realtime_factor": steps * delta / seconds}

    report = {"scenario": scenario.name, "steps": steps, "control_period_s": delta,
              "repeats": repeats, "bare": entry(best["bare"]), "modes": {}}
    for mode in MODES:
        report["modes"][mode] = entry(best[mode]) | {"ratio_to_bare": best[mode] / best["bare"]}
    return report


def register_bench(targets) -> None:
    parser = targets.add_parser(
        "loop", help="closed loop per mode vs bare FMU stepping (us per step, real-time factor)",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    parser.add_argument("--scenario", default="fig1", help="scenario to run (default: fig1)")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repetitions, fastest kept (default: 3)")
    parser.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help="the plant FMU")
    parser.add_argument("--json", type=Path, help="also write the numbers to this JSON file")
    parser.set_defaults(func=main)


def main(args) -> int:
    report = bench_loop(args.scenario, args.repeats, args.fmu)
    print(f"{report['scenario']}: {report['steps']} control steps of {report['control_period_s'] * 1e3:g} ms, "
          f"fastest of {report['repeats']} interleaved repetitions")
    print(f"{'':>10} {'us/step':>10} {'x real time':>12} {'ratio to bare':>14}")
    b = report["bare"]
    print(f"{'bare FMU':>10} {b['us_per_step']:>10.1f} {b['realtime_factor']:>12.1f} {1.0:>14.2f}")
    for mode, m in report["modes"].items():
        print(f"{mode:>10} {m['us_per_step']:>10.1f} {m['realtime_factor']:>12.1f} {m['ratio_to_bare']:>14.2f}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    return 0
