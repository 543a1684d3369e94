"""``hydrocyl validate``: the plant FMU against the independent Python reference plant.

Both are driven with the same input sequences (U and F_d held over each communication interval)
and every output is compared at every communication point after the first step. The FMU is
driven by variable name (hydrocyl.cosim.plant.FmuPlant), so any FMU with the plant's variable
names can be validated.

Through co-simulation each case runs the FMU twice against the same reference run: at the
validation's tight tolerances, which measure the equations, and at the FMU's default rtol and
atol, which is what users run, with tolerances moved along the solver's order (below). The
report ends with a summary: each output's worst case, the share of its tolerance it uses, and
the outputs of cases above NEAR_TOLERANCE of theirs.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydrocyl.models.parameters import (PLANT, SOLVERS, check_parameters, default_parameters,
                                        output_names, parameter_value, state_scales, units)
from hydrocyl.models.reference_plant import REFERENCE_ATOL, REFERENCE_RTOL, ReferencePlant
from hydrocyl.models.validation_cases import (ROSENBROCK_RTOL, ValidationCase, case_names,
                                              validation_cases)
from hydrocyl.errors import UserError
from hydrocyl.cosim.plant import OUTPUTS, PlantError, run_cosimulation, unpacked
from hydrocyl.cosim.model_exchange import run_model_exchange
from hydrocyl.cosim.fmi3_plant import fmi_version, run_cosimulation_fmi3

# The FMU's embedded solver is run at this relative tolerance (fmi2SetupExperiment, and the
# rtol parameter where the FMU has one) and at this absolute tolerance (its atol parameter,
# relative to each state's nominal scale), 1000 times tighter than its defaults (1e-6, 1e-8):
# the validation measures the equations, not the default accuracy, so the FMU's own error must
# sit well below the tolerances below while a wrong term must not.
FMU_RTOL = 1e-9
FMU_ATOL = 1e-11
# Through model exchange (--interface me) the importer's integrator is CVode, whose global error
# on this model is about 100 times its relative tolerance (on step_positive: v off by 9e-6 of its
# scale at 1e-9, 5.5e-8 at 1e-11). The friction models near v = 0 need 1e-12: their F_f is as steep
# as g/v_reg = 3e6 N s/m in v there, and at 1e-11 F_f on stribeck_slow_ramp, karnopp_slow_ramp,
# karnopp_stick_slip and karnopp_breakaway was 1.2 to 6 times its tolerance; at 1e-12 all pass.
ME_RTOL = 1e-12
INTERFACES = {"cs": "co-simulation (the FMU's embedded solver)",
              "me": "model exchange (CVode, FMU derivatives and event indicators)"}
# The FMU's parameters of its embedded solver: model exchange integrates with the importer's
# solver (CVode here, --me-rtol), which they do not reach.
SOLVER_PARAMETERS = ("rtol", "atol")
# How the embedded solver's global error grows with its rtol, error ~ rtol^exponent, by the
# parameter solver's code (hydrocyl.models.parameters.SOLVERS): Dormand-Prince 5(4) holds an
# error per step of rtol and is of order 5 with local extrapolation, so its global error goes
# as rtol (measured from rtol 1e-9 to 1e-6: 1.6e3 to 1.8e3 times, on stall_regularised's v and
# jerk); Rosenbrock ROS2 is of order 2 with an error estimate held at rtol, so as rtol^(2/3)
# (docs/stiff-solver.md, tests/fmu/test_rosenbrock.py). The tolerances at the FMU's default rtol
# are the validation's, moved along these: what the tight run allows, at the accuracy the
# default asks for.
SOLVER_ERROR_EXPONENTS = {0.0: 1.0, 1.0: 2.0 / 3.0}
assert set(SOLVER_ERROR_EXPONENTS) == set(SOLVERS)
# A case using more than this share of an output's tolerance is flagged in the summary, which
# names the NEAR_LISTED largest shares.
NEAR_TOLERANCE = 0.8
NEAR_LISTED = 10


@dataclass(frozen=True)
class OutputCheck:
    """How one output is judged: the scale its errors are divided by and the tolerance on the
    largest scaled error over the run; ``reason`` says why that tolerance."""

    scale_name: str
    tolerance: float
    reason: str


def output_scales(parameters: dict[str, float]) -> dict[str, float]:
    """The scale (SI units) every output's error is divided by, from the case's parameters.

    The outputs that are states (y, p_A, p_B, z) take the state's nominal scale
    (:func:`hydrocyl.models.parameters.state_scales`: H, p_0, p_0, (F_C + F_S)/sigma_0), except
    v, whose 1 m/s solver scale is replaced by the no-load piston speed at full valve
    B_v K_v U_max sqrt(p_0 - p_r)/A_A. a: the acceleration p_0 A_A / m of full pump pressure on
    side A; jerk: that acceleration times the hydraulic natural frequency at mid-stroke,
    sqrt(E_oil A_A^2 (1/V_A + 1/(phi^2 V_B)) / m); F_f: the breakaway force F_C + F_S.
    """
    p = parameters
    acceleration = p["p_0"] * p["A_A"] / p["m"]
    V_A = p["V_pipeA"] + p["A_A"] * p["H"] / 2
    V_B = p["V_pipeB"] + p["A_A"] / p["phi"] * p["H"] / 2
    natural_frequency = math.sqrt(p["E_oil"] * p["A_A"] ** 2
                                  * (1 / V_A + 1 / (p["phi"] ** 2 * V_B)) / p["m"])
    states = state_scales(p)
    return {
        "y": states["y"],
        "v": p["B_v"] * p["K_v"] * p["U_max"] * math.sqrt(p["p_0"] - p["p_r"]) / p["A_A"],
        "a": acceleration,
        "jerk": acceleration * natural_frequency,
        "p_A": states["p_A"],
        "p_B": states["p_B"],
        "F_f": p["F_C"] + p["F_S"],
        "z": states["z"],
    }


STATE_REASON = ("1e-6 of the scale (0.5 um of stroke for y): 1000 times the FMU's rtol, "
                "so its own error passes, while a 1 % change of any term moves the state by "
                "1e-3 of the scale or more")
OUTPUT_CHECKS = {
    "y": OutputCheck("H", 1e-6, STATE_REASON),
    "v": OutputCheck("no-load speed", 1e-6, STATE_REASON),
    "a": OutputCheck("p_0 A_A / m", 1e-6, STATE_REASON),
    "p_A": OutputCheck("p_0", 1e-6, STATE_REASON),
    "p_B": OutputCheck("p_0", 1e-6, STATE_REASON),
    "F_f": OutputCheck("F_C + F_S", 1e-6, STATE_REASON),
    "z": OutputCheck("(F_C + F_S)/sigma_0", 1e-6, STATE_REASON),
    "jerk": OutputCheck("(p_0 A_A / m) * hydraulic natural frequency", 1e-5,
                        "1e-5 of the scale: the jerk is the derivative of eq. 6, so it carries "
                        "the state errors multiplied by the stiffest rates (E_oil/V, "
                        "sigma_0/F_C): ten times looser than the states"),
}


def run_fmu(fmu_path: Path, case: ValidationCase,
            fmu_overrides: dict[str, float] | None = None,
            rtol: float | None = FMU_RTOL, atol: float | None = FMU_ATOL,
            interface: str = "cs", me_rtol: float | None = None) -> dict[str, np.ndarray]:
    """Every output of the FMU at t_1 .. t_N of ``case`` (SI units), by variable name; an FMI
    2.0 or 3.0 FMU (by its fmiVersion).

    ``fmu_overrides`` are set on the FMU on top of the case's parameters, and on the FMU only:
    that is how a deliberately broken plant is validated. ``rtol`` goes to
    fmi2SetupExperiment and, with ``atol``, to the FMU's solver parameters where it has them;
    None leaves the FMU's defaults. An override of rtol or atol wins, rtol also in
    fmi2SetupExperiment (whose tolerance the FMU takes over its parameter). ``interface``
    ``"me"`` runs the FMU through model exchange with CVode at ``me_rtol`` (default ME_RTOL)
    instead, where the FMU's solver parameters have no effect (validate refuses them there).
    """
    parameters = dict(case.parameters) | dict(fmu_overrides or {})
    fmi3 = fmi_version(fmu_path).startswith("3")
    if interface == "me":
        return run_model_exchange(fmu_path, parameters, case.step_size, case.U, case.F_d,
                                  rtol=me_rtol or ME_RTOL, hold="zero")
    names = {v.name for v in unpacked(fmu_path).description.modelVariables}
    for solver_parameter, value in (("rtol", rtol), ("atol", atol)):
        if solver_parameter in names and value is not None:
            parameters.setdefault(solver_parameter, value)
    rtol = parameters.get("rtol", rtol)
    run = run_cosimulation_fmi3 if fmi3 else run_cosimulation
    return run(fmu_path, parameters, case.step_size, case.U, case.F_d, tolerance=rtol, hold="zero")


def compare(case: ValidationCase, reference: dict[str, np.ndarray],
            fmu: dict[str, np.ndarray], tolerance_factor: float = 1.0) -> dict:
    """Max and RMS error of every output over t_1 .. t_N, absolute and relative to its scale,
    judged against OUTPUT_CHECKS' tolerance times ``tolerance_factor``."""
    scales = output_scales(ReferencePlant(case.parameters).parameters)
    unit = units()
    outputs = {}
    for name in output_names():
        error = fmu[name] - reference[name][1:]
        check = OUTPUT_CHECKS[name]
        tolerance = check.tolerance * tolerance_factor
        max_error = float(np.max(np.abs(error))) if np.all(np.isfinite(error)) else math.inf
        rms_error = float(np.sqrt(np.mean(error ** 2))) if math.isfinite(max_error) else math.inf
        relative = max_error / scales[name]
        outputs[name] = {
            "unit": unit[name], "scale": scales[name], "scale_is": check.scale_name,
            "max_error": max_error, "rms_error": rms_error,
            "max_relative": relative, "rms_relative": rms_error / scales[name],
            "at_time": float(reference["time"][1 + int(np.argmax(np.abs(error)))])
            if math.isfinite(max_error) else None,
            "tolerance": tolerance, "passed": relative <= tolerance,
        }
    return outputs


