"""The contest file (models/contest/contest.toml): cases, budgets, search, robustness."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from hydrocyl.control.controller import MODES
from hydrocyl.cosim.scenario import NOISE_CASES, ScenarioError, read_toml, scenario_path
from hydrocyl.errors import UserError
from hydrocyl.models import parameters

CONTEST_FILE = Path(parameters.__file__).with_name("contest") / "contest.toml"
SCALES = ("log", "linear")


class ContestError(UserError):
    """A contest file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class Dimension:
    """One searched parameter: its range and whether the search is uniform in its logarithm."""

    name: str
    low: float
    high: float
    log: bool

    def value(self, u: float) -> float:
        """The parameter at the unit-cube coordinate u in [0, 1]."""
        if self.log:
            return self.low * (self.high / self.low) ** u
        return self.low + (self.high - self.low) * u


@dataclass(frozen=True)
class ContestSpec:
    source: str
    seed: int
    scenarios: tuple[str, ...]
    plants: dict[str, str]
    noise_cases: tuple[str, ...]
    control_delay: int
    budgets: tuple[float, ...]
    initial: int
    rounds: int
    per_budget: int
    step: float
    scalings: tuple[float, ...]
    families: dict[str, tuple[Dimension, ...]]
    robustness_budget: float
    robustness_noise: str
    samples: int
    saturated_share: float
    diverged_error: float
    robustness_ranges: dict[str, float]

    @property
    def search_runs(self) -> int:
        """The runs of every family's seeded search, per case (the same for every family)."""
        return self.initial + self.rounds * self.per_budget * len(self.budgets)


def load_contest(path: str | Path = CONTEST_FILE, quick: bool = False) -> ContestSpec:
    """The validated contest file; ``quick``: its [quick] table laid over it."""
    path = Path(path)
    raw = read_toml(path, ContestError)
    where = str(path)

    def fail(key: str, message: str):
        raise ContestError(f"{where}: {key}: {message}")

    def get(table: dict, key: str, kind, prefix: str = ""):
        if key not in table:
            fail(prefix + key, "missing")
        value = table[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or isinstance(value, bool):
            fail(prefix + key, f"must be {kind.__name__}, not {type(value).__name__}")
        return value

    search, robustness = get(raw, "search", dict), get(raw, "robustness", dict)
    quick_table = get(raw, "quick", dict) if quick else {}
    top = raw | {k: v for k, v in quick_table.items() if k in raw}
    search = search | {k: v for k, v in quick_table.items() if k in search}
    robustness = robustness | {k: v for k, v in quick_table.items() if k in robustness}
    space = get(raw, "space", dict)
    dimensions = {}
    for name, entry in space.items():
        if (not isinstance(entry, list) or len(entry) != 3 or entry[2] not in SCALES
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in entry[:2])
                or not entry[0] < entry[1] or (entry[2] == "log" and not entry[0] > 0)):
            fail(f"space.{name}", "must be [low, high, \"log\" or \"linear\"] with low < high "
                 "(low > 0 for log)")
        dimensions[name] = Dimension(name, float(entry[0]), float(entry[1]), entry[2] == "log")
    families = {}
    for mode, names in get(raw, "families", dict).items():
        if mode not in MODES:
            fail(f"families.{mode}", f"not a controller mode ({', '.join(MODES)})")
        unknown = [n for n in names if n not in dimensions]
        if unknown:
            fail(f"families.{mode}", f"{unknown[0]!r} is not in [space]")
        families[mode] = tuple(dimensions[n] for n in names)
    scenarios = tuple(get(top, "scenarios", list))
    for name in scenarios:
        try:
            scenario_path(name)
        except ScenarioError as error:
            fail("scenarios", str(error))
    plants = dict(get(top, "plants", dict))
    for name, base in plants.items():
        if base:
            try:
                scenario_path(base)
            except ScenarioError as error:
                fail(f"plants.{name}", str(error))
    noise_cases = tuple(get(top, "noise_cases", list))
    for case in noise_cases:
        if case not in NOISE_CASES:
            fail("noise_cases", f"{case!r} is none of {', '.join(NOISE_CASES)}")
    budgets = tuple(float(b) for b in get(top, "budgets", list))
    if not budgets or not all(b > 0 for b in budgets) or list(budgets) != sorted(budgets):
        fail("budgets", "must be positive numbers in increasing order")
    spec = ContestSpec(
        source=where, seed=get(raw, "seed", int), scenarios=scenarios, plants=plants,
        noise_cases=noise_cases, control_delay=get(top, "control_delay", int), budgets=budgets,
        initial=get(search, "initial", int, "search."), rounds=get(search, "rounds", int, "search."),
        per_budget=get(search, "per_budget", int, "search."),
        step=get(search, "step", float, "search."),
        scalings=tuple(float(f) for f in get(search, "scalings", list, "search.")),
        families=families,
        robustness_budget=get(robustness, "budget", float, "robustness."),
        robustness_noise=get(robustness, "noise", str, "robustness."),
        samples=get(robustness, "samples", int, "robustness."),
        saturated_share=get(robustness, "saturated_share", float, "robustness."),
        diverged_error=get(robustness, "diverged_error", float, "robustness."),
        robustness_ranges={k: float(v) for k, v in get(robustness, "ranges", dict, "robustness.").items()})
    if spec.robustness_budget not in budgets:
        fail("robustness.budget", f"must be one of the budgets {list(budgets)}")
    if spec.robustness_noise not in noise_cases:
        fail("robustness.noise", f"must be one of the noise cases {list(noise_cases)}")
    for key, r in spec.robustness_ranges.items():
        if not 0 <= r < 1 or not math.isfinite(r):
            fail(f"robustness.ranges.{key}", "must be a relative half-width in [0, 1)")
    if spec.initial < 1 or spec.rounds < 0 or spec.per_budget < 0 or spec.samples < 0:
        fail("search", "initial >= 1, rounds, per_budget and samples >= 0")
    return spec


