"""The per-trial scores the tables and figures aggregate: one number per finished trial."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from qarl_bench.report import aggregate
from qarl_bench.report.data import ReportData, TrialRecord


@dataclass(frozen=True)
class Measure:
    key: str
    label: str
    score: Callable[[TrialRecord], float]
    absent: str = "not measured"  # why a cell of it can be empty ("–")


def main_measures(data: ReportData, alpha: float) -> list[Measure]:
    """Nominal, vs own adversary, vs best response, and the sweep summaries over every swept point."""

    def summary(name: str) -> Callable[[TrialRecord], float]:
        def score(t: TrialRecord) -> float:
            points = data.all_sweeps(t)
            if not len(points):
                return np.nan
            return float(aggregate.robustness_summary(np.arange(len(points)), points, alpha)[name])

        return score

    sweep = "no sweep evaluated"
    return [
        Measure("nominal", "nominal", lambda t: data.point_score(t, "nominal"),
                "no nominal evaluation (evaluation.nominal: false)"),
        Measure("adversary", "vs adversary", lambda t: data.point_score(t, "adversary"),
                "no trained adversary to evaluate against"),
        Measure("best_response", "vs best response", lambda t: data.point_score(t, "best_response"),
                "no best response trained (evaluation.best_response not set)"),
        Measure("sweep_mean", "sweep mean", summary("mean"), sweep),
        Measure("sweep_worst", "sweep worst", summary("worst"), sweep),
        Measure("sweep_cvar", f"sweep CVaR({alpha:g})", summary("cvar"), sweep),
    ]


def sweep_measures(data: ReportData, parameter: str, alpha: float) -> list[Measure]:
    def summary(name: str) -> Callable[[TrialRecord], float]:
        def score(t: TrialRecord) -> float:
            values, returns = data.sweep(t, parameter)
            if not len(values):
                return np.nan
            return float(aggregate.robustness_summary(values, returns, alpha)[name])

        return score

    return [Measure("mean", "mean", summary("mean")), Measure("worst", "worst", summary("worst")),
            Measure("cvar", f"CVaR({alpha:g})", summary("cvar")),
            Measure("area", "area / range", summary("area"))]


def grid_measures(data: ReportData, alpha: float) -> list[Measure]:
    def summary(name: str) -> Callable[[TrialRecord], float]:
        def score(t: TrialRecord) -> float:
            v1, v2, returns = data.grid(t)
            if not returns.size:
                return np.nan
            return float(aggregate.grid_summary(v1, v2, returns, alpha)[name])

        return score

    return [Measure("mean", "mean", summary("mean")), Measure("worst", "worst", summary("worst")),
            Measure("cvar", f"CVaR({alpha:g})", summary("cvar")),
            Measure("area", "area / range", summary("area"))]


def comparison_measures(data: ReportData, alpha: float) -> list[Measure]:
    """What the probability of improvement and the normalised aggregate compare."""
    main = {m.key: m for m in main_measures(data, alpha)}
    grid = {m.key: m for m in grid_measures(data, alpha)}
    return [main["nominal"], main["adversary"], main["best_response"], main["sweep_mean"],
            main["sweep_cvar"],
            Measure("grid_mean", "grid mean", grid["mean"].score, "no grid evaluated")]
