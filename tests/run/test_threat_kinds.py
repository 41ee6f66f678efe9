"""Every adversary kind keeps the run's guarantees: a trial's numbers do not depend on its batch
mates, and a lost seed resumes from its checkpoint to the same numbers; ``evaluation.threats``
stores one random and one best-response row per listed kind."""

import json
import re
import sqlite3
import textwrap
from pathlib import Path

import numpy as np
import pytest

SMALL = "{hidden: [16, 16], batch_size: 10, learning_starts: 15, actor_starts: 20}"
KINDS = {
    "force": "{bodies: {pole_1: [x]}, bound: 1.0}",
    "nr-mdp": "{kind: action, mode: noisy, alpha: 0.2}",
    "pr-mdp": "{kind: action, mode: probabilistic, alpha: 0.2}",
    "observation": "{kind: observation, bound: 0.1, scale: std, dims: [1]}",
}
# One adversary dimension each: a best response of several dimensions is not batch independent on
# main either (its SAC's numbers move at the 8th digit between a batch of 1 and of 2), a separate
# issue from the kinds.


THREATS = "[force, {kind: action, alpha: 0.3}, {kind: observation, bound: 0.2, dims: [0]}]"


def _plan(tmp_path: Path, adversary: str, threats: str):
    from qarl_bench.suite.resolve import resolve_file

    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(f"""
        name: s
        seeds: 2
        budget: {{iterations: 2, episodes_per_phase: 1, horizon: 20, checkpoint_every: 1}}
        environments:
          - {{preset: cartpole-swingup, id: cp, adversary: {adversary}}}
        algorithms: [{{name: rarl, params: {SMALL}}}]
        evaluation: {{episodes: 1, curve_episodes: 1, sweeps: false, grid: false,
                      best_response: {{steps: 40, episodes_per_phase: 1}},
                      threats: {threats}}}
    """))
    return resolve_file(path)


def _rows(run: Path, sql: str, *args) -> list[tuple]:
    db = sqlite3.connect(run / "results.sqlite")
    try:
        return sorted(db.execute(sql, args).fetchall())
    finally:
        db.close()


CURVES = "SELECT trial_id, iteration, metric, value FROM curves"
EVALS = "SELECT trial_id, kind, point, parameter_1, value_1, returns FROM evaluations"


@pytest.mark.parametrize("kind", list(KINDS))
def test_batch_independence_and_exact_resume(tmp_path, kind):
    from qarl_bench.run.driver import run_plan

    # The force case also evaluates every kind (evaluation.threats) and reports the matrix.
    plan = _plan(tmp_path, KINDS[kind], THREATS if kind == "force" else "[]")
    runs = {}
    for name, batch in (("alone", 1), ("batched", 2)):
        run = tmp_path / name
        assert run_plan(plan, run, executor="inline", live=False, seed_batch=batch).exit_code == 0
        runs[name] = (_rows(run, CURVES), _rows(run, EVALS))
    assert runs["alone"] == runs["batched"]
    evals = runs["alone"][1]
    threat_rows = sorted({(r[1], r[2], r[3]) for r in evals if r[1].startswith("threat_")})
    if kind == "force":
        assert threat_rows == [(k, i, label) for k in ("threat_best_response", "threat_random")
                               for i, label in enumerate(("force", "action", "observation"))]
        from qarl_bench.report import write_report

        write_report([tmp_path / "alone"], tmp_path / "report", overrides={"formats": ["markdown"]})
        text = (tmp_path / "report" / "index.md").read_text()
        assert "## Threat models" in text
        assert "| cartpole/swingup | rarl | force | 2 |" in text
        # each cell's bracket is the range over the seeds (scores shaped seeds x one task): the two
        # seeds' nominal returns differ, so their range does too
        row = next(line for line in text.splitlines() if line.startswith("| cartpole/swingup | rarl |"))
        low, high = (float(x) for x in re.search(r"\(([-0-9.e+]+) to ([-0-9.e+]+)\)", row).groups())
        nominal = [float(np.mean(json.loads(r[5]))) for r in evals if r[1] == "nominal"]
        assert len(nominal) == 2 and nominal[0] != nominal[1]
        assert low < high and low == pytest.approx(min(nominal), rel=0.01, abs=1e-3)
        assert high == pytest.approx(max(nominal), rel=0.01, abs=1e-3)
        assert "observation: best response" in text
    else:
        assert threat_rows == []

    run = tmp_path / "batched"  # one seed lost after training: it resumes from its checkpoint
    lost = min(plan.trials, key=lambda t: t.seed)
    db = sqlite3.connect(run / "results.sqlite")
    with db:
        db.execute("DELETE FROM curves WHERE trial_id=?", (lost.id,))
        db.execute("DELETE FROM evaluations WHERE trial_id=?", (lost.id,))
        db.execute("UPDATE trials SET status='failed' WHERE id=?", (lost.id,))
    db.close()
    summary = run_plan(plan, run, executor="inline", live=False, seed_batch=2, rerun_failed=True)
    assert summary.exit_code == 0 and summary.done == 1
    assert (_rows(run, CURVES), _rows(run, EVALS)) == runs["alone"]