def default_tolerance_factor(case: ValidationCase) -> float:
    """How much looser the tolerances are at the FMU's default rtol than at the case's
    validation rtol: their ratio to the power of the case's solver's error exponent."""
    parameters = default_parameters() | dict(case.parameters)
    exponent = SOLVER_ERROR_EXPONENTS[parameters["solver"]]
    return (parameters["rtol"] / (case.fmu_rtol or FMU_RTOL)) ** exponent


def _run_and_compare(fmu_path: Path, case: ValidationCase, reference: dict, fmu_overrides,
                     tolerance_factor: float = 1.0, **run) -> dict:
    """{"outputs": ..., "passed": ...} of one FMU run of ``case`` against ``reference``, or
    the FMU's failure; ``fmu_seconds``."""
    started = time.perf_counter()
    try:
        fmu = run_fmu(fmu_path, case, fmu_overrides, **run)
    except PlantError as error:
        return {"passed": False, "fmu_failure": str(error), "outputs": {},
                "fmu_seconds": time.perf_counter() - started}
    seconds = time.perf_counter() - started
    outputs = compare(case, reference, fmu, tolerance_factor)
    return {"passed": all(o["passed"] for o in outputs.values()), "outputs": outputs,
            "fmu_seconds": seconds}


def validate_case(fmu_path: Path, case: ValidationCase,
                  fmu_overrides: dict[str, float] | None = None, interface: str = "cs",
                  me_rtol: float | None = None) -> dict:
    """Run ``case`` on the reference and the FMU and compare; the dict is one JSON entry.
    Through co-simulation the FMU runs at the validation's rtol (``outputs``) and at its
    default rtol and atol (``at_default_rtol``, tolerances times default_tolerance_factor),
    against the one reference run; ``passed`` when both pass."""
    started = time.perf_counter()
    reference = ReferencePlant(case.parameters).simulate(case.step_size, case.U, case.F_d)
    reference_seconds = time.perf_counter() - started
    rtol = case.fmu_rtol or FMU_RTOL
    tight = _run_and_compare(fmu_path, case, reference, fmu_overrides, rtol=rtol,
                             atol=rtol * FMU_ATOL / FMU_RTOL, interface=interface, me_rtol=me_rtol)
    entry = {"name": case.name, "description": case.description,
             "parameters": dict(case.parameters), "step_size": case.step_size,
             "steps": len(case.U), "reference_seconds": reference_seconds} | tight
    if interface == "cs":
        factor = default_tolerance_factor(case)
        at_default = _run_and_compare(fmu_path, case, reference, fmu_overrides, factor,
                                      rtol=None, atol=None)
        entry["at_default_rtol"] = {"tolerance_factor": factor} | at_default
        entry["passed"] = tight["passed"] and at_default["passed"]
    return entry


