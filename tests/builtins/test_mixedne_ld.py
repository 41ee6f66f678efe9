"""MixedNE-LD: the executed mixture, what is stored, which way each actor moves, the target's actors,
evaluation at delta = 0, and seeds independent of their batch."""

import copy

import numpy as np
import pytest
import torch

from qarl_bench.api import AgentContext, Budget
from qarl_bench.builtins.mixedne_ld import MixedNEParams
from qarl_bench.builtins.mixedne_ld.agent import MixedNEAgent
from qarl_bench.registry import build_registry
from qarl_bench.sac.seeding import load_torch_states, torch_states
from qarl_bench.testing import PointMass

TINY = dict(hidden=(8,), batch_size=8, learning_starts=8, actor_starts=8)
HORIZON = 20


class Recorder(PointMass):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.actions: list[float] = []

    def step(self, protagonist_action, adversary_action):
        assert adversary_action is None  # the environment's force adversary never plays
        self.actions.append(float(protagonist_action[0]))
        return super().step(protagonist_action, adversary_action)


def make_agent(seeds=(0, 1), **params):
    ctx = AgentContext(spec=Recorder().spec, make_env=lambda: Recorder(horizon=HORIZON),
                       seeds=list(seeds), budget=Budget(5, 1, HORIZON))
    return MixedNEAgent(MixedNEParams(**{**TINY, **params}), ctx)


def test_it_executes_the_mixture_and_stores_the_executed_action():
    agent = make_agent(delta=0.3)
    pair = agent.protagonist_player
    obs = torch.linspace(-1, 1, 2)[:, None]
    with torch.no_grad():
        mixture = 0.7 * agent.core.actor.act(obs, None) + 0.3 * pair.adversary_actor.act(obs, None)
    torch.testing.assert_close(pair.act(obs, None), mixture)
    agent.train_iteration(0)
    stored = pair.core.buffer.data[:, :HORIZON, 1].numpy()  # obs_dim 1: the action at column 1
    executed = np.array([env.actions for env in agent.envs], dtype=np.float32)
    np.testing.assert_array_equal(stored, executed)


def test_evaluation_plays_the_protagonist_alone():
    agent = make_agent(delta=0.5)
    agent.train_iteration(0)
    assert agent.adversary() is None
    obs = np.array([[0.3], [-0.4]])
    alone = agent.core.actor.act(torch.tensor(obs, dtype=torch.float32), None).detach().numpy()
    np.testing.assert_allclose(agent.protagonist().act(obs, deterministic=True), alone, rtol=1e-6)
    stochastic = agent.protagonist().act(obs, deterministic=False)
    assert not np.allclose(stochastic, alone)
    assert np.abs(stochastic - alone).max() < 0.1 * 6  # exploration std 0.1


def test_the_protagonist_ascends_and_the_adversary_descends_the_critic():
    agent = make_agent(sgld_noise=0.0, actor_starts=10**6)  # actors do not move while filling
    agent.train_iteration(0)
    pair = agent.protagonist_player
    protagonist, adversary = copy.deepcopy(agent.core.actor), copy.deepcopy(pair.adversary_actor)
    rng = torch_states(agent.core.update_rng)
    pair.update(actors=True)
    generators = [torch.Generator() for _ in rng]
    load_torch_states(generators, rng)
    batch = agent.core.buffer.sample(agent.params.batch_size, generators)  # the update's batch
    # The value of the old actors under the critic the actor step used (the critic steps first).
    value = agent.core.critic(batch.obs, pair.mix(protagonist(batch.obs), adversary(batch.obs)))
    value.min(dim=1).values.mean(dim=1).sum().backward()
    for old, new, sign in ((protagonist, agent.core.actor, 1), (adversary, pair.adversary_actor, -1)):
        # per seed, <parameter change, gradient of the value>: > 0 uphill, < 0 downhill
        per_seed = sum(((n.detach() - o.detach()) * o.grad).reshape(2, -1).sum(dim=1)
                       for o, n in zip(old.parameters(), new.parameters(), strict=True))
        assert (sign * per_seed > 0).all(), (sign, per_seed)


def test_the_critic_target_takes_each_players_next_action_from_its_own_target_actor():
    agent = make_agent(delta=0.4)
    agent.train_iteration(0)
    pair, core = agent.protagonist_player, agent.core
    batch = core.buffer.sample(8, [torch.Generator().manual_seed(s) for s in range(2)])
    with torch.no_grad():
        for p in pair.adversary_target.parameters():
            p.add_(0.5)  # make the two players' target actors clearly different
        mixed = 0.6 * pair.protagonist_target(batch.next_obs) + 0.4 * pair.adversary_target(
            batch.next_obs)
        next_q = core.critic_target(batch.next_obs, mixed).min(dim=1).values
    expected = batch.reward + core.gamma * (1 - batch.done) * next_q
    torch.testing.assert_close(pair.bootstrap(batch), expected)


