"""The live TensorBoard reporter writes every stored learning-curve point (skipped without it)."""

import textwrap

import pytest

pytest.importorskip("tensorboard")


def test_live_curves_match_the_store(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from qarl_bench.run.driver import run_plan
    from qarl_bench.store import Store
    from qarl_bench.suite.resolve import resolve_file

    suite = tmp_path / "s.yaml"
    suite.write_text(textwrap.dedent("""
        name: s
        seeds: 1
        budget: {iterations: 3, episodes_per_phase: 1, horizon: 20, checkpoint_every: 1}
        environments: [cartpole-swingup]
        algorithms: [random]
        evaluation: {episodes: 1, sweeps: false, grid: false, curve_episodes: 1}
    """))
    run = tmp_path / "run"
    summary = run_plan(resolve_file(suite), run, executor="inline", live=False,
                       live_reporters=("tensorboard",))
    assert summary.exit_code == 0
    folder = next((run / "tensorboard").glob("cartpole-swingup/random/seed0-*"))
    events = EventAccumulator(str(folder))
    events.Reload()
    live = [(e.step, e.value) for e in events.Scalars("return/nominal")]
    store = Store(run / "results.sqlite", readonly=True)
    stored = [(r["env_steps"], r["value"]) for r in store.rows("curves")
              if r["metric"] == "return/nominal"]
    assert [s for s, _ in live] == sorted(s for s, _ in stored)
    assert [v for _, v in live] == pytest.approx([v for _, v in sorted(stored)])
