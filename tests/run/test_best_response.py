"""The best-response adversary learns to hurt a frozen protagonist, and stays out of training."""

import numpy as np

from qarl_bench.api import AgentContext, Budget
from qarl_bench.builtins.random_agent import RandomAgent, RandomParams
from qarl_bench.envs import load
from qarl_bench.run.best_response import train_best_response
from qarl_bench.run.rollout import run_episodes
from qarl_bench.sac.learner import SACParams
from qarl_bench.suite.schema import BestResponseConfig


def context(make_env, seeds):
    return AgentContext(spec=make_env().spec, make_env=make_env, seeds=seeds,
                        budget=Budget(1, 1, 40))


def test_best_response_on_real_physics_is_seeded_and_bounded():
    make_env = lambda: load("cartpole-balance", horizon=40)  # noqa: E731
    ctx = context(make_env, [0, 1])
    agent = RandomAgent(RandomParams(low=0.0, high=0.0), ctx)  # a frozen "do nothing" protagonist
    cfg = BestResponseConfig(steps=400, seed=5)
    small = SACParams(hidden=(32, 32), batch_size=32)
    first = train_best_response(agent, make_env, cfg, seeds=[0, 1], params=small)
    again = train_best_response(agent, make_env, cfg, seeds=[0, 1], params=small)
    obs = np.stack([make_env().reset(3), make_env().reset(4)])
    a, b = first.act(obs, True), again.act(obs, True)
    assert a.shape == (2, make_env().spec.adversary_action_dim)
    np.testing.assert_array_equal(a, b)  # same seeds, same adversary
    assert np.all(np.abs(a) <= 1.0)
    envs = [make_env(), make_env()]
    seeds = np.array([[11, 12], [11, 12]])
    pushed = run_episodes(envs, agent.protagonist(), first, seeds)
    calm = run_episodes(envs, agent.protagonist(), None, seeds)
    assert not np.allclose(pushed, calm)


def test_no_adversary_no_best_response():
    make_env = lambda: load("cartpole-balance", horizon=20, adversary=None)  # noqa: E731
    agent = RandomAgent(RandomParams(), context(make_env, [0]))
    assert train_best_response(agent, make_env, BestResponseConfig(steps=50), seeds=[0]) is None
