"""A trial's numbers are its own: the same trial gives the same curves and evaluation rows of every
kind trained alone, batched with other seeds, and under another ``--jobs`` (which changes the automatic
seed batch)."""

import sqlite3
import textwrap
from pathlib import Path

SMALL = "{hidden: [16, 16], batch_size: 20, learning_starts: 30, actor_starts: 40}"


def _suite(tmp_path: Path, algorithms: str) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(f"""
        name: s
        seeds: 3
        budget: {{iterations: 3, episodes_per_phase: 1, horizon: 40, checkpoint_every: 1}}
        environments:
          - preset: cartpole-swingup
            robustness: {{pole_mass: {{points: 2}}, cart_mass: {{points: 2}}}}
        curricula:
          c: {{name: self-paced-gamma, xi: 1}}
        algorithms: {algorithms}
        evaluation: {{episodes: 1, curve_episodes: 1, sweeps: true, grid: true,
                      best_response: {{steps: 120, episodes_per_phase: 1}}}}
    """))
    return path


def _tables(run: Path) -> tuple[dict, dict]:
    db = sqlite3.connect(run / "results.sqlite")
    try:
        curves = {r[:3]: r[3:] for r in db.execute(
            "SELECT trial_id, iteration, metric, value, env_steps, updates FROM curves")}
        evals = {r[:3]: r[3:] for r in db.execute(
            "SELECT trial_id, kind, point, parameter_1, value_1, parameter_2, value_2, returns, "
            "return_mean, episodes FROM evaluations")}
    finally:
        db.close()
    return curves, evals


def test_numbers_do_not_depend_on_batch_mates_or_jobs(tmp_path):
    from qarl_bench.run.driver import run_plan
    from qarl_bench.suite.resolve import resolve_file

    algorithms = f"[{{name: sac, params: {SMALL}}}, {{name: qarl, curriculum: c, params: {SMALL}}}]"
    plan = resolve_file(_suite(tmp_path, algorithms))
    variants = {  # (seed batch, jobs): groups of 1 + 1 + 1, 3 (auto, 1 job), 2 + 1 (auto, 4 jobs)
        "alone": dict(seed_batch=1, jobs=1),
        "batched": dict(seed_batch=None, jobs=1),
        "jobs4": dict(seed_batch=None, jobs=4),
    }
    tables = {}
    for name, kw in variants.items():
        run = tmp_path / name
        assert run_plan(plan, run, executor="inline", live=False, **kw).exit_code == 0
        tables[name] = _tables(run)
    group_counts = {name: len(list((tmp_path / name / "groups").iterdir())) for name in variants}
    assert group_counts == {"alone": 6, "batched": 2, "jobs4": 4}
    curves, evals = tables["alone"]
    kinds = {key[1] for key in evals}
    assert kinds == {"nominal", "adversary", "sweep", "grid", "best_response"}
    assert {key[2] for key in curves} >= {"loss/actor", "entropy", "return/nominal"}
    for name in ("batched", "jobs4"):
        other_curves, other_evals = tables[name]
        assert other_curves.keys() == curves.keys() and other_evals.keys() == evals.keys()
        changed = sorted(k for k in curves if curves[k] != other_curves[k])
        assert not changed, f"{name}: {len(changed)} curve values differ, e.g. {changed[:3]}"
        changed = sorted(k for k in evals if evals[k] != other_evals[k])
        assert not changed, f"{name}: {len(changed)} evaluation rows differ, e.g. {changed[:3]}"
