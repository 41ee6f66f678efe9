"""The paper's claims as verdicts: reproduced, not reproduced at this budget, or cannot tell, each with
the test that decided it, on per-seed scores with known answers."""

from __future__ import annotations

import pytest

from qarl_bench.registry import Registry
from qarl_bench.report import ReportConfig
from qarl_bench.report.context import ReportContext
from qarl_bench.report.data import ReportData, TrialRecord
from qarl_bench.report.verdicts import (
    CANNOT_TELL,
    NOT_AT_BUDGET,
    NOT_REPRODUCED,
    REPRODUCED,
    section,
    verdicts,
)
from qarl_bench.store import EvalRow

BUDGET = {"iterations": 12, "episodes_per_phase": 5, "horizon": 500}
PAPER = {"iterations": 200, "episodes_per_phase": 5, "horizon": 500}


def context(nominal: dict[str, list[float]], profile="repro", paper_tasks=16, confidence=0.95):
    trials, evaluations = [], {}
    for alg, values in nominal.items():
        for seed, v in enumerate(values):
            tid = f"{alg}-{seed}"
            trials.append(TrialRecord(tid, "mujoco", profile, "cartpole-balance", alg, "", seed,
                                      "done", None, None, None, None, "run",
                                      config={"budget": BUDGET if profile != "paper" else PAPER}))
            evaluations[tid] = [EvalRow("nominal", 0, None, None, None, None, (), v, 0.0, 1, trial_id=tid)]
    manifest = {"profile": profile, "profile_budgets": {
        "paper": {"seeds": 5, "budget": PAPER, "tasks": paper_tasks}}}
    data = ReportData([("run", {"manifest": manifest})], trials, evaluations, {})
    return ReportContext(data, ReportConfig(bootstrap=200, confidence=confidence), None, {},
                         registry=Registry())


def nominal_claim(ctx, text="QARL above SAC in nominal performance"):
    return next(v for v in verdicts(ctx) if v.claim.text.startswith(text))


def test_every_seed_the_other_way_is_not_reproduced_at_this_budget():
    ctx = context({"sac": [330.0, 340.0, 350.0, 360.0], "qarl": [120.0, 130.0, 140.0, 150.0]})
    v = nominal_claim(ctx)
    assert v.verdict == NOT_AT_BUDGET
    assert v.words == (f"{NOT_AT_BUDGET} (6.0% of the paper profile's env steps per trial, 1 of 16 "
                       "tasks, 4 of 5 seeds)")
    assert "exact two-sided Mann-Whitney U, 4 vs 4 seeds" in v.test and "p = 0.029" in v.test
    assert all(not x.claim.text.startswith("RARL") for x in verdicts(ctx))  # no rarl: not judged
    text = " ".join(section(ctx).text)
    assert "This run's budget: 6.0% of the paper profile's env steps per trial" in text


def test_the_paper_profile_itself_says_not_reproduced():
    ctx = context({"sac": [330.0, 340.0, 350.0, 360.0], "qarl": [120.0, 130.0, 140.0, 150.0]},
                  profile="paper")
    assert nominal_claim(ctx).verdict == NOT_REPRODUCED


def test_the_claimed_direction_reproduces():
    ctx = context({"sac": [100.0, 110.0, 105.0, 95.0], "qarl": [120.0, 130.0, 140.0, 150.0]})
    assert nominal_claim(ctx).verdict == REPRODUCED


def test_three_seeds_cannot_tell_and_say_they_never_could():
    ctx = context({"sac": [330.0, 340.0, 350.0], "qarl": [120.0, 130.0, 140.0]})
    v = nominal_claim(ctx)
    assert v.verdict == CANNOT_TELL
    assert "p = 0.100" in v.test and "3 vs 3 seeds cannot give p < 0.05 at all" in v.test


def test_enough_seeds_decide_by_the_bootstrap_interval():
    sac = [100.0 + i for i in range(8)]
    ctx = context({"sac": sac, "qarl": [s + 3.5 for s in sac]})  # overlapping: P = 0.77
    v = nominal_claim(ctx)
    assert "95% stratified-bootstrap interval of P(qarl > sac)" in v.test
    assert v.verdict in (REPRODUCED, CANNOT_TELL)
    lo, hi = (float(x) for x in v.test.split("[")[1].rstrip("]").split(", "))
    assert v.verdict == (REPRODUCED if lo > 0.5 else CANNOT_TELL)
    far = context({"sac": sac, "qarl": [s + 100 for s in sac]})
    assert nominal_claim(far).verdict == REPRODUCED
    assert "1.00 [1.00, 1.00]" in nominal_claim(far).test


@pytest.mark.parametrize("tasks,words", [(None, "1 task(s)"), (16, "1 of 16 tasks")])
def test_an_unknown_paper_task_count_is_not_guessed(tasks, words):
    ctx = context({"sac": [3.0, 4.0, 5.0, 6.0], "qarl": [1.0, 1.5, 2.0, 2.5]}, paper_tasks=tasks)
    assert words in nominal_claim(ctx).words


def test_the_committed_repro_run_reads_as_the_readme_says(tmp_path):
    """reports/mujoco-repro's results.csv and manifest, rebuilt into a store: the verdicts the README
    quotes, each decided by the exact test at 4 against 4 seeds."""
    from pathlib import Path

    from qarl_bench.report.data import load
    from qarl_bench.report.from_csv import rebuild
    from qarl_bench.report.verdicts import claim_summary

    committed = Path(__file__).resolve().parents[2] / "reports" / "mujoco-repro"
    rebuild(committed, tmp_path / "mujoco-repro")
    data = load([tmp_path / "mujoco-repro"])
    ctx = ReportContext(data, ReportConfig(normalise="same-measure"), None, {}, registry=Registry())
    found = verdicts(ctx)
    assert claim_summary(found) == [
        "QARL above SAC in nominal performance (+4.2% over 15 tasks): not reproduced at this budget.",
        "QARL above SAC in robustness (+48.7% over 15 tasks): cannot tell on vs best response, "
        "sweep CVaR(0.1), grid mean; not reproduced at this budget on sweep mean.",
        "RARL below SAC in nominal performance: reproduced.",
        "QARL above RARL in robustness: cannot tell."]
    assert all("4 vs 4 seeds" in v.test for v in found)
    assert "6.0% of the paper profile's env steps per trial, 1 of 16 tasks, 4 of 5 seeds" in \
        found[0].words