def _output_table(outputs: dict, label: str) -> list[str]:
    lines = [f"  {label}", f"  {'output':<6} {'max error':>12} {'rms error':>12} {'unit':<5} "
             f"{'scale':>10} {'max/scale':>10} {'rms/scale':>10} {'tolerance':>9}  result"]
    for name, o in outputs.items():
        lines.append(f"  {name:<6} {o['max_error']:>12.3e} {o['rms_error']:>12.3e} "
                     f"{o['unit']:<5} {o['scale']:>10.3g} {o['max_relative']:>10.2e} "
                     f"{o['rms_relative']:>10.2e} {o['tolerance']:>9.0e}  "
                     + ("ok" if o["passed"] else f"FAIL (worst at t = {o['at_time']:.3f} s)"))
    return lines


def format_case(entry: dict) -> str:
    lines = [f"case {entry['name']}: {entry['description']}"]
    runs = [("at the validation's rtol", entry)]
    if "at_default_rtol" in entry:
        runs.append(("at the FMU's default rtol", entry["at_default_rtol"]))
    for label, run in runs:
        if run["outputs"]:
            lines += _output_table(run["outputs"], label)
        else:
            lines.append(f"  {label}: FMU FAILED: {run['fmu_failure']}")
    return "\n".join(lines)


