"""``hydrocyl contest``: every controller family tuned to its best by the same seeded search,
compared as accuracy against valve effort, then over sampled plants (docs/contest.md).

The contest file (models/contest/contest.toml; ``spec``) names the cases (scenarios, plants,
noise cases), the effort budgets, the search and the robustness study; ``families`` turns a
family's search-space point into scenario keys; ``fronts`` picks each budget's best and the
Pareto fronts; ``runner`` carries out the stages on the sweeps' executors (local pool, Dask);
``report`` writes fronts.csv, robustness.csv, tuned.toml, contest.md and the figures."""
from hydrocyl.studies.contest.report import read_result, write_all
from hydrocyl.studies.contest.runner import ContestResult, planned_runs, run_contest
from hydrocyl.studies.contest.spec import CONTEST_FILE, ContestError, ContestSpec, load_contest

__all__ = ["CONTEST_FILE", "ContestError", "ContestResult", "ContestSpec", "load_contest",
           "planned_runs", "read_result", "run_contest", "write_all"]
