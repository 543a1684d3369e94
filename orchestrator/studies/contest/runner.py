"""run_contest: the stages of the contest, each one batch of independent runs on an executor.

1. initial: per case and family, a seeded Latin hypercube of settings (and the Ziegler-Nichols
   PID, one labelled point outside the search);
2. refinement rounds: per budget, Gaussian steps around the budget's best so far;
3. scaling: each budget's best with its poles or feedback gains scaled (families.SCALED);
4. robustness: each family's setting tuned for the robustness budget, on sampled plants.

A run is identified by its case, family and setting: asked for twice, it runs once. Every
random draw comes from a generator seeded by the contest's seed and the names of what it is
for, and the rows are kept in the order they were asked for, so the same contest file gives the
same tables whichever executor ran them and in whatever order the runs finished."""
from __future__ import annotations

import hashlib
import json
import math
import sys
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.stats import qmc

from hydrocyl.cosim.scenario import read_scenario_file, scenario_path
from hydrocyl.models.sensors import data_sheet_noise
from hydrocyl.studies.contest import families
from hydrocyl.studies.contest.fronts import best_at
from hydrocyl.studies.contest.spec import ContestSpec
from hydrocyl.studies.sweep import LostRun, Run, RunContext
from hydrocyl.studies.sweep.runs import base_value
from hydrocyl.studies.sweep.spec import scenario_with

METRICS = ("position_error_rms_m", "position_error_max_m", "valve_total_variation",
           "time_in_saturation_s", "lockup.episodes")


@dataclass(frozen=True)
class Case:
    """One plant, scenario and noise case."""

    plant: str
    scenario: str
    noise: str

    @property
    def name(self) -> str:
        return f"{self.plant}/{self.scenario}/{self.noise}"


@dataclass
class ContestResult:
    """The contest's evaluated settings (rows of fronts.csv, in the order asked for), its
    robustness runs, the wall time and the number of runs carried out."""

    rows: list[dict] = field(default_factory=list)
    robustness: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    runs: int = 0
    workers: int = 1
    executor: str = ""


def seeded(spec: ContestSpec, *names) -> np.random.Generator:
    return np.random.default_rng([spec.seed, *(zlib.crc32(str(n).encode()) for n in names)])


def cases(spec: ContestSpec) -> list[Case]:
    return [Case(plant, scenario, noise) for plant in spec.plants for scenario in spec.scenarios
            for noise in spec.noise_cases]


def planned_runs(spec: ContestSpec) -> int:
    """The most runs the contest carries out (a setting asked for twice runs once)."""
    per_family = spec.search_runs + len(spec.budgets) * len(spec.scalings)
    tuning = len(cases(spec)) * (len(spec.families) * per_family + 1)
    return tuning + len(spec.plants) * len(spec.scenarios) * len(spec.families) * spec.samples


class _Progress:
    """Runs done of the planned total, elapsed time and ETA, a line every ``every`` seconds."""

    def __init__(self, total: int, enabled: bool, every: float = 10.0):
        self.total, self.enabled, self.every = total, enabled, every
        self.done, self.start, self.last = 0, time.monotonic(), 0.0

    def add(self, count: int = 1, final: bool = False) -> None:
        self.done += count
        now = time.monotonic()
        if self.enabled and (final or now - self.last >= self.every):
            self.last = now
            elapsed = now - self.start
            eta = elapsed / self.done * (self.total - self.done) if self.done else math.nan
            print(f"contest: {self.done}/{self.total} runs, {elapsed:.0f} s elapsed, "
                  f"ETA {eta:.0f} s", file=sys.stderr, flush=True)


