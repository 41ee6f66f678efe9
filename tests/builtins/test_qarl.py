import io
import os
from functools import partial

import numpy as np
import pytest
import torch

from qarl_bench.api import Curriculum, CurriculumContext
from qarl_bench.builtins.curricula import SelfPacedGamma, SelfPacedGammaParams
from qarl_bench.builtins.curricula.schedules import LinearParams, LinearSchedule
from qarl_bench.builtins.qarl import QARLParams
from qarl_bench.builtins.qarl.agent import QARLAgent
from qarl_bench.registry import build_registry
from qarl_bench.run.rollout import run_episodes
from qarl_bench.sac.seeding import numpy_streams
from qarl_bench.testing import same_state, toy_context

SMALL = dict(hidden=(16, 16), batch_size=16, learning_starts=20, actor_starts=30)
N, H = 3, 10


class Spy(Curriculum):
    """Hands out fixed temperatures and records what the agent reports."""

    def __init__(self):
        self.observed, self.ended = [], []

    def sample(self, n, rng):
        return np.linspace(0.01, 0.03, n)

    def observe(self, values, returns):
        self.observed.append((np.asarray(values), np.asarray(returns)))

    def end_iteration(self, iteration):
        self.ended.append(iteration)

    def mean(self):
        return 0.02

    def log_state(self):
        return {"mean": 0.02, "calls": float(len(self.observed))}

    def state_dict(self):
        return {}

    def load_state_dict(self, state):
        pass


def test_registered_with_a_default_curriculum():
    component = build_registry().get("algorithm", "qarl")
    caps = component.capabilities
    assert caps.needs_adversary and caps.uses_curriculum and caps.seed_batching
    assert caps.default_curriculum == "self-paced-gamma" and caps.phases_per_iteration == 2
    assert component.params().homogeneous is False
    assert all(f.description for f in component.params.model_fields.values())


def _values_by_slot(player, k):
    column = player.buffer.data[k, : player.buffer.size, player.obs_dim - 1].numpy()
    return column.reshape(-1, H)[:, 0], column


def test_the_same_temperatures_serve_both_phases_and_both_players_see_them():
    agent = QARLAgent(QARLParams(**SMALL), toy_context(seeds=[0, 1], episodes=N, horizon=H))
    rows = agent.train_iteration(0)
    expected = [SelfPacedGamma(SelfPacedGammaParams()).sample(N, rng)
                for rng in numpy_streams([0, 1], "curriculum")]
    for k in range(2):
        for player in (agent.adversary_player, agent.protagonist_player):
            per_episode, column = _values_by_slot(player, k)
            assert np.allclose(per_episode, expected[k])
            assert np.allclose(column, np.repeat(expected[k], H))  # constant within an episode
        stored = agent.adversary_player.buffer.data[k, : N * H, -1].numpy()
        assert np.allclose(stored, np.repeat(expected[k], H))  # the adversary's temperature
        # heterogeneous: the protagonist learns its own, nothing is stored for it
        assert np.all(agent.protagonist_player.buffer.data[k, : N * H, -1].numpy() == 0)
    assert not agent.adversary_player.learn_temperature
    assert agent.protagonist_player.learn_temperature
    assert rows[0]["alpha/adversary"] == pytest.approx(float(np.mean(expected[0])), rel=0.5)
    assert rows[0]["curriculum/shape"] == 50.0 and rows[0]["curriculum/accepted"] == 0


def test_the_curriculum_gets_both_phases_pairs_each_iteration():
    spies = []

    def factory():
        spies.append(Spy())
        return spies[-1]

    agent = QARLAgent(QARLParams(**SMALL), toy_context(seeds=[0, 1], episodes=N, horizon=H,
                                                       curriculum=factory))
    rows = [agent.train_iteration(i) for i in range(2)]
    assert len(spies) == 2
    for spy in spies:
        assert spy.ended == [0, 1] and len(spy.observed) == 2
        values, returns = spy.observed[0]
        assert np.allclose(values, np.tile(np.linspace(0.01, 0.03, N), 2))
        assert len(returns) == 2 * N and np.all(returns >= 0) and returns.max() > 0
    # the curve records the state each iteration trained with: before its own pairs arrive
    assert [r[0]["curriculum/calls"] for r in rows] == [0.0, 1.0]


def test_the_curve_records_the_curriculum_value_the_iteration_trained_with():
    cctx = CurriculumContext(iterations=3, episodes_per_phase=N, gamma=0.99, horizon=H)
    agent = QARLAgent(QARLParams(**SMALL), toy_context(
        seeds=[0], episodes=N, horizon=H, curriculum=lambda: LinearSchedule(LinearParams(), cctx)))
    for it in range(3):
        row = agent.train_iteration(it)[0]
        stored = agent.adversary_player.buffer.data[0, agent.adversary_player.buffer.size - 1, -1]
        assert row["curriculum/mean"] == pytest.approx(float(stored))
        if it == 0:
            assert row["curriculum/mean"] == pytest.approx(0.05)


