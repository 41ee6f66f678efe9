"""The robustness matrix of ``evaluation.threats``: rows algorithm x trained-against kind (per task),
columns evaluated-against kind x {random, best response}, beside the nominal return.

A trial's task is its environment's ``task``; the kind it trained against is its environment's
adversary kind when it has its own final adversary (a row of kind "adversary"), else "none" (an
algorithm without an adversary player, such as SAC, or a run with ``evaluation.adversary: false``).
"""

from __future__ import annotations

import numpy as np

from qarl_bench.report.context import ReportContext
from qarl_bench.report.data import TrialRecord

RANDOM, BEST = "threat_random", "threat_best_response"


def task_of(t: TrialRecord) -> str:
    env = t.config.get("environment", {})
    return str(env.get("task") or t.environment)


def trained_against(ctx: ReportContext, t: TrialRecord) -> str:
    if not ctx.data.rows(t, "adversary"):
        return "none"
    adversary = t.config.get("environment", {}).get("adversary") or {}
    return str(adversary.get("kind", "force"))


def threat_labels(ctx: ReportContext) -> list[str]:
    """The evaluated-against kinds, by the index they were listed at."""
    found: dict[int, str] = {}
    for t in ctx.data.trials:
        for r in ctx.data.rows(t, RANDOM) + ctx.data.rows(t, BEST):
            found.setdefault(r.point, str(r.parameter_1))
    return [found[i] for i in sorted(found)]


def _score(ctx: ReportContext, t: TrialRecord, kind: str, point: int) -> float:
    return ctx.data.point_score(t, kind, point)


def cells(ctx: ReportContext) -> list[tuple[str, str, str, list[TrialRecord]]]:
    """(task, algorithm, trained-against kind, finished trials) of every matrix row, in order."""
    groups: dict[tuple[str, str, str], list[TrialRecord]] = {}
    for t in ctx.data.trials:
        if t.done and (ctx.data.rows(t, RANDOM) or ctx.data.rows(t, BEST)):
            groups.setdefault((task_of(t), t.algorithm, trained_against(ctx, t)), []).append(t)
    order = {a: i for i, a in enumerate(ctx.data.algorithms())}
    keys = sorted(groups, key=lambda k: (k[0], order.get(k[1], len(order)), k[1], k[2] != "none",
                                         k[2]))
    return [(*k, sorted(groups[k], key=lambda t: (t.seed, t.id))) for k in keys]


def _columns(labels: list[str]) -> list[tuple[str, str, int]]:
    """(column title, evaluation kind, point) of every value column."""
    out = [("nominal", "nominal", 0)]
    for i, label in enumerate(labels):
        out += [(f"{label}: random", RANDOM, i), (f"{label}: best response", BEST, i)]
    return out


def estimates(ctx: ReportContext):
    """Per matrix row: (task, algorithm, trained, n, [Interval per column]) and the columns."""
    labels = threat_labels(ctx)
    columns = _columns(labels)
    out = []
    for task, alg, trained, trials in cells(ctx):
        ivs = []
        for title, kind, point in columns:
            scores = np.array([[_score(ctx, t, kind, point)] for t in trials])  # (seeds, 1 task)
            ivs.append(ctx.interval(scores, ctx.metric, "threats", task, alg, trained, title))
        out.append((task, alg, trained, len(trials), ivs))
    return out, columns
