"""The committed suites validate in every profile, and the smoke profile runs end to end."""

import sqlite3
from pathlib import Path

import pytest

from qarl_bench.suite.loader import load_file
from qarl_bench.suite.resolve import resolve_file

SUITES = sorted((Path(__file__).parents[2] / "suites").glob("*.yaml"))
CASES = [(s, p) for s in SUITES for p in [None, *load_file(s).data.get("profiles", {})]]


@pytest.mark.parametrize("suite,profile", CASES, ids=[f"{s.stem}-{p}" for s, p in CASES])
def test_suite_validates(suite, profile):
    plan = resolve_file(suite, profile)
    assert plan.trials


def test_paper_profile_covers_the_paper(tmp_path):
    plan = resolve_file(Path(__file__).parents[2] / "suites" / "mujoco.yaml", "paper")
    assert len({t.env_id for t in plan.trials}) == 16
    assert {t.algorithm_label for t in plan.trials} >= {"sac", "rarl", "qarl", "force-curriculum",
                                                        "mixedne-ld"}
    hopper = {t.curriculum_params["xi"] for t in plan.trials
              if t.env_id == "hopper-hop" and t.algorithm == "qarl"}
    assert hopper == {1.0}


def test_smoke_profile_runs(tmp_path):
    from qarl_bench.run.driver import run_plan

    plan = resolve_file(Path(__file__).parents[2] / "suites" / "mujoco.yaml", "smoke")
    summary = run_plan(plan, tmp_path / "run", jobs=1, executor="inline", live=False)
    assert summary.exit_code == 0 and summary.done == len(plan.trials)
    db = sqlite3.connect(tmp_path / "run" / "results.sqlite")
    kinds = {k for (k,) in db.execute("SELECT DISTINCT kind FROM evaluations")}
    assert {"nominal", "adversary", "sweep", "grid", "best_response"} <= kinds
    again = run_plan(plan, tmp_path / "run", jobs=1, executor="inline", live=False)
    assert again.executed == 0
