"""Accuracy against effort: the budgets' best settings and the Pareto fronts.

A setting is feasible at a budget when its run completed and its valve total variation per
second is at most the budget; the best at a budget is the feasible one of least RMS position
error (the first asked for among equals). A setting is on a front when no other completed one
has both an error and an effort at most its own, one of them lower."""
from __future__ import annotations

import math

ERROR, EFFORT = "position_error_rms_m", "valve_total_variation_per_s"


def _valid(row: dict) -> bool:
    return (row.get("status") == "completed" and math.isfinite(row.get(ERROR, math.nan))
            and math.isfinite(row.get(EFFORT, math.nan)))


def best_at(rows: list[dict], budget: float) -> dict | None:
    """The best of ``rows`` at the budget (1/s), or None when none is feasible."""
    feasible = [r for r in rows if _valid(r) and r[EFFORT] <= budget]
    return min(feasible, key=lambda r: (r[ERROR], r["index"])) if feasible else None


def pareto(rows: list[dict]) -> set[int]:
    """The indices (``row["index"]``) of the rows on the front of ``rows``."""
    points = sorted((r[EFFORT], r[ERROR], r["index"]) for r in rows if _valid(r))
    front, least_error = set(), math.inf
    for effort, error, index in points:
        if error < least_error:
            front.add(index)
            least_error = error
    return front