def validate(fmu_path: Path, names: list[str] | None = None,
             fmu_overrides: dict[str, float] | None = None, echo=print,
             interface: str = "cs", me_rtol: float | None = None) -> dict:
    """Validate the FMU on the named cases (all when None) through ``interface`` (a key of
    INTERFACES; ``me_rtol``: CVode's relative tolerance there, default ME_RTOL); returns the
    JSON report, whose text (echoed) ends with the summary."""
    if interface not in INTERFACES:
        raise UserError(f"unknown interface {interface!r}; known: {', '.join(INTERFACES)}")
    if not Path(fmu_path).exists():
        raise UserError(f"no FMU at {fmu_path} (build it with 'hydrocyl build-fmu')")
    ignored = sorted(set(fmu_overrides or {}) & set(SOLVER_PARAMETERS))
    if interface == "me" and ignored:
        raise UserError(f"--fmu-parameter {ignored[0]}: the FMU's embedded solver does not run "
                        "through model exchange, CVode integrates it: set its tolerance with "
                        "--me-rtol")
    cases = validation_cases()
    if names:
        unknown = sorted(set(names) - set(case_names()))
        if unknown:
            raise UserError(f"unknown validation case(s) {', '.join(unknown)}; "
                            f"known: {', '.join(case_names())}")
        cases = tuple(c for c in cases if c.name in names)
    entries = []
    for case in cases:
        entry = validate_case(Path(fmu_path), case, fmu_overrides, interface, me_rtol)
        echo(format_case(entry))
        entries.append(entry)
    passed = all(e["passed"] for e in entries)
    failed = [e["name"] for e in entries if not e["passed"]]
    worst, near = summary(entries), near_tolerance(entries)
    labels = accuracy_labels(interface, me_rtol, fmu_overrides or {})
    echo(format_summary(worst, near, labels))
    echo(f"validation {'PASSED' if passed else 'FAILED'} through {INTERFACES[interface]} "
         f"(FMI {fmi_version(Path(fmu_path))}): "
         f"{len(entries) - len(failed)} of "
         f"{len(entries)} cases within tolerance" + (f"; failed: {', '.join(failed)}"
                                                      if failed else ""))
    defaults = default_parameters()
    # (each case's tolerances there: the validation's times its "tolerance_factor",
    # (default rtol / validation rtol) ^ its solver's exponent)
    at_default = {"at_default_rtol": {
        "fmu_rtol": defaults["rtol"], "fmu_atol": defaults["atol"],
        "solver_error_exponents": {SOLVERS[code]: exponent
                                   for code, exponent in SOLVER_ERROR_EXPONENTS.items()}}}
    return {"fmu": str(fmu_path), "fmi_version": fmi_version(Path(fmu_path)),
            "interface": interface,
            "fmu_rtol": FMU_RTOL if interface == "cs" else (me_rtol or ME_RTOL),
            "fmu_atol": FMU_ATOL if interface == "cs" else "ME_RTOL times each state's nominal",
            **(at_default if interface == "cs" else {}),
            "fmu_overrides": dict(fmu_overrides or {}),
            "reference": {"method": "scipy solve_ivp Radau, restarted at every communication "
                          "point", "rtol": REFERENCE_RTOL, "atol": REFERENCE_ATOL},
            "tolerance_reasons": {n: c.reason for n, c in OUTPUT_CHECKS.items()},
            "passed": passed, "accuracies": labels, "summary": worst, "near_tolerance": near,
            "cases": entries}


