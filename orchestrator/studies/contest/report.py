"""The contest's files: fronts.csv, robustness.csv, tuned.toml, the figures and contest.md."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from hydrocyl.cosim.scenario import load_scenario
from hydrocyl.studies.contest import families
from hydrocyl.studies.contest.fronts import EFFORT, ERROR, best_at, pareto
from hydrocyl.studies.contest.runner import METRICS, Case, ContestResult, cases
from hydrocyl.studies.contest.spec import ContestSpec
from hydrocyl.studies.output_files import replacing, write_json

FRONT_COLUMNS = ("plant", "scenario", "noise", "controller", "setting", "position_error_rms_m",
                 "valve_total_variation", "valve_total_variation_per_s", "position_error_max_m",
                 "time_in_saturation_s", "lockup_episodes", "status", "stage",
                 "search_budget_per_s", "best_at_budget_per_s", "family_front", "overall_front")
ROBUSTNESS_COLUMNS = ("controller", "plant", "scenario", "noise", "sample", "position_error_rms_m",
                      "status", "position_error_max_m", "time_in_saturation_s",
                      "valve_total_variation", "setting")
# The families in the tables' and figures' order: the paper's three, its model-based
# bounds, then the baselines.
ORDER = ("varying", "fixed", "none", "model_rough", "model_exact", "pid", "feedforward")
ADAPTIVE = ("varying", "fixed")
BOUND = "model_exact"  # the exact plant and the measured disturbance: a bound, not a rival
RUN_FILE = "contest_run.json"  # how the run went: its time, runs and executor (read by --rewrite)


def _ordered(spec: ContestSpec) -> list[str]:
    return [m for m in ORDER if m in spec.families] + [m for m in spec.families if m not in ORDER]


def _text(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def mark_fronts(spec: ContestSpec, result: ContestResult) -> None:
    """Each row's best_at_budget_per_s, family_front and overall_front."""
    for case in cases(spec):
        in_case = [r for r in result.rows if r["case"] == case]
        searched = [r for r in in_case if r["stage"] != "ziegler_nichols"]
        overall = pareto(searched)
        for mode in spec.families:
            rows = [r for r in searched if r["controller"] == mode]
            front = pareto(rows)
            for row in rows:
                row["family_front"] = row["index"] in front
                row["overall_front"] = row["index"] in overall
                row["best_at_budget_per_s"] = ""
            for budget in spec.budgets:
                best = best_at(rows, budget)
                if best is not None:
                    best["best_at_budget_per_s"] = ";".join(
                        filter(None, (best["best_at_budget_per_s"], f"{budget:g}")))
        for row in in_case:
            row.setdefault("family_front", False)
            row.setdefault("overall_front", False)
            row.setdefault("best_at_budget_per_s", "")


def write_csv(path: Path, columns: tuple[str, ...], extra: list[str], rows: list[dict]) -> Path:
    def lines():
        yield columns + tuple(extra)
        for row in rows:
            yield [_text(row.get(c)) for c in columns] + [_text(row.get(c)) for c in extra]
    with replacing(path) as f:
        csv.writer(f, lineterminator="\n").writerows(lines())
    return path


def write_fronts(spec: ContestSpec, result: ContestResult, path: Path) -> Path:
    names = list(dict.fromkeys(d.name for dims in spec.families.values() for d in dims))
    rows = [r | r["parameters"] for r in result.rows]
    return write_csv(path, FRONT_COLUMNS, names, rows)


def write_robustness(spec: ContestSpec, result: ContestResult, path: Path) -> Path:
    return write_csv(path, ROBUSTNESS_COLUMNS, list(spec.robustness_ranges), result.robustness)


def tuned_settings(spec: ContestSpec, result: ContestResult) -> list[dict]:
    """Each case's, family's and budget's best (none where no setting keeps within it)."""
    tuned = []
    for case in cases(spec):
        for mode in _ordered(spec):
            rows = [r for r in result.rows if r["case"] == case and r["controller"] == mode
                    and r["stage"] != "ziegler_nichols"]
            for budget in spec.budgets:
                best = best_at(rows, budget)
                if best is not None:
                    tuned.append({"case": case, "controller": mode, "budget": budget, "row": best})
    return tuned


def _toml_value(value) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(float(value)) if isinstance(value, float) else repr(value)


