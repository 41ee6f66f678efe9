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


def test_a_group_past_its_timeout_is_stopped_and_stored_failed(tmp_path):
    from qarl_bench.run.driver import run_plan
    from qarl_bench.suite.resolve import resolve_file

    suite = tmp_path / "t.yaml"
    suite.write_text(textwrap.dedent("""
        name: t
        seeds: 1
        budget: {iterations: 100000, episodes_per_phase: 1, horizon: 50, checkpoint_every: 1000}
        environments: [cartpole-swingup]
        algorithms: [random]
        evaluation: {episodes: 1, sweeps: false, grid: false, curve_episodes: 1}
    """))
    summary = run_plan(resolve_file(suite), tmp_path / "run", jobs=1, executor="ray", live=False,
                       timeout=2)
    assert summary.exit_code == 1 and summary.failed == 1
    db = sqlite3.connect(tmp_path / "run" / "results.sqlite")
    status, error = db.execute("SELECT status, error FROM trials").fetchone()
    assert status == "failed" and "ran past its timeout of 2 s and was stopped (ray worker on" in error
    trained = db.execute("SELECT MAX(iteration) FROM curves").fetchone()[0]
    assert trained is None or trained < 100000 - 1