def test_evaluation_appends_zero_for_the_protagonist_and_the_mean_for_the_adversary():
    agent = QARLAgent(QARLParams(**SMALL), toy_context(seeds=[0, 1], curriculum=Spy))
    obs = np.array([[0.2], [-0.4]])
    got_p = agent.protagonist().act(obs, True)
    want_p = agent.protagonist_player.act(torch.tensor([[0.2, 0.0], [-0.4, 0.0]]), None).numpy()
    got_a = agent.adversary().act(obs, True)
    want_a = agent.adversary_player.act(torch.tensor([[0.2, 0.02], [-0.4, 0.02]]), None).numpy()
    assert np.allclose(got_p, want_p) and np.allclose(got_a, want_a)
    returns = run_episodes(agent.envs, agent.protagonist(), agent.curve_adversary(),
                           np.array([[1, 2], [3, 4]]))
    assert returns.shape == (2, 2)


def test_final_adversary_temperature_zero_changes_only_the_final_evaluation():
    """The authors' final evaluation: the adversary sees temperature 0; the curve keeps the mean."""
    agent = QARLAgent(QARLParams(**SMALL, final_adversary_temperature="zero"),
                      toy_context(seeds=[0, 1], curriculum=Spy))
    obs = np.array([[0.2], [-0.4]])
    final = agent.adversary_player.act(torch.tensor([[0.2, 0.0], [-0.4, 0.0]]), None).numpy()
    curve = agent.adversary_player.act(torch.tensor([[0.2, 0.02], [-0.4, 0.02]]), None).numpy()
    assert np.allclose(agent.adversary().act(obs, True), final)
    assert np.allclose(agent.curve_adversary().act(obs, True), curve)
    assert "final_adversary_temperature" not in QARLParams().model_dump()


def test_homogeneous_protagonist_plays_at_the_curriculum_temperature():
    agent = QARLAgent(QARLParams(**SMALL, homogeneous=True),
                      toy_context(seeds=[0], episodes=N, horizon=H, curriculum=Spy))
    before = agent.protagonist_player.log_temperature.detach().clone()
    for i in range(2):
        rows = agent.train_iteration(i)
    assert not agent.protagonist_player.learn_temperature
    assert torch.equal(agent.protagonist_player.log_temperature.detach(), before)
    stored = agent.protagonist_player.buffer.data[0, : N * H, -1].numpy()
    assert np.allclose(stored, np.repeat(np.linspace(0.01, 0.03, N), H))
    assert rows[0]["alpha/protagonist"] == pytest.approx(0.02, rel=0.2)


def _moving_curriculum(ctx):
    cctx = CurriculumContext(ctx.budget.iterations, ctx.budget.episodes_per_phase, 0.99, H)
    return partial(SelfPacedGamma, SelfPacedGammaParams(buffer_size=4, xi=0.0), cctx)


def test_resume_equals_uninterrupted_with_a_moving_curriculum():
    ctx = toy_context(seeds=[0, 1], iterations=3, episodes=2, horizon=H)
    ctx.curriculum = _moving_curriculum(ctx)
    whole = QARLAgent(QARLParams(**SMALL), ctx)
    for i in range(3):
        last = whole.train_iteration(i)
    assert whole.curricula[0].accepted >= 2  # the state being resumed is not trivial
    first = QARLAgent(QARLParams(**SMALL), ctx)
    for i in range(2):
        first.train_iteration(i)
    blob = io.BytesIO()
    torch.save(first.state_dict(), blob)
    blob.seek(0)
    resumed = QARLAgent(QARLParams(**SMALL), ctx)
    resumed.load_state_dict(torch.load(blob, weights_only=False))
    assert resumed.train_iteration(2) == last
    assert same_state(whole.state_dict(), resumed.state_dict()) == []


def test_trains_on_cartpole_swingup():
    os.environ.setdefault("MUJOCO_GL", "disable")
    from qarl_bench.api import AgentContext, Budget
    from qarl_bench.envs import load

    make = partial(load, "cartpole-swingup", horizon=10)
    spec = make().spec
    ctx = AgentContext(spec=spec, make_env=make, seeds=[0, 1], budget=Budget(2, 2, 10))
    agent = QARLAgent(QARLParams(**SMALL), ctx)
    rows = agent.train_iteration(0)
    assert agent.adversary_player.act_dim == spec.adversary_action_dim == 2
    assert agent.protagonist_player.obs_dim == spec.obs_dim + 1
    assert np.isfinite(rows[1]["train/return"])
    returns = run_episodes(agent.envs, agent.protagonist(), agent.adversary(),
                           np.array([[1], [2]]))
    assert returns.shape == (2, 1)
