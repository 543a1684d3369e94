"""What a fit's optimum says of its own uncertainty: the 95 % intervals from the Jacobian there,
scaled by the residual variance; the correlations, and the parameters poorly identifiable by
them; the residuals against the noise, and a wrong model structure flagged by them.

With J the Jacobian of the scaled residuals in the unknowns x and s^2 = sum(r^2) / (N - n) the
residual variance, cov(x) = s^2 (J^T J)^-1 (a pseudo-inverse: a direction the data do not
determine at all gets an unbounded interval). An interval is x +- Z95 sqrt(cov_jj) mapped to
the parameter's value (so a log-scaled parameter's interval is asymmetric and stays positive).
"""
from __future__ import annotations

import math

import numpy as np

from hydrocyl.studies.identification.fit import FitOutcome

Z95 = 1.959963984540054  # the normal quantile of 0.975 (N - n is thousands: Student's t is the same)
# |correlation| above this: the pair is reported poorly identifiable (their intervals are wide
# along a ridge of the cost the data do not resolve)
CORRELATION_LIMIT = 0.95
# A signal's residual RMS above this many times its noise level: the model does not explain the
# data (a wrong structure), since with the right structure and noise level the ratio is 1 within
# a few per cent for recordings of thousands of samples (docs/identification.md, measured).
STRUCTURE_LIMIT = 1.3


def covariance(outcome: FitOutcome) -> tuple[np.ndarray, float]:
    """cov(x) and the residual variance s^2."""
    J, r = outcome.jacobian, outcome.residuals
    dof = max(len(r) - J.shape[1], 1)
    variance = float(r @ r) / dof
    _, singular, vt = np.linalg.svd(J, full_matrices=False)
    keep = singular > singular[0] * 1e-12
    inverse = (vt[keep].T / singular[keep] ** 2) @ vt[keep]
    inverse[:, ~_determined(vt, keep)] = np.inf
    return variance * inverse, variance


def _determined(vt: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Unknowns the kept singular directions reach (all of them unless J is rank deficient)."""
    if keep.all():
        return np.ones(vt.shape[1], dtype=bool)
    return np.abs(vt[~keep]).max(axis=0) < 1e-6


def correlation(cov: np.ndarray) -> np.ndarray:
    sd = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    return np.where(np.isfinite(corr), corr, 0.0)


def analyse(outcome: FitOutcome) -> dict:
    """Intervals, correlations, poorly identifiable pairs, residuals and the structure flag."""
    problem = outcome.problem
    cov, variance = covariance(outcome)
    corr = correlation(cov)
    labels = problem.labels()
    estimates = {}
    for j, (label, unknown) in enumerate(zip(labels, problem.unknowns)):
        half = Z95 * math.sqrt(cov[j, j]) if math.isfinite(cov[j, j]) else math.inf
        low, high = unknown.interval(float(outcome.x[j]), half)
        estimates[label] = {"value": unknown.value(float(outcome.x[j])), "ci95": [low, high],
                            "start": unknown.start}
    pairs = [{"parameters": [labels[i], labels[j]], "correlation": float(corr[i, j])}
             for i in range(len(labels)) for j in range(i + 1, len(labels))
             if abs(corr[i, j]) > CORRELATION_LIMIT]
    residuals, structure = residual_check(outcome)
    return {"estimates": estimates, "intervals": {"method": "jacobian"}, "labels": labels,
            "correlation": corr.tolist(),
            "poorly_identifiable": pairs, "residual_variance": variance, "residuals": residuals,
            "structure": structure}


def residual_check(outcome: FitOutcome) -> tuple[dict, dict]:
    """The residuals by recording and signal, against the noise; the structure flag of the worst."""
    residuals, offset = {}, 0
    for experiment, noise in zip(outcome.problem.experiments, outcome.problem.noise):
        signals = {}
        for name in experiment.measured:
            part = outcome.residuals[offset:offset + experiment.rows - 1]
            offset += experiment.rows - 1
            rms_ratio = float(np.sqrt(np.mean(part ** 2)))
            signals[name] = {"rms": rms_ratio * noise[name], "noise": noise[name],
                             "rms_over_noise": rms_ratio,
                             "lag1_autocorrelation": _lag1(part)}
        residuals[experiment.name] = signals
    worst = max(((e, s, v["rms_over_noise"]) for e, signals in residuals.items()
                 for s, v in signals.items()), key=lambda item: item[2])
    return residuals, {"flagged": worst[2] > STRUCTURE_LIMIT, "limit": STRUCTURE_LIMIT,
                       "worst": {"experiment": worst[0], "signal": worst[1], "rms_over_noise": worst[2]}}


def _lag1(part: np.ndarray) -> float:
    centred = part - part.mean()
    denominator = float(centred @ centred)
    return float(centred[1:] @ centred[:-1]) / denominator if denominator > 0 else 0.0