def write_tuned(spec: ContestSpec, result: ContestResult, path: Path) -> Path:
    """tuned.toml: per case, family and budget, the tuned setting as the scenario keys to set
    (``hydrocyl run SCENARIO --mode MODE --set KEY=VALUE ...``, the plant's and noise case's
    keys besides) and what it measured."""
    lines = ["# The contest's tuned settings (hydrocyl contest, docs/contest.md): per plant, scenario,",
             "# noise case, controller family and effort budget (valve total variation per second),",
             "# the setting of least RMS position error within the budget. `set` holds the scenario",
             "# keys of the setting (hydrocyl run SCENARIO --mode MODE --set KEY=VALUE ...).", ""]
    for entry in tuned_settings(spec, result):
        case, row = entry["case"], entry["row"]
        lines.append("[[tuned]]")
        for key, value in (("plant", case.plant), ("scenario", case.scenario), ("noise", case.noise),
                           ("controller", entry["controller"]), ("budget_per_s", entry["budget"]),
                           ("setting", row["setting"]),
                           ("position_error_rms_m", row[ERROR]),
                           ("valve_total_variation_per_s", row[EFFORT])):
            lines.append(f"{key} = {_toml_value(value)}")
        delta = load_scenario(case.scenario).controller.delta
        keys = families.controller_keys(entry["controller"], row["parameters"], delta)
        lines.append("set = { " + ", ".join(f'"{k}" = {_toml_value(v)}' for k, v in keys.items()) + " }")
        lines.append("")
    with replacing(path) as f:
        f.write("\n".join(lines))
    return path


def _mm(value: float) -> str:
    return f"{value * 1e3:.3g}"


def _front_segments(rows: list[dict]) -> list[str]:
    """Which family holds the overall front, from which effort to which (1/s)."""
    front = sorted((r for r in rows if r.get("overall_front")), key=lambda r: r[EFFORT])
    segments = []
    for row in front:
        if segments and segments[-1][0] == row["controller"]:
            segments[-1][2] = row[EFFORT]
        else:
            segments.append([row["controller"], row[EFFORT], row[EFFORT]])
    return [f"{mode} {low:.3g}-{high:.3g}" for mode, low, high in segments]


