"""``qarl-bench verify``: the start of a stored trial, trained again, gives the stored digests."""

from __future__ import annotations

import sqlite3
import textwrap

from qarl_bench import cli
from qarl_bench.run.driver import run_plan
from qarl_bench.suite.resolve import resolve_file


def test_verify_matches_a_fresh_run_and_catches_a_changed_digest(tmp_path, capsys):
    s = tmp_path / "s.yaml"
    s.write_text(textwrap.dedent("""
        name: s
        seeds: 2
        budget: {iterations: 3, episodes_per_phase: 1, horizon: 20, checkpoint_every: 2}
        environments: [cartpole-swingup]
        algorithms:
          - {name: rarl, params: {hidden: [8, 8], batch_size: 8, learning_starts: 20, actor_starts: 20}}
        evaluation: {episodes: 1, sweeps: false, grid: false, adversary: false, curve_episodes: 1}
    """))
    run = tmp_path / "run"
    plan = resolve_file(s)
    assert run_plan(plan, run, executor="inline", live=False).exit_code == 0
    trial = plan.trials[1].id  # the second seed of a group of two
    assert cli.main(["verify", str(run), "--trial", trial, "--iterations", "3"]) == 0
    assert "match: trial" in capsys.readouterr().out
    with sqlite3.connect(run / "results.sqlite") as db:
        db.execute("UPDATE digests SET digest='0000000000000000' WHERE trial_id=? AND iteration=1",
                   (trial,))
    assert cli.main(["verify", str(run), "--trial", trial, "--iterations", "3"]) == 1
    assert "differs from its stored digest at iteration 1" in capsys.readouterr().out
    assert cli.main(["verify", str(run), "--trial", "nope"]) == 2


def test_verify_names_stored_rows_changed_after_they_were_stored(tmp_path, capsys):
    s = tmp_path / "s.yaml"
    s.write_text(textwrap.dedent("""
        name: s
        seeds: 1
        budget: {iterations: 2, episodes_per_phase: 1, horizon: 20, checkpoint_every: 1}
        environments: [cartpole-swingup]
        algorithms: [random]
        evaluation: {episodes: 1, sweeps: false, grid: false, curve_episodes: 1}
    """))
    run = tmp_path / "run"
    plan = resolve_file(s)
    assert run_plan(plan, run, executor="inline", live=False).exit_code == 0
    trial = plan.trials[0].id
    assert cli.main(["verify", str(run), "--trial", trial, "--iterations", "2"]) == 0
    capsys.readouterr()
    with sqlite3.connect(run / "results.sqlite") as db:
        db.execute("UPDATE curves SET value=value+1 WHERE trial_id=? AND iteration=1 "
                   "AND metric='return/nominal'", (trial,))
    assert cli.main(["verify", str(run), "--trial", trial, "--iterations", "2"]) == 1
    out = capsys.readouterr().out
    assert "1 stored curve row(s) differ" in out and "iteration 1 return/nominal: stored" in out
    with sqlite3.connect(run / "results.sqlite") as db:
        db.execute("UPDATE curves SET value=value-1 WHERE trial_id=? AND iteration=1 "
                   "AND metric='return/nominal'", (trial,))
        db.execute("DELETE FROM curves WHERE trial_id=? AND iteration=0 AND metric='return/nominal'",
                   (trial,))
    assert cli.main(["verify", str(run), "--trial", trial, "--iterations", "2"]) == 1
    assert "iteration 0 return/nominal: not stored" in capsys.readouterr().out
