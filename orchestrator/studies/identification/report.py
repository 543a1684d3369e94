"""What ``hydrocyl identify`` writes: ``identified.json`` (the schema below), the plots of
measured against fitted signals and of the residuals, and a scenario with the identified values.

identified.json::

    {"parameters": {NAME: {"value", "ci95": [lo, hi], "unit", "start"}},
     "initial_states": {EXPERIMENT: {NAME: {"value", "ci95", "unit", "start"}}},
     "correlation": {"names": [...], "matrix": [[...]]}, "correlation_limit",
     "poorly_identifiable": [{"parameters": [A, B], "correlation"}],
     "residuals": {EXPERIMENT: {SIGNAL: {"rms", "noise", "rms_over_noise", "lag1_autocorrelation"}}},
     "structure": {"flagged", "limit", "worst": {"experiment", "signal", "rms_over_noise"}},
     "fmu_runs", "time_s", "evaluations", "jacobians", "converged", "message",
     "experiments": [{"name", "file", "rows", "step", "signals"}], "fixed", "hold", "tolerance",
     "executor", "intervals": {"method", ["refits", "failed", "flagged"] | ["bootstrap_failed"]},
     "intervals_checked", ["starts": [{"start", "cost", "converged", "worst_rms_over_noise", "fmu_runs"}
                                      | {"start", "failed"}]]}

``intervals`` says how the intervals were made: "jacobian" (at the optimum), or "bootstrap" (then
each entry has the Jacobian's as ``ci95_jacobian`` too); ``bootstrap_failed`` says why a bootstrap
asked for gave none. ``intervals_checked`` says whether
hydrocyl identify-study's Monte Carlo found such intervals honest for the fit's friction model
with as many starts (INTERVALS_CHECKED), and the fit's residuals are as near the noise as the
Monte Carlo's were (CHECKED_RESIDUAL_LIMIT).
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hydrocyl.control.rough_model import ROUGH_MODEL_PARAMETERS  # noqa: E402
from hydrocyl.models.parameters import FRICTION_MODELS, default_parameters, units  # noqa: E402
from hydrocyl.studies.identification.coverage import normalised_errors  # noqa: E402
from hydrocyl.studies.identification.fit import FitOutcome  # noqa: E402
from hydrocyl.studies.identification.uncertainty import CORRELATION_LIMIT  # noqa: E402
from hydrocyl.studies.output_files import replacing, write_json  # noqa: E402

JSON_NAME = "identified.json"
SCENARIO_NAME = "identified.toml"
# The scenario the identified plant is run in (its trajectory, controller and disturbance).
SCENARIO_BASE = "fig1"
SCALES = {"p_A": (1e-5, "bar"), "p_B": (1e-5, "bar"), "y": (1e3, "mm")}
# The friction models and interval methods whose intervals the Monte Carlo of hydrocyl
# identify-study found to cover the truth about 95 % of the time (docs/identification.md), with
# the starts of each of its fits: a fit from fewer can end in a pit the Monte Carlo's did not.
INTERVALS_CHECKED = {("LuGre", "jacobian"): 1, ("Stribeck", "bootstrap"): 4}
# The worst residual over the noise up to which the Monte Carlos' checks carry over to a fit: its
# fits at the noise level ended at 1.00 to 1.10 (LuGre's 40 and 11 of the static model's 12);
# above it a static fit has stopped in a pit of the rough cost (1.18 to 1.45 measured), near the
# truth but with intervals that miss it (docs/identification.md).
CHECKED_RESIDUAL_LIMIT = 1.15


def friction_model_name(fixed: dict) -> str:
    return FRICTION_MODELS[int(fixed.get("friction_model", default_parameters()["friction_model"]))]


def summary(outcome: FitOutcome, analysis: dict, executor: str, fixed: dict, endings: list[dict] = ()) -> dict:
    """identified.json's content; ``endings`` each start's (starts.fit_from_starts), listed when
    there were several."""
    problem = outcome.problem
    unit = units()
    parameters, initial, segments = {}, {e.name: {} for e in problem.experiments}, {}
    for label, unknown in zip(analysis["labels"], problem.unknowns):
        entry = analysis["estimates"][label] | {"unit": unit[unknown.name]}
        entry = {key: entry[key] for key in ("value", "ci95", "ci95_jacobian", "unit", "start")
                 if key in entry}
        if unknown.experiment is None:
            parameters[unknown.name] = entry
        elif unknown.segment:
            segments.setdefault(problem.experiments[unknown.experiment].name, {})[label] = entry
        else:
            initial[problem.experiments[unknown.experiment].name][unknown.name] = entry
    starts = INTERVALS_CHECKED.get((friction_model_name(fixed), analysis["intervals"]["method"]))
    checked = (starts is not None and max(len(endings), 1) >= starts
               and analysis["structure"]["worst"]["rms_over_noise"] <= CHECKED_RESIDUAL_LIMIT)
    return {"parameters": parameters, "initial_states": initial,
            "correlation": {"names": analysis["labels"], "matrix": analysis["correlation"]},
            "correlation_limit": CORRELATION_LIMIT,
            "poorly_identifiable": analysis["poorly_identifiable"],
            "residuals": analysis["residuals"], "structure": analysis["structure"],
            "fmu_runs": outcome.fmu_runs, "time_s": outcome.seconds,
            "evaluations": outcome.evaluations, "jacobians": outcome.jacobians,
            "converged": outcome.converged, "message": outcome.message,
            "experiments": [{"name": e.name, "file": str(e.path), "rows": e.rows, "step": e.step,
                             "signals": list(e.measured)} for e in problem.experiments],
            "fixed": fixed, "hold": problem.hold, "tolerance": problem.tolerance,
            "executor": executor, "intervals": analysis["intervals"],
            "intervals_checked": checked} | ({"shooting": {"segment_s": problem.shooting,
                                                         "segment_states": segments}}
                                           if problem.shooting is not None else {}) | (
        {"starts": list(endings)} if len(endings) > 1 else {})


def interval_text(value: float, low: float, high: float) -> str:
    """``[low, high]`` with as many digits as tell them apart from ``value``."""
    width = min(value - low, high - value)
    digits = 6 if not (width > 0 and math.isfinite(width)) else max(6, 2 + math.ceil(
        math.log10(abs(value) / width)) if value else 6)
    return f"[{low:.{digits}g}, {high:.{digits}g}]"


def write_summary(info: dict, out: Path) -> Path:
    write_json(info, out / JSON_NAME)
    return out / JSON_NAME


def write_scenario(info: dict, out: Path) -> Path:
    """A scenario on SCENARIO_BASE whose plant is the identified one, and whose controller's
    rough model takes the identified values of its parameters (``hydrocyl run`` takes it)."""
    files = ", ".join(Path(e["file"]).name for e in info["experiments"])
    lines = [f"# The plant identified by hydrocyl identify from {files}; 95 % intervals in the "
             "comments.", f"# Run it: hydrocyl run {out / SCENARIO_NAME}", "",
             f'base = "{SCENARIO_BASE}"',
             f'description = "{SCENARIO_BASE} on the identified plant"', "", "[plant]"]
    values = {name: entry["value"] for name, entry in info["parameters"].items()}
    for name, entry in info["parameters"].items():
        low, high = entry["ci95"]
        lines.append(f"{name} = {entry['value']!r}  # {entry['unit']}, 95 %: "
                     f"{interval_text(entry['value'], low, high)}")
    for name, value in info["fixed"].items():
        lines.append(f"{name} = {float(value)!r}  # fixed in the fit")
    rough = [name for name in values if name in ROUGH_MODEL_PARAMETERS]
    if rough:
        lines += ["", "# the controller's rough model (eq. 16): the identified values", "[rough_model]"]
        lines += [f"{name} = {values[name]!r}" for name in rough]
    path = out / SCENARIO_NAME
    with replacing(path) as f:
        f.write("\n".join(lines) + "\n")
    return path


def plot_fit(outcome: FitOutcome, out: Path) -> list[Path]:
    """One figure per experiment: each signal measured and fitted (left), its residual over its
    noise level (right)."""
    problem, paths, offset = outcome.problem, [], 0
    for index, experiment in enumerate(problem.experiments):
        signals = list(experiment.measured)
        fig, axes = plt.subplots(len(signals), 2, figsize=(11, 2.4 * len(signals)), squeeze=False,
                                 sharex=True)
        time = np.arange(1, experiment.rows) * experiment.step
        for row, name in enumerate(signals):
            scaled = outcome.residuals[offset:offset + experiment.rows - 1]
            offset += experiment.rows - 1
            noise = problem.noise[index][name]
            measured = experiment.measured[name][1:]
            fitted = measured - scaled * noise
            factor, unit = SCALES.get(name, (1.0, units()[name]))
            axes[row, 0].plot(time, measured * factor, lw=0.6, label="measured")
            axes[row, 0].plot(time, fitted * factor, lw=0.9, label="fitted")
            axes[row, 0].set_ylabel(f"{name} [{unit}]")
            axes[row, 0].legend(loc="best", fontsize=7)
            axes[row, 1].plot(time, scaled, lw=0.4)
            axes[row, 1].set_ylabel(f"residual / noise ({noise:.3g})", fontsize=8)
        for ax in axes[-1]:
            ax.set_xlabel("t [s]")
        fig.suptitle(f"{experiment.name}: measured and fitted (left), residuals (right)")
        fig.tight_layout()
        path = out / f"{experiment.name}_fit.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def plot_coverage(coverage: dict, path: Path) -> Path:
    """Each Monte Carlo fit's error over its interval's half-width on the truth's side, per
    parameter: inside +-1 the interval covers the truth."""
    names = coverage["parameters"]
    fig, ax = plt.subplots(figsize=(1.3 * len(names) + 3, 4))
    for i, (name, errors) in enumerate(normalised_errors(coverage).items()):
        jitter = np.linspace(-0.2, 0.2, len(errors))
        ax.plot(i + jitter, errors, "o", ms=3)
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.axhline(-1.0, color="k", lw=0.8, ls="--")
    ax.set_xticks(range(len(names)), [f"{name}\ncovers {coverage['coverage'][name]:.0%}"
                                      for name in names])
    ax.set_ylabel("(estimate - truth) / interval half-width")
    ax.set_title(f"{coverage['fits']} seeded fits, {coverage['duration']:g} s programmes: "
                 "inside +-1 the 95 % interval covers the truth", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
