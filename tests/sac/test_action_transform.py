"""``ActionTransform``: called as its docstring says (arguments, return, when), never in evaluation."""

import numpy as np
import pytest
import torch

from qarl_bench.run.rollout import run_episodes
from qarl_bench.sac import SACFamilyAgent
from qarl_bench.sac.engine import ActionTransform, run_phase
from qarl_bench.sac.learner import SAC, SACParams
from qarl_bench.sac.seeding import numpy_streams
from qarl_bench.testing import PointMass, toy_context

SMALL = SACParams(hidden=(16, 16), batch_size=16, learning_starts=15, actor_starts=25)


class Recording(PointMass):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.executed = []

    def step(self, p, a):
        self.executed.append((p.copy(), None if a is None else a.copy()))
        return super().step(p, a)


class Probe:
    """A transform that checks its arguments and returns a known change of them."""

    def __init__(self, k: int, obs_dim: int):
        self.k, self.obs_dim, self.calls = k, obs_dim, []

    def __call__(self, obs, protagonist_action, adversary_action, slot):
        assert isinstance(obs, torch.Tensor) and obs.dtype == torch.float32
        assert obs.shape == (self.k, self.obs_dim)
        assert protagonist_action.shape == (self.k, 1)
        assert torch.all(protagonist_action.abs() <= 1)
        assert isinstance(slot, np.ndarray) and slot.dtype == np.int64 and slot.shape == (self.k,)
        self.calls.append((slot.copy(), None if adversary_action is None else adversary_action.clone(),
                           protagonist_action.clone()))
        executed_adversary = None if adversary_action is None else -adversary_action
        return 0.5 * protagonist_action, executed_adversary


@pytest.mark.parametrize("with_adversary,values", [(True, None), (False, None), (True, "values")])
def test_run_phase_calls_the_transform_as_documented(with_adversary, values):
    k, episodes, horizon = 2, 3, 10
    envs = [Recording(horizon=horizon) for _ in range(k)]
    extra = 1 if values else 0
    kw = dict(obs_dim=1 + extra, act_dim=1, seeds=[0, 1], gamma=0.99, capacity=100)
    protagonist = SAC(SMALL, role="protagonist", **kw)
    adversary = SAC(SMALL, role="adversary", **kw) if with_adversary else None
    probe: ActionTransform = Probe(k, 1 + extra)
    scale = np.array([[1.0, 2.0, 3.0]] * k)
    run_phase(envs, protagonist=protagonist, adversary=adversary, learner="protagonist",
              episodes=episodes, episode_rngs=numpy_streams([0, 1], "episodes"),
              values=np.ones((k, episodes)) if values else None, adversary_scale=scale,
              transform=probe)
    assert len(probe.calls) == episodes * horizon  # once per environment step, all K at once
    for t, (slot, a_adv, a_p) in enumerate(probe.calls):
        assert np.array_equal(slot, np.full(k, t // horizon))  # the episode's index in the phase
        assert (a_adv is None) == (not with_adversary)
        for i, env in enumerate(envs):
            executed_p, executed_a = env.executed[t]
            np.testing.assert_allclose(executed_p, 0.5 * a_p[i].numpy(), rtol=1e-6)
            if with_adversary:  # the returned adversary action, times adversary_scale
                np.testing.assert_allclose(executed_a, -a_adv[i].numpy() * scale[i, t // horizon],
                                           rtol=1e-6)
            else:
                assert executed_a is None


class Transformed(SACFamilyAgent):
    """A minimal agent that trains through a transform, to check that evaluation never calls it."""

    def __init__(self, params, ctx):
        super().__init__(params, ctx, with_adversary=True)
        self.probe = Probe(self.k, self.spec.obs_dim)

    def train_iteration(self, iteration):
        result = self.phase("protagonist", transform=self.probe)
        self.iterations_done += 1
        return [{"train/return": result.mean_return(s)} for s in range(self.k)]


def test_evaluation_never_calls_the_transform():
    ctx = toy_context(seeds=(0, 1), iterations=1, episodes=1, horizon=10)
    agent = Transformed(SMALL, ctx)
    agent.train_iteration(0)
    trained = len(agent.probe.calls)
    assert trained == 10
    envs = [ctx.make_env() for _ in range(2)]
    run_episodes(envs, agent.protagonist(), agent.adversary(), np.array([[1, 2], [1, 2]]))
    assert len(agent.probe.calls) == trained