def findings(spec: ContestSpec, result: ContestResult) -> list[str]:
    """contest.md's lines: the best per budget, the fronts' holders, Ziegler-Nichols, robustness."""
    modes = _ordered(spec)
    lines = ["# The contest of controllers", "",
             f"Written by `hydrocyl contest` from `{Path(spec.source).name}` (seed {spec.seed}): "
             f"{result.runs} closed-loop runs in {result.seconds:.0f} s on the {result.executor}. "
             f"Every family: {spec.search_runs} runs of seeded search per case ({spec.initial} "
             f"Latin-hypercube settings, {spec.rounds} rounds of {spec.per_budget} steps per budget), "
             f"then its poles or feedback gains of each budget's best scaled by "
             f"{', '.join(f'{f:g}' for f in spec.scalings)}. Control delay "
             f"{spec.control_delay} periods.", "",
             "## Best RMS position error (mm) within each effort budget", "",
             "Effort: the valve signal's total variation per second of run (1/s). A dash: no "
             "setting of the family keeps within the budget. `ratio`: the best of varying and "
             "fixed (the paper's method) over the best of the others; below 1 the paper's "
             "method wins. `ratio without model_exact`: the same against the others but "
             "model_exact, which has the exact plant and the measured disturbance (the bound a "
             "perfect model gives, not a controller one can build).", ""]
    for plant in spec.plants:
        for noise in spec.noise_cases:
            lines += [f"### {plant} plant, noise {noise}", "",
                      "| scenario | budget (1/s) | " + " | ".join(modes) + " | best | best without model_exact | ratio | ratio without model_exact |",
                      "|---|---|" + "---|" * (len(modes) + 4)]
            for scenario in spec.scenarios:
                rows = [r for r in result.rows if (r["plant"], r["scenario"], r["noise"]) == (plant, scenario, noise)
                        and r["stage"] != "ziegler_nichols"]
                for budget in spec.budgets:
                    bests = {m: best_at([r for r in rows if r["controller"] == m], budget) for m in modes}
                    cells = [_mm(b[ERROR]) if b else "-" for b in bests.values()]
                    found = {m: b[ERROR] for m, b in bests.items() if b}
                    winner = min(found, key=found.get) if found else "-"
                    buildable = {m: v for m, v in found.items() if m != BOUND}
                    runner_up = min(buildable, key=buildable.get) if buildable else "-"
                    ours = [found[m] for m in ADAPTIVE if m in found]
                    ratios = []
                    for excluded in (ADAPTIVE, ADAPTIVE + (BOUND,)):
                        others = [v for m, v in found.items() if m not in excluded]
                        ratios.append(f"{min(ours) / min(others):.3g}" if ours and others else "-")
                    lines.append(f"| {scenario} | {budget:g} | " + " | ".join(cells)
                                 + f" | {winner} | {runner_up} | " + " | ".join(ratios) + " |")
            lines.append("")
    lines += ["## Who holds the overall front", "",
              "Per case, the families whose settings make up the front of all families' settings "
              "(error against effort), with the effort range (1/s) each holds, in increasing effort.", ""]
    for case in cases(spec):
        rows = [r for r in result.rows if r["case"] == case]
        lines.append(f"- {case.plant} {case.scenario} {case.noise}: " + "; ".join(_front_segments(rows)))
    lines += ["", "## The Ziegler-Nichols PID (one labelled point, not searched)", "",
              "| plant | scenario | noise | RMS error (mm) | effort (1/s) | status |", "|---|---|---|---|---|---|"]
    for row in result.rows:
        if row["stage"] == "ziegler_nichols":
            lines.append(f"| {row['plant']} | {row['scenario']} | {row['noise']} | "
                         f"{_mm(row.get(ERROR, math.nan))} | {row.get(EFFORT, math.nan):.3g} | {row['status']} |")
    lines += ["", f"## Robustness: {spec.samples} sampled plants per scenario, rough model fixed", "",
              f"Each family at its setting tuned for {spec.robustness_budget:g} 1/s in the "
              f"{spec.robustness_noise} case; every plant parameter drawn uniformly within "
              + ", ".join(f"{k} ±{v:.0%}" for k, v in spec.robustness_ranges.items())
              + f". Diverged: failed, or a position error above {spec.diverged_error * 1e3:g} mm; "
              f"saturated: |U| at U_max more than {spec.saturated_share:.0%} of the run. RMS error "
              "in mm over the runs that did not diverge (the saturated ones included). "
              "model_exact knows each sampled plant: it is the bound, not a rival.", "",
              "| plant | scenario | controller | median | 90 % | worst | diverged | saturated | runs |",
              "|---|---|---|---|---|---|---|---|---|"]
    for plant in spec.plants:
        for scenario in spec.scenarios:
            for mode in modes:
                rows = [r for r in result.robustness if (r["plant"], r["scenario"], r["controller"]) == (plant, scenario, mode)]
                if not rows:
                    lines.append(f"| {plant} | {scenario} | {mode} | no setting within the budget | | | | | 0 |")
                    continue
                ok = np.array([r[ERROR] for r in rows if r["status"] != "diverged"])
                stats = [_mm(float(np.median(ok))), _mm(float(np.quantile(ok, 0.9))), _mm(float(ok.max()))] \
                    if ok.size else ["-"] * 3
                counts = [sum(r["status"] == s for r in rows) for s in ("diverged", "saturated")]
                lines.append(f"| {plant} | {scenario} | {mode} | " + " | ".join(stats)
                             + f" | {counts[0]} | {counts[1]} | {len(rows)} |")
    return lines


def write_findings(spec: ContestSpec, result: ContestResult, path: Path) -> Path:
    with replacing(path) as f:
        f.write("\n".join(findings(spec, result)) + "\n")
    return path