def test_sgld_anneals_and_is_logged():
    agent = make_agent()
    logs = agent.train_iteration(0)[0]
    actor_steps = agent.counters()[0]["updates"]  # actors step from the first update on
    assert actor_steps > 0
    assert logs["sgld/lr"] == pytest.approx(3e-4 * (1 - 1e-5) ** actor_steps, rel=1e-9)
    assert logs["sgld/noise"] == pytest.approx(1e-3 * (1 - 5e-5) ** actor_steps, rel=1e-9)
    assert "loss/critic" in logs and "value/mixed" in logs


def test_adversary_bound_task_scales_the_adversary_to_the_force_bound():
    agent = make_agent(delta=0.3, adversary_bound="task")  # the toy's bound: 0.5
    pair = agent.protagonist_player
    obs = torch.linspace(-1, 1, 2)[:, None]
    with torch.no_grad():
        mixture = (0.7 * agent.core.actor.act(obs, None)
                   + 0.3 * 0.5 * pair.adversary_actor.act(obs, None))
    torch.testing.assert_close(pair.act(obs, None), mixture)
    assert pair.limit == pytest.approx(0.85)


def test_sequential_updates_move_the_adversary_against_the_updated_protagonist():
    agent = make_agent(sgld_noise=0.0, actor_starts=10**6, update_order="sequential")
    agent.train_iteration(0)
    pair, core = agent.protagonist_player, agent.core
    protagonist, adversary = copy.deepcopy(core.actor), copy.deepcopy(pair.adversary_actor)
    critic = copy.deepcopy(core.critic)  # the actors step first, against this critic
    rng = torch_states(core.update_rng)
    pair.update(actors=True)
    generators = [torch.Generator() for _ in rng]
    load_torch_states(generators, rng)
    batch = core.buffer.sample(agent.params.batch_size, generators)

    def value(p, a):
        with torch.no_grad():
            return critic(batch.obs, pair.mix(p(batch.obs), a(batch.obs))).min(dim=1).values.mean(1)

    assert (value(core.actor, adversary) > value(protagonist, adversary)).all()
    assert (value(core.actor, pair.adversary_actor) < value(core.actor, adversary)).all()


def test_compounded_noise_multiplies_the_two_decays():
    agent = make_agent(noise_schedule="compounded")
    logs = agent.train_iteration(0)[0]
    updates = agent.counters()[0]["updates"]
    base = 1e-3 * (1 - 5e-5) ** (max(updates - 2, 0) / 2)  # set before the last update
    assert logs["sgld/noise"] == pytest.approx(base * (1 - 5e-5) ** updates, rel=1e-9)


def test_a_seed_trains_the_same_alone_and_in_a_batch():
    together, alone = make_agent(seeds=(3, 4)), make_agent(seeds=(4,))
    for it in range(2):
        together.train_iteration(it)
        alone.train_iteration(it)
    obs = np.array([[0.1], [0.5]])
    np.testing.assert_array_equal(together.protagonist().act(obs, True)[1],
                                  alone.protagonist().act(obs[1:], True)[0])
    assert not np.array_equal(together.protagonist().act(obs, True)[0],
                              together.protagonist().act(obs, True)[1])


def test_its_capabilities_need_no_force_adversary():
    caps = build_registry().get("algorithm", "mixedne-ld").capabilities
    assert not caps.needs_adversary and not caps.uses_curriculum
    assert caps.phases_per_iteration == 1 and caps.seed_batching


def test_vs_adversary_mixture_plays_the_pair_at_delta():
    assert make_agent().adversary_point() is None
    agent = make_agent(vs_adversary="mixture")
    agent.train_iteration(0)
    policy, opponent = agent.adversary_point()
    assert opponent is None
    obs = np.linspace(-1, 1, 2)[:, None]
    x = torch.as_tensor(obs, dtype=torch.float32)
    pair = agent.protagonist_player
    mixed = (0.9 * pair.core.actor(x.unsqueeze(1)) + 0.1 * pair.adversary_actor(x.unsqueeze(1)))
    np.testing.assert_allclose(policy.act(obs, True), mixed.squeeze(1).detach().numpy(), rtol=1e-5)
    assert not np.allclose(policy.act(obs, True), agent.protagonist().act(obs, True))