def accuracy_labels(interface: str, me_rtol: float | None = None,
                    fmu_overrides: dict[str, float] | None = None) -> dict[str, str]:
    """What each accuracy of a report ran at, in words (the solver's overrides named)."""
    if interface == "me":
        return {"validation": f"CVode's rtol {me_rtol or ME_RTOL:g}"}
    defaults = default_parameters()
    overridden = "".join(f", but {name} = {fmu_overrides[name]:g} (--fmu-parameter)"
                         for name in SOLVER_PARAMETERS if name in (fmu_overrides or {}))
    return {"validation": f"the validation's rtol {FMU_RTOL:g} (the Rosenbrock cases "
                          f"{ROSENBROCK_RTOL:g}){overridden}",
            "default": f"the FMU's default rtol {defaults['rtol']:g} and atol "
                       f"{defaults['atol']:g}{overridden}"}


def _runs(entries: list[dict]) -> dict[str, list[tuple[str, dict]]]:
    """(case name, run) of every FMU run of the entries, by accuracy ("validation", "default")."""
    runs = {"validation": [(e["name"], e) for e in entries],
            "default": [(e["name"], e["at_default_rtol"]) for e in entries if "at_default_rtol" in e]}
    return {accuracy: listed for accuracy, listed in runs.items() if listed}


def summary(entries: list[dict]) -> dict:
    """By accuracy and output: the case whose largest error uses the largest share of its
    tolerance, with that error / scale, the tolerance and the share."""
    result = {}
    for accuracy, runs in _runs(entries).items():
        worst: dict[str, dict] = {}
        for name, run in runs:
            for output, o in run["outputs"].items():
                share = o["max_relative"] / o["tolerance"]
                if output not in worst or share > worst[output]["share"]:
                    worst[output] = {"case": name, "max_relative": o["max_relative"],
                                     "tolerance": o["tolerance"], "share": share}
        result[accuracy] = worst
    return result


