"""The QARL paper's claims against a run: each one reproduced, not reproduced at this budget, or
cannot tell, with the test that decided it.

A claim is "algorithm A scores above algorithm B on a measure". The test is the one the report uses
for the comparison at this seed count: below ``ReportContext.min_seeds`` seeds per environment the exact
two-sided (stratified) Mann-Whitney test, from there on the stratified-bootstrap interval of the
probability of improvement; at level 1 - confidence. A significant difference in the claimed
direction reproduces the claim; one in the other direction does not reproduce it at this budget
(the words give the run's share of the paper profile's env steps per trial, its tasks and seeds,
unless the run is the paper profile itself); no significant difference cannot tell.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from qarl_bench.report import aggregate
from qarl_bench.report.about import (
    PAPER_PROFILE,
    _common,
    _manifests,
    _n_seeds,
    _profile_budgets,
    _steps,
)
from qarl_bench.report.context import ReportContext, Section, Table
from qarl_bench.report.measures import comparison_measures

REPRODUCED = "reproduced"
NOT_AT_BUDGET = "not reproduced at this budget"
NOT_REPRODUCED = "not reproduced"
CANNOT_TELL = "cannot tell"


@dataclass(frozen=True)
class Claim:
    text: str  # as the paper (or its secondary source) states it
    above: str  # algorithm label claimed higher
    below: str
    measures: tuple[str, ...]  # comparison measure keys (report.measures.comparison_measures)


ROBUSTNESS = ("best_response", "sweep_mean", "sweep_cvar", "grid_mean")
# docs/../PAPER.md: "over 15 tasks, relative to SAC, QARL +4.2% nominal performance and +48.7%
# robustness; RARL, MixedNE-LD and CAT fall below SAC on nominal performance"; QARL is proposed as
# more robust than RARL, the adversarial method it extends.
CLAIMS = (
    Claim("QARL above SAC in nominal performance (+4.2% over 15 tasks)", "qarl", "sac",
          ("nominal",)),
    Claim("QARL above SAC in robustness (+48.7% over 15 tasks)", "qarl", "sac", ROBUSTNESS),
    Claim("RARL below SAC in nominal performance", "sac", "rarl", ("nominal",)),
    Claim("QARL above RARL in robustness", "qarl", "rarl", ROBUSTNESS),
)


@dataclass(frozen=True)
class Verdict:
    claim: Claim
    measure: str  # its label
    verdict: str  # REPRODUCED, NOT_AT_BUDGET, NOT_REPRODUCED or CANNOT_TELL
    words: str  # the verdict with its budget words
    test: str  # the test that decided it, with its numbers


def _paper_tasks(manifest: dict[str, Any], paper: dict[str, Any]) -> int | None:
    """The paper profile's task count: recorded in the manifest's profile budgets, else read from
    the suite file when it is still there."""
    if isinstance(paper.get("tasks"), int):
        return paper["tasks"]
    suite_file = manifest.get("suite_file")
    if suite_file and Path(suite_file).is_file():
        from qarl_bench.run.manifest import profile_budgets

        found = profile_budgets(Path(suite_file)).get(PAPER_PROFILE, {}).get("tasks")
        return found if isinstance(found, int) else None
    return None


def budget_words(ctx: ReportContext) -> str | None:
    """'(6.0% of the paper profile's env steps per trial, 1 of 15 tasks, 4 of 5 seeds)', or None
    when every run is the paper profile at its full budget; what is unknown is said so."""
    parts = []
    tasks = len(ctx.data.environments())
    for name, manifest in _manifests(ctx) or [("", {})]:
        if manifest.get("profile") == PAPER_PROFILE:
            continue
        paper = _profile_budgets(manifest).get(PAPER_PROFILE) if manifest else None
        if not isinstance(paper, dict):
            parts.append("the paper profile's budget is not recorded")
            continue
        trials = [t for t in ctx.data.trials if t.run == name]
        budget = _common([t.config.get("budget") for t in trials if t.config.get("budget")])
        ours, theirs = _steps(budget or {}), _steps(paper.get("budget") or {})
        if ours is not None and theirs:
            parts.append(f"{ours / theirs:.1%} of the paper profile's env steps per trial")
        paper_tasks = _paper_tasks(manifest, paper)
        parts.append(f"{tasks} of {paper_tasks} tasks" if paper_tasks else f"{tasks} task(s)")
        seeds, paper_seeds = len({t.seed for t in trials}), _n_seeds(paper.get("seeds"))
        parts.append(f"{seeds} of {paper_seeds} seeds" if paper_seeds else f"{seeds} seeds")
    return f"({', '.join(dict.fromkeys(parts))})" if parts else None


def judge(ctx: ReportContext, claim: Claim, measure, budget: str | None) -> Verdict | None:
    """One claim on one measure; None when either algorithm has no score of it."""
    data, c = ctx.data, ctx.config
    envs = data.environments()
    x, y = data.matrix(claim.above, envs, measure.score), data.matrix(claim.below, envs, measure.score)
    pairs = aggregate._paired_tasks(x, y)
    if not pairs:
        return None
    alpha = 1 - c.confidence
    level = f"{alpha:g} level"
    small = min(min(len(a), len(b)) for a, b in pairs) < ctx.min_seeds
    env_words = f"{len(pairs)} env" if len(pairs) > 1 else envs[0] if len(envs) == 1 else "1 env"
    if small:
        test = aggregate.rank_test(x, y, c.confidence)
        p_words = f"p = {test.p:.3f}" if test.p >= 0.001 else f"p = {test.p:.1e}"
        stratified = "stratified " if test.n_tasks > 1 else ""
        how = "exact" if test.exact else "normal-approximation"
        decided = (f"{how} two-sided {stratified}Mann-Whitney U, {test.n_x} vs {test.n_y} seeds "
                   f"({env_words}): P({claim.above} > {claim.below}) = {test.probability:.2f}, "
                   f"{p_words} at the {level}")
        if test.p < alpha:
            direction = test.probability > 0.5
        else:
            direction = None
            if test.min_p >= alpha:
                decided += f"; {test.n_x} vs {test.n_y} seeds cannot give p < {alpha:g} at all"
    else:
        iv = ctx.improvement(x, y, claim.above, "claim", claim.below, measure.key)
        decided = (f"{c.confidence:.0%} stratified-bootstrap interval of P({claim.above} > "
                   f"{claim.below}) ({env_words}): {iv.estimate:.2f} [{iv.low:.2f}, {iv.high:.2f}]")
        direction = True if iv.low > 0.5 else False if iv.high < 0.5 else None
    if direction is True:
        verdict, words = REPRODUCED, REPRODUCED
    elif direction is False:
        verdict = NOT_AT_BUDGET if budget else NOT_REPRODUCED
        words = f"{NOT_AT_BUDGET} {budget}" if budget else NOT_REPRODUCED
    else:
        verdict, words = CANNOT_TELL, CANNOT_TELL
    return Verdict(claim, measure.label, verdict, words, decided)


def verdicts(ctx: ReportContext) -> list[Verdict]:
    data = ctx.data
    present = set(data.algorithms())
    measures = {m.key: m for m in comparison_measures(data, ctx.config.cvar)}
    budget = budget_words(ctx)
    out = []
    for claim in CLAIMS:
        if claim.above not in present or claim.below not in present:
            continue
        for key in claim.measures:
            found = judge(ctx, claim, measures[key], budget)
            if found is not None:
                out.append(found)
    return out


def claim_summary(found: list[Verdict]) -> list[str]:
    """One line per claim: its verdict when every measure agrees, else the measures per verdict."""
    lines = []
    for claim in dict.fromkeys(v.claim for v in found):
        mine = [v for v in found if v.claim == claim]
        kinds = list(dict.fromkeys(v.verdict for v in mine))
        if len(kinds) == 1:
            lines.append(f"{claim.text}: {kinds[0]}.")
        else:
            parts = [f"{k} on {', '.join(v.measure for v in mine if v.verdict == k)}" for k in kinds]
            lines.append(f"{claim.text}: {'; '.join(parts)}.")
    return lines


def section(ctx: ReportContext) -> Section | None:
    found = verdicts(ctx)
    if not found:
        return None
    budget = budget_words(ctx)
    head = ((f"This run's budget: {budget.strip('()')}. A claim not reproduced at this budget may "
             "still hold at the paper's.",) if budget else ())
    rows = tuple((v.claim.text, v.measure, v.verdict, v.test) for v in found)
    table = Table(
        "claims", "The paper's claims against this run",
        "Each claim on each measure it concerns: reproduced (a significant difference in the "
        "claimed direction), not reproduced at this budget (a significant difference the other "
        "way, at the run's share of the paper profile's budget, tasks and seeds; a run of the "
        "paper profile at its full budget says not reproduced), or cannot tell (no significant "
        f"difference); with the test that decided it, each at the {1 - ctx.config.confidence:g} "
        f"level on its own (no correction for the {len(found)} tests).",
        ("claim", "measure", "verdict", "decided by"), rows, 0)  # 0: every column wraps
    return Section("The paper's claims", (*head, *claim_summary(found)), (table,))
