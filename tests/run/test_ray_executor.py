"""The ray executor runs trial groups as Ray tasks (skipped where Ray is not installed)."""

import sqlite3
import textwrap

import pytest

pytest.importorskip("ray")


def test_ray_executor_runs_and_stores(tmp_path):
    from qarl_bench.run.driver import run_plan
    from qarl_bench.suite.resolve import resolve_file

    suite = tmp_path / "r.yaml"
    suite.write_text(textwrap.dedent("""
        name: r
        seeds: 2
        budget: {iterations: 2, episodes_per_phase: 1, horizon: 20, checkpoint_every: 1}
        environments: [cartpole-swingup]
        algorithms: [random]
        evaluation: {episodes: 1, sweeps: false, grid: false, curve_episodes: 1}
    """))
    summary = run_plan(resolve_file(suite), tmp_path / "run", jobs=1, executor="ray", live=False)
    assert summary.exit_code == 0 and summary.done == 2
    db = sqlite3.connect(tmp_path / "run" / "results.sqlite")
    assert db.execute("SELECT COUNT(*) FROM curves WHERE metric='return/nominal'").fetchone() == (4,)
