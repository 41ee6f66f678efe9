"""CAT: the radius schedule, and training actions attacked inside the ball while the buffer keeps the
protagonist's own."""

import numpy as np
import pytest
import torch

from qarl_bench.api import AgentContext, Budget
from qarl_bench.builtins.cat import CATParams
from qarl_bench.builtins.cat.agent import CATAgent, radius_at
from qarl_bench.testing import PointMass

TINY = dict(hidden=(8,), batch_size=8, learning_starts=8, actor_starts=8)


class Recorder(PointMass):
    """The point mass, noting every protagonist action it is given."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.actions: list[float] = []

    def step(self, protagonist_action, adversary_action):
        self.actions.append(float(protagonist_action[0]))
        return super().step(protagonist_action, adversary_action)


def make_agent(iterations=10, **params):
    env = Recorder(horizon=20)
    ctx = AgentContext(spec=env.spec, make_env=lambda: Recorder(horizon=20), seeds=[0, 1],
                       budget=Budget(iterations, 1, 20))
    return CATAgent(CATParams(**{**TINY, **params}), ctx)


def test_the_radius_is_zero_then_ramps_then_holds():
    params = CATParams(radius=0.5)
    radii = [radius_at(params, i, 10) for i in range(10)]
    assert radii[:3] == [0.0, 0.0, 0.0]  # iterations 0, 1 and 2 (= 20%) are unattacked
    np.testing.assert_allclose(radii[2:9], np.linspace(0, 0.5, 7))
    assert radii[8:] == [0.5, 0.5]
    with pytest.raises(ValueError, match="ramp_end"):
        CATParams(ramp_start=0.8, ramp_end=0.2)


@pytest.mark.parametrize("objective", ["density", "value"])
def test_training_actions_are_attacked_inside_the_ball_and_stored_unattacked(objective):
    agent = make_agent(radius=0.3, objective=objective)
    steps = 20
    for it in range(10):
        logs = agent.train_iteration(it)
        executed = np.array([env.actions[-steps:] for env in agent.envs])  # (K, steps)
        buffer = agent.protagonist_player.buffer
        stored = buffer.data[:, buffer.size - steps : buffer.size, 1].numpy()  # obs_dim 1: action at 1
        moved = np.abs(executed - stored)
        radius = radius_at(agent.params, it, 10)
        assert logs[0]["attack/radius"] == radius
        assert (moved <= radius + 1e-6).all()
        if radius == 0:
            assert (moved == 0).all()
        else:
            assert moved.max() > 0.05
        assert logs[0]["attack/perturbation"] == pytest.approx(moved[0].mean(), abs=1e-6)
    assert agent.counters()[0]["updates"] > 0


def test_evaluation_plays_the_protagonist_unattacked_and_there_is_no_adversary():
    agent = make_agent(radius=0.3)
    for it in range(10):
        agent.train_iteration(it)
    assert agent.adversary() is None
    obs = np.linspace(-1, 1, 2)[:, None]
    player = agent.protagonist_player
    expected = player.act(torch.as_tensor(obs, dtype=torch.float32), None).numpy()
    np.testing.assert_allclose(agent.protagonist().act(obs, deterministic=True), expected, rtol=1e-6)


def test_stored_action_attacked_keeps_the_executed_action():
    agent = make_agent(radius=0.3, stored_action="attacked")
    steps = 20
    for it in range(10):
        agent.train_iteration(it)
    executed = np.array([env.actions[-steps:] for env in agent.envs], dtype=np.float32)
    buffer = agent.protagonist_player.buffer
    stored = buffer.data[:, buffer.size - steps : buffer.size, 1].numpy()
    np.testing.assert_array_equal(stored, executed)
    assert "stored_action" not in CATParams().model_dump()


@pytest.mark.parametrize("variant", ["projected", "released"])
def test_vs_adversary_attack_plays_a_fresh_attack_at_the_target_radius(variant):
    agent = make_agent(radius=0.3, attack_variant=variant)
    agent.train_iteration(0)  # radius 0 in training so far
    assert make_agent(radius=0.3).adversary_point() is None
    agent = make_agent(radius=0.3, attack_variant=variant, vs_adversary="attack")
    agent.train_iteration(0)
    policy, opponent = agent.adversary_point()
    assert opponent is None
    obs = np.linspace(-1, 1, 2)[:, None]
    own = agent.protagonist().act(obs, deterministic=True)
    attacked = policy.act(obs, deterministic=True)
    moved = np.abs(attacked - own)
    assert (moved <= 0.3 + 1e-6).all() and moved.max() > 0.05


def test_the_released_variant_trains_with_its_attack():
    agent = make_agent(radius=0.3, attack_variant="released")
    steps = 20
    for it in range(10):
        logs = agent.train_iteration(it)
    executed = np.array([env.actions[-steps:] for env in agent.envs])
    buffer = agent.protagonist_player.buffer
    stored = buffer.data[:, buffer.size - steps : buffer.size, 1].numpy()
    moved = np.abs(executed - stored)
    assert (moved <= 0.3 + 1e-6).all() and moved.max() > 0.05
    assert logs[0]["attack/radius"] == 0.3