def plot_fronts(spec: ContestSpec, result: ContestResult, plant: str, noise: str, path: Path) -> Path:
    """One panel per scenario: every evaluated setting (dots), each family's front (line), the
    Ziegler-Nichols PID (cross) and the budgets (dotted verticals); log-log."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes = _ordered(spec)
    colours = dict(zip(modes, plt.get_cmap("tab10").colors))
    figure, axes = plt.subplots(1, len(spec.scenarios), squeeze=False,
                                figsize=(5.0 * len(spec.scenarios), 4.2))
    for axis, scenario in zip(axes[0], spec.scenarios):
        rows = [r for r in result.rows if (r["plant"], r["scenario"], r["noise"]) == (plant, scenario, noise)
                and r.get("status") == "completed"]
        for mode in modes:
            mine = [r for r in rows if r["controller"] == mode and r["stage"] != "ziegler_nichols"]
            axis.scatter([r[EFFORT] for r in mine], [r[ERROR] for r in mine], s=5, alpha=0.25,
                         color=colours[mode])
            front = sorted((r for r in mine if r.get("family_front")), key=lambda r: r[EFFORT])
            axis.plot([r[EFFORT] for r in front], [r[ERROR] for r in front], "-o", ms=2.5,
                      color=colours[mode], label=mode)
        for row in rows:
            if row["stage"] == "ziegler_nichols":
                axis.plot(row[EFFORT], row[ERROR], "kx", ms=8, label="pid (Ziegler-Nichols)")
        for budget in spec.budgets:
            axis.axvline(budget, color="grey", ls=":", lw=0.8)
        axis.set(xscale="log", yscale="log", xlabel="valve total variation per second (1/s)",
                 ylabel="RMS position error (m)", title=f"{scenario}, {plant} plant, noise {noise}")
        axis.grid(True, which="major", alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="best")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def plot_robustness(spec: ContestSpec, result: ContestResult, path: Path) -> Path:
    """RMS error over the sampled plants per family (box plots; diverged runs left out), one
    panel per plant and scenario."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes = _ordered(spec)
    panels = [(p, s) for p in spec.plants for s in spec.scenarios]
    figure, axes = plt.subplots(len(spec.plants), len(spec.scenarios), squeeze=False,
                                figsize=(4.6 * len(spec.scenarios), 3.8 * len(spec.plants)))
    for axis, (plant, scenario) in zip(axes.flat, panels):
        data, names = [], []
        for mode in modes:
            values = [r[ERROR] for r in result.robustness if (r["plant"], r["scenario"], r["controller"])
                      == (plant, scenario, mode) and r["status"] != "diverged"]
            if values:
                data.append(values)
                names.append(mode)
        if data:
            axis.boxplot(data, whis=(0, 100))
            axis.set_xticks(range(1, len(names) + 1), names, rotation=40, fontsize=7)
        axis.set(yscale="log", ylabel="RMS position error (m)", title=f"{scenario}, {plant} plant")
        axis.grid(True, axis="y", alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def write_all(spec: ContestSpec, result: ContestResult, out: Path) -> list[Path]:
    """Every file of the contest in ``out``."""
    mark_fronts(spec, result)
    write_json({"seconds": result.seconds, "runs": result.runs, "workers": result.workers,
                "executor": result.executor}, out / RUN_FILE)
    written = [out / RUN_FILE, write_fronts(spec, result, out / "fronts.csv"),
               write_robustness(spec, result, out / "robustness.csv"),
               write_tuned(spec, result, out / "tuned.toml"),
               write_findings(spec, result, out / "contest.md")]
    for plant in spec.plants:
        for noise in spec.noise_cases:
            written.append(plot_fronts(spec, result, plant, noise, out / f"fronts_{plant}_{noise}.png"))
    if result.robustness:
        written.append(plot_robustness(spec, result, out / "robustness.png"))
    return written


def read_result(spec: ContestSpec, out: Path) -> ContestResult:
    """The result that wrote ``out``'s fronts.csv, robustness.csv and contest_run.json, as
    write_all had it (floats are written exactly), for writing the reports again."""
    numbers = {name.replace(".", "_") for name in METRICS} | {"valve_total_variation_per_s"}

    def value(key: str, text: str):
        if key == "lockup_episodes" and text:
            return int(text)
        return float(text) if text and (key in numbers or key in parameters) else (
            math.nan if key in numbers else text)

    def rows_of(name: str, extra: set[str]) -> list[dict]:
        with open(out / name, newline="") as f:
            rows = list(csv.DictReader(f))
        result = []
        for index, row in enumerate(rows):
            row = {k: (float(v) if k in extra and v else value(k, v)) for k, v in row.items()}
            row["case"] = Case(row["plant"], row["scenario"], row["noise"])
            row["index"] = index
            result.append(row)
        return result

    parameters = {d.name for dims in spec.families.values() for d in dims}
    rows = rows_of("fronts.csv", {"search_budget_per_s"})
    for row in rows:
        names = [d.name for d in spec.families[row["controller"]]]
        row["parameters"] = {} if row["stage"] == "ziegler_nichols" else {n: row[n] for n in names}
        row["search_budget_per_s"] = row["search_budget_per_s"] or None
        for key in ("family_front", "overall_front", "best_at_budget_per_s"):
            del row[key]
    robustness = rows_of("robustness.csv", set(spec.robustness_ranges))
    for row in robustness:
        row["sample"] = int(row["sample"])
    run = json.loads((out / RUN_FILE).read_text())
    return ContestResult(rows=rows, robustness=robustness, seconds=run["seconds"], runs=run["runs"],
                         workers=run["workers"], executor=run["executor"])
