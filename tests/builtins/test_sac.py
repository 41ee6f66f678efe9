import io

import numpy as np
import pytest
import torch

from qarl_bench.builtins.sac import SACAlgorithmParams
from qarl_bench.builtins.sac.agent import SACAgent
from qarl_bench.registry import build_registry
from qarl_bench.run.rollout import run_episodes
from qarl_bench.testing import same_state, toy_context

SMALL = dict(hidden=(16, 16), batch_size=16, learning_starts=20, actor_starts=30)


@pytest.fixture(scope="module")
def registry():
    return build_registry()


def test_registered_with_described_params_and_paper_defaults(registry):
    component = registry.get("algorithm", "sac")
    assert component.description
    assert all(f.description for f in component.params.model_fields.values())
    p = component.params()
    assert (p.hidden, p.actor_lr, p.critic_lr, p.temperature_lr) == ((256, 256, 256), 1e-4, 3e-4,
                                                                     3e-4)
    assert (p.batch_size, p.tau, p.buffer_size, p.learning_starts, p.actor_starts) == (
        256, 0.005, 1_000_000, 3000, 5000)
    assert (p.initial_temperature, p.update_every) == (0.005, 3)
    caps = component.capabilities
    assert caps.seed_batching and not caps.needs_adversary and caps.phases_per_iteration == 1
    assert component.update_rate(p) == pytest.approx(1 / 3)
    assert component.update_rate(component.params(update_every=1, gradient_steps=2)) == 2


def test_unknown_param_is_refused():
    with pytest.raises(ValueError):
        SACAlgorithmParams(learning_rate=1e-3)


def test_buffer_allocation_is_capped_by_the_trial():
    agent = SACAgent(SACAlgorithmParams(**SMALL), toy_context(iterations=3, episodes=2, horizon=20))
    assert agent.protagonist_player.buffer.capacity == 3 * 2 * 20


def test_an_iteration_is_one_phase_with_curve_scalars():
    agent = SACAgent(SACAlgorithmParams(**SMALL), toy_context(seeds=[0, 1], episodes=2))
    rows = agent.train_iteration(0)
    assert len(rows) == 2 and 0 < rows[0]["train/return"] <= 20
    assert agent.counters() == [{"env_steps": 40, "updates": 7}] * 2
    assert {"loss/critic", "alpha/protagonist"} <= set(rows[0])
    assert agent.adversary() is None


def _train(agent, iterations):
    return [agent.train_iteration(i) for i in iterations]


def test_resume_equals_uninterrupted():
    ctx = toy_context(seeds=[0, 1], iterations=3)
    whole = SACAgent(SACAlgorithmParams(**SMALL), ctx)
    rows_whole = _train(whole, range(3))

    first = SACAgent(SACAlgorithmParams(**SMALL), ctx)
    _train(first, range(2))
    blob = io.BytesIO()
    torch.save(first.state_dict(), blob)
    blob.seek(0)
    resumed = SACAgent(SACAlgorithmParams(**SMALL), ctx)
    resumed.load_state_dict(torch.load(blob, weights_only=False))
    rows_resumed = _train(resumed, [2])

    assert same_state(whole.state_dict(), resumed.state_dict()) == []
    assert rows_resumed[0] == rows_whole[2]
    assert resumed.counters() == whole.counters()


def test_evaluating_does_not_disturb_training():
    ctx = toy_context(seeds=[0, 1])
    plain, evaluated = (SACAgent(SACAlgorithmParams(**SMALL), ctx) for _ in range(2))
    for i in range(2):
        plain.train_iteration(i)
        evaluated.train_iteration(i)
        run_episodes(evaluated.envs, evaluated.protagonist(), None, np.array([[5], [6]]),
                     deterministic=False)
    assert same_state(plain.protagonist_player.state_dict(),
                      evaluated.protagonist_player.state_dict()) == []


def test_policy_is_batched_and_deterministic_on_request():
    agent = SACAgent(SACAlgorithmParams(**SMALL), toy_context(seeds=[0, 1, 2]))
    policy = agent.protagonist()
    obs = np.zeros((3, 1))
    assert policy.act(obs, True).shape == (3, 1)
    assert np.array_equal(policy.act(obs, True), policy.act(obs, True))
    assert not np.array_equal(policy.act(obs, False), policy.act(obs, False))


def test_learns_to_hold_the_point_at_the_origin():
    params = SACAlgorithmParams(hidden=(32, 32), batch_size=64, learning_starts=100,
                                actor_starts=100, update_every=1, actor_lr=1e-3, critic_lr=1e-3,
                                initial_temperature=0.05)
    agent = SACAgent(params, toy_context(seeds=[0], iterations=6, episodes=5, horizon=20))
    for i in range(6):
        agent.train_iteration(i)
    after = run_episodes(agent.envs, agent.protagonist(), None, np.arange(10)[None]).mean()
    # From x0 ~ U[-1, 1] at speed 0.2 per step the best return is ~19.75; standing still ~13.3.
    assert after > 19.3


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a GPU")
def test_runs_on_cuda():
    agent = SACAgent(SACAlgorithmParams(**SMALL, device="cuda"), toy_context(seeds=[0, 1]))
    agent.train_iteration(0)
    assert agent.protagonist_player.buffer.data.is_cuda
    assert agent.protagonist().act(np.zeros((2, 1)), False).shape == (2, 1)


def test_vs_adversary_zero_force_is_its_protagonist_without_force():
    assert SACAgent(SACAlgorithmParams(**SMALL), toy_context(seeds=[0])).adversary_point() is None
    agent = SACAgent(SACAlgorithmParams(**SMALL, vs_adversary="zero-force"), toy_context(seeds=[0]))
    policy, opponent = agent.adversary_point()
    obs = np.zeros((1, 1))
    assert opponent is None
    assert np.array_equal(policy.act(obs, True), agent.protagonist().act(obs, True))
    assert "vs_adversary" not in SACAlgorithmParams(**SMALL).model_dump()  # ids stay at the default