def near_tolerance(entries: list[dict]) -> list[dict]:
    """Every output of every run that uses more than NEAR_TOLERANCE of its tolerance (failures
    too), largest share first."""
    near = [{"accuracy": accuracy, "case": name, "output": output,
             "share": o["max_relative"] / o["tolerance"]}
            for accuracy, runs in _runs(entries).items() for name, run in runs
            for output, o in run["outputs"].items()
            if o["max_relative"] > NEAR_TOLERANCE * o["tolerance"]]
    return sorted(near, key=lambda item: -item["share"])


def format_summary(worst: dict, near: list[dict], labels: dict[str, str]) -> str:
    lines = ["summary: each output's worst case, its largest error / scale against its "
             f"tolerance (* above {NEAR_TOLERANCE:.0%})"]
    for accuracy, outputs in worst.items():
        lines.append(f"  at {labels[accuracy]}:")
        for output, w in outputs.items():
            flag = "*" if w["share"] > NEAR_TOLERANCE else " "
            lines.append(f"  {flag} {output:<6} {w['case']:<22} {w['max_relative']:9.2e} of "
                         f"{w['tolerance']:7.0e} {w['share']:7.1%}")
    if near:
        shown = NEAR_LISTED if len(near) > NEAR_LISTED + 1 else len(near)
        lines.append(f"above {NEAR_TOLERANCE:.0%} of the tolerance: " + ", ".join(
            f"{n['case']} {n['output']} {n['share']:.0%} ({n['accuracy']})" for n in near[:shown])
            + (f" and {len(near) - shown} more (the JSON report lists them)" if shown < len(near) else ""))
    else:
        lines.append(f"no output of any case above {NEAR_TOLERANCE:.0%} of its tolerance")
    return "\n".join(lines)


def parse_override(text: str) -> tuple[str, float]:
    """``NAME=VALUE`` of --fmu-parameter, checked against the plant table: a number, or an
    item's name for an Enumeration (``friction_model=Karnopp``), given as its value."""
    name, sep, value = text.partition("=")
    if not sep or not value:
        raise UserError(f"--fmu-parameter {text!r}: expected NAME=VALUE, e.g. m=51")
    try:
        given = float(value)
    except ValueError:
        given = value
    try:
        if isinstance(given, str) and not PLANT.parameter(name).discrete:
            raise UserError(f"--fmu-parameter {text!r}: expected NAME=VALUE, e.g. m=51")
        number = parameter_value(name, given)
        check_parameters({name: number})
    except ValueError as error:
        raise UserError(f"--fmu-parameter {text!r}: {error}") from None
    return name, number


def scaled_error_table(report: dict) -> str:
    """The largest error / scale of every output in every case of a validation report, as
    Markdown tables, one per accuracy the report has, and the summary's table (the docs show
    them as `hydrocyl validate --markdown` writes them)."""
    runs = _runs(report["cases"])
    outputs = list(report["cases"][0]["outputs"]) if report["cases"] else []
    lines = []
    for accuracy, listed in runs.items():
        lines += [f"At {report['accuracies'][accuracy]}:", "",
                  "| case | " + " | ".join(outputs) + " |", "|---|" + "---|" * len(outputs)]
        for name, run in listed:
            cells = [f"{run['outputs'][output]['max_relative']:.1e}" if run["outputs"] else "failed"
                     for output in outputs]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [f"Each output's worst case, as a share of its tolerance (**bold** above "
              f"{NEAR_TOLERANCE:.0%}):", "",
              "| output | " + " | ".join(f"{accuracy}: case | error / scale | tolerance | share"
                                         for accuracy in runs) + " |",
              "|---|" + "---|---|---|---|" * len(runs)]
    for output in outputs:
        cells = []
        for accuracy in runs:
            w = report["summary"][accuracy][output]
            share = f"{w['share']:.1%}"
            cells += [w["case"], f"{w['max_relative']:.1e}", f"{w['tolerance']:.0e}",
                      f"**{share}**" if w["share"] > NEAR_TOLERANCE else share]
        lines.append(f"| {output} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
