"""What a trial cost, as the store records it: wall time through the evaluation, CPU time, and when
each trial's group started; an older store gains the CPU column."""

from __future__ import annotations

import sqlite3
import textwrap

from qarl_bench.run.driver import run_plan
from qarl_bench.store import Store
from qarl_bench.suite.resolve import resolve_file


def _suite(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent("""
        name: s
        seeds: 2
        seed_batch: 1
        budget: {iterations: 2, episodes_per_phase: 1, horizon: 30, checkpoint_every: 1}
        environments: [cartpole-swingup]
        algorithms: [random]
        evaluation: {episodes: 2, sweeps: false, grid: false, curve_episodes: 1}
    """))
    return path


def test_wall_includes_evaluation_cpu_is_recorded_and_each_group_starts_itself(tmp_path):
    plan = resolve_file(_suite(tmp_path), None)
    run_plan(plan, tmp_path / "run", jobs=1, executor="inline")
    db = sqlite3.connect(tmp_path / "run" / "results.sqlite")
    trials = db.execute("SELECT id, wall_s, cpu_s, started, finished FROM trials ORDER BY started"
                        ).fetchall()
    last_curve = dict(db.execute("SELECT trial_id, MAX(wall_s) FROM curves GROUP BY trial_id"))
    db.close()
    assert len(trials) == 2
    for tid, wall, cpu, started, finished in trials:
        assert wall > last_curve[tid]  # the evaluation after the last iteration counts
        assert cpu > 0 and started <= finished
    # one worker, two groups one after the other: the second starts when the first has finished
    assert trials[1][3] >= trials[0][4]


def test_an_older_store_gains_the_cpu_column(tmp_path):
    path = tmp_path / "results.sqlite"
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE trials (id TEXT PRIMARY KEY, suite TEXT, profile TEXT, environment TEXT,"
               " algorithm TEXT, curriculum TEXT, seed INTEGER, config TEXT, status TEXT, error TEXT,"
               " started REAL, finished REAL, env_steps INTEGER, updates INTEGER, wall_s REAL)")
    db.execute("INSERT INTO trials (id, status, wall_s) VALUES ('t', 'done', 5.0)")
    db.commit()
    db.close()
    Store(path).close()
    db = sqlite3.connect(path)
    assert db.execute("SELECT wall_s, cpu_s FROM trials").fetchall() == [(5.0, None)]
    db.close()
