"""A resumed group keeps its batch: another --seed-batch (or --jobs) on resume re-forms the group
that holds a checkpoint instead of starting its unfinished seeds from scratch in new groups."""

import sqlite3
import textwrap
from pathlib import Path

SMALL = "{hidden: [16, 16], batch_size: 20, learning_starts: 30, actor_starts: 40}"


def _plan(tmp_path: Path):
    from qarl_bench.suite.resolve import resolve_file

    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(f"""
        name: s
        seeds: 2
        budget: {{iterations: 2, episodes_per_phase: 1, horizon: 40, checkpoint_every: 1}}
        environments: [cartpole-swingup]
        algorithms: [{{name: sac, params: {SMALL}}}]
        evaluation: {{episodes: 1, curve_episodes: 1, sweeps: false, grid: false}}
    """))
    return resolve_file(path)


def _rows(run: Path, sql: str, *args) -> list[tuple]:
    db = sqlite3.connect(run / "results.sqlite")
    try:
        return sorted(db.execute(sql, args).fetchall())
    finally:
        db.close()


def test_an_unfinished_seed_resumes_in_its_old_group(tmp_path):
    from qarl_bench.run.driver import run_plan

    plan, run = _plan(tmp_path), tmp_path / "run"
    assert run_plan(plan, run, executor="inline", live=False, seed_batch=2).exit_code == 0
    (group,) = [p.name for p in (run / "groups").iterdir()]
    lost, kept = sorted(plan.trials, key=lambda t: t.seed)
    curves = "SELECT iteration, metric, value FROM curves WHERE trial_id=?"
    evals = "SELECT kind, point, return_mean FROM evaluations WHERE trial_id=?"
    before = {t.id: (_rows(run, curves, t.id), _rows(run, evals, t.id)) for t in plan.trials}
    kept_row = _rows(run, "SELECT * FROM trials WHERE id=?", kept.id)
    db = sqlite3.connect(run / "results.sqlite")  # seed 0's results lost: as if it had failed
    with db:
        db.execute("DELETE FROM curves WHERE trial_id=?", (lost.id,))
        db.execute("DELETE FROM evaluations WHERE trial_id=?", (lost.id,))
        db.execute("UPDATE trials SET status='failed' WHERE id=?", (lost.id,))
    db.close()

    summary = run_plan(plan, run, executor="inline", live=False, seed_batch=1, rerun_failed=True)
    assert summary.exit_code == 0 and summary.done == 1
    assert [p.name for p in (run / "groups").iterdir()] == [group]  # no new group, no fresh start
    assert "resumed from checkpoint" in (run / "groups" / group / "log.txt").read_text()
    after = {t.id: (_rows(run, curves, t.id), _rows(run, evals, t.id)) for t in plan.trials}
    assert after == before
    assert _rows(run, "SELECT * FROM trials WHERE id=?", kept.id) == kept_row  # the passenger
    assert _rows(run, "SELECT status FROM trials") == [("done",), ("done",)]