class _Contest:
    def __init__(self, spec: ContestSpec, executor, fmu: str, progress: bool):
        self.spec, self.executor, self.fmu = spec, executor, str(Path(fmu).resolve())
        self.progress = _Progress(planned_runs(spec), progress)
        self.rows: list[dict] = []
        self.seen: dict[str, dict] = {}
        self.contexts: dict[Case, RunContext] = {}
        self.durations: dict[Case, float] = {}
        self.periods: dict[Case, float] = {}
        self.ran = 0

    # -- the cases' scenarios ----------------------------------------------------------------
    def raw_scenario(self, plant: str, scenario: str) -> dict:
        """The scenario file with the plant's [plant] and [rough_model] tables laid over it."""
        raw = read_scenario_file(scenario_path(scenario))
        base = self.spec.plants[plant]
        if base:
            plant_raw = read_scenario_file(scenario_path(base))
            raw["plant"] = raw.get("plant", {}) | plant_raw.get("plant", {})
            raw["rough_model"] = raw.get("rough_model", {}) | plant_raw.get("rough_model", {})
        return raw

    def context(self, case: Case) -> RunContext:
        if case not in self.contexts:
            overrides = {"controller.control_delay": self.spec.control_delay}
            if case.noise == "all_sensors":
                overrides |= {f"noise.{k}": v for k, v in data_sheet_noise().items()}
            raw = self.raw_scenario(case.plant, case.scenario)
            source = str(scenario_path(case.scenario))
            self.contexts[case] = RunContext(
                sweep=f"contest {case.name}", scenario_raw=raw, scenario_name=case.scenario,
                scenario_source=source, overrides=overrides, metrics=METRICS, fail_above={},
                fmu=self.fmu)
            scenario = scenario_with(raw, overrides, case.scenario, source)
            self.durations[case], self.periods[case] = scenario.duration, scenario.controller.delta
        return self.contexts[case]

    # -- running -----------------------------------------------------------------------------
    def run_batch(self, requests: list[tuple[Case, dict, dict]]) -> list[dict]:
        """Carry out (case, row, scenario keys) requests: each new row gets its run's metrics and
        status; a request for a run already carried out is skipped. Returns the new rows."""
        jobs, new = [], []
        for case, row, keys in requests:
            identity = json.dumps([case.name, row["controller"], row.get("sample"), keys],
                                  sort_keys=True)
            key = hashlib.sha256(identity.encode()).hexdigest()[:16]
            if key in self.seen:
                self.progress.add()
                continue
            self.seen[key] = row
            new.append(row)
            jobs.append((self.context(case), Run(key, row["controller"], case.noise != "none", keys)))
        for (context, run), result in self.executor.run(jobs):
            row = self.seen[run.run_id]
            if isinstance(result, LostRun):
                row |= {"status": "failed", "message": f"lost: {result.message}"}
            else:
                metrics = result["metrics"]
                row |= {name.replace(".", "_"): metrics.get(name, math.nan) for name in METRICS}
                row |= {"status": result["status"], "message": result["message"]}
            self.ran += 1
            self.progress.add()
        return new

    # -- the search --------------------------------------------------------------------------
    def family_rows(self, case: Case, mode: str) -> list[dict]:
        return [r for r in self.rows if r["case"] == case and r["controller"] == mode
                and r["stage"] != "ziegler_nichols"]

    def request(self, case: Case, mode: str, setting: dict | None, stage: str,
                budget: float | None) -> tuple[Case, dict, dict]:
        row = {"case": case, "plant": case.plant, "scenario": case.scenario, "noise": case.noise,
               "controller": mode, "setting": families.label(setting), "parameters": setting or {},
               "stage": stage, "search_budget_per_s": budget, "duration_s": None}
        return case, row, families.controller_keys(mode, setting, self.periods[case])

    def tune(self) -> None:
        spec = self.spec
        requests = []
        for case in cases(spec):
            self.context(case)
            for mode, dimensions in spec.families.items():
                sampler = qmc.LatinHypercube(d=len(dimensions), seed=seeded(spec, case.name, mode))
                for cube in sampler.random(spec.initial):
                    requests.append(self.request(case, mode, families.setting_at(dimensions, cube),
                                                 "initial", None))
            requests.append(self.request(case, "pid", None, "ziegler_nichols", None))
        self.add(requests)
        for round_ in range(spec.rounds):
            requests = []
            for case in cases(spec):
                for mode, dimensions in spec.families.items():
                    for index, budget in enumerate(spec.budgets):
                        centre = self.centre(case, mode, budget)
                        rng = seeded(spec, case.name, mode, round_, index)
                        step = spec.step / 2 ** round_
                        for _ in range(spec.per_budget):
                            cube = np.asarray(families.cube_of(dimensions, centre)) + \
                                rng.normal(0.0, step, len(dimensions))
                            requests.append(self.request(case, mode, families.setting_at(dimensions, cube),
                                                         f"refine_{round_ + 1}", budget))
            self.add(requests)
        requests = []
        for case in cases(spec):
            for mode in spec.families:
                for budget in spec.budgets:
                    best = best_at(self.family_rows(case, mode), budget)
                    if best is None:  # nothing to scale: the planned runs are not needed
                        self.progress.add(len(spec.scalings))
                        continue
                    for factor in spec.scalings:
                        setting = families.scaled(mode, best["parameters"], factor)
                        requests.append(self.request(case, mode, setting, "scaling", budget))
        self.add(requests)

    def centre(self, case: Case, mode: str, budget: float) -> dict:
        """The budget's best so far; where no setting keeps within it, the one of least effort."""
        rows = self.family_rows(case, mode)
        best = best_at(rows, budget)
        if best is None:
            done = [r for r in rows if r["status"] == "completed"] or rows
            best = min(done, key=lambda r: (r.get("valve_total_variation_per_s", math.inf), r["index"]))
        return best["parameters"]

    def add(self, requests) -> None:
        for position, (_, row, _) in enumerate(requests):
            row["index"] = len(self.rows) + position
        new = self.run_batch(requests)
        for row in new:
            row["duration_s"] = self.durations[row["case"]]
            row["valve_total_variation_per_s"] = (row.get("valve_total_variation", math.nan)
                                                  / row["duration_s"])
        self.rows.extend(sorted(new, key=lambda r: r["index"]))

    # -- robustness --------------------------------------------------------------------------
    def robustness(self) -> list[dict]:
        spec = self.spec
        requests = []
        for plant in spec.plants:
            for scenario in spec.scenarios:
                case = Case(plant, scenario, spec.robustness_noise)
                context = self.context(case)
                nominal = scenario_with(context.scenario_raw, context.overrides, scenario,
                                        context.scenario_source)
                # the rough model stays as the nominal scenario has it, every parameter of it
                rough = {f"rough_model.{k}": v for k, v in nominal.rough_model_parameters().items()}
                draws = []
                for key, half_width in spec.robustness_ranges.items():
                    factors = seeded(spec, "robustness", plant, scenario, key).uniform(
                        1.0 - half_width, 1.0 + half_width, spec.samples)
                    draws.append((key, float(base_value(nominal, key)), factors))
                for mode in spec.families:
                    tuned = best_at(self.family_rows(case, mode), spec.robustness_budget)
                    if tuned is None:
                        self.progress.add(spec.samples)
                        continue
                    keys = families.controller_keys(mode, tuned["parameters"], self.periods[case])
                    for sample in range(spec.samples):
                        sampled = {key: value * float(f[sample]) for key, value, f in draws}
                        row = {"case": case, "controller": mode, "plant": plant,
                               "scenario": scenario, "noise": case.noise, "sample": sample,
                               "setting": tuned["setting"], **sampled}
                        requests.append((case, row, keys | rough | sampled))
        rows = self.run_batch(requests)
        for row in rows:
            duration = self.durations[row["case"]]
            row["position_error_rms_m"] = row.get("position_error_rms_m", math.nan)
            if (row["status"] != "completed"
                    or not row.get("position_error_max_m", math.nan) <= spec.diverged_error):
                row["status"] = "diverged"
            elif row["time_in_saturation_s"] > spec.saturated_share * duration:
                row["status"] = "saturated"
        return rows


def run_contest(spec: ContestSpec, executor, *, fmu: str | Path, progress: bool = False) -> ContestResult:
    """Tune every family on every case, then run the robustness study; see the module's doc."""
    start = time.monotonic()
    contest = _Contest(spec, executor, str(fmu), progress)
    contest.tune()
    robustness = contest.robustness()
    contest.progress.add(0, final=True)
    return ContestResult(rows=contest.rows, robustness=robustness,
                         seconds=time.monotonic() - start, runs=contest.ran,
                         workers=getattr(executor, "workers", 1), executor=executor.label)
