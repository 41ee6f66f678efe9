"""The training rollouts: lockstep phases of exact length, who stores what, per-episode values."""

import math

import numpy as np
import pytest
import torch

from qarl_bench.sac.engine import run_phase
from qarl_bench.sac.learner import SAC, SACParams
from qarl_bench.sac.seeding import numpy_streams, per_seed_randn
from qarl_bench.testing import PointMass

SMALL = SACParams(hidden=(16, 16), batch_size=16, learning_starts=15, actor_starts=25)


class Recording(PointMass):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.log = []  # (protagonist action, adversary action, reward, terminated, truncated)
        self.resets = 0

    def reset(self, seed):
        self.resets += 1
        return super().reset(seed)

    def step(self, p, a):
        out = super().step(p, a)
        self.log.append((p.copy(), None if a is None else a.copy(), out[1], out[2], out[3]))
        return out


def _setup(seeds, obs_extra=0, params=SMALL, **env):
    envs = [Recording(**env) for _ in seeds]
    kw = dict(obs_dim=1 + obs_extra, act_dim=1, seeds=list(seeds), gamma=0.99, capacity=500)
    protagonist = SAC(params, role="protagonist", **kw)
    adversary = SAC(params, role="adversary", **kw)
    return envs, protagonist, adversary, numpy_streams(seeds, "episodes")


def _rows(player):
    return player.buffer.data[:, : player.buffer.size]


def test_a_phase_is_exactly_episodes_times_horizon_and_only_the_learner_stores():
    envs, prot, adv, rngs = _setup([0, 1], horizon=10)
    result = run_phase(envs, protagonist=prot, adversary=adv, learner="protagonist", episodes=3,
                       episode_rngs=rngs)
    assert result.env_steps == 30 and prot.stored == 30 and adv.stored == 0
    assert [len(r) for r in result.returns] == [3, 3]
    assert all(len(env.log) == 30 and env.resets == 3 for env in envs)
    assert prot.updates == 6  # update_every 3, from 15 stored: at 15, 18, ..., 30
    # truncation at the horizon is bootstrapped: no stored done
    assert torch.count_nonzero(_rows(prot)[..., -2]) == 0


def test_early_termination_restarts_and_keeps_the_budget_exact():
    envs, prot, adv, rngs = _setup([0, 1], horizon=10, escape=0.9, dt=0.6)
    result = run_phase(envs, protagonist=prot, adversary=adv, learner="protagonist", episodes=3,
                       episode_rngs=rngs)
    assert prot.stored == 30
    for i, env in enumerate(envs):
        terminated = sum(1 for *_, term, _ in env.log if term)
        assert terminated > 0 and len(env.log) == 30
        assert env.resets > 3
        # stored done flags are exactly the terminations
        assert int(_rows(prot)[i, :, -2].sum()) == terminated
        # finished episodes only: the cut one at the phase's end is left out
        finished = sum(1 for *_, term, trunc in env.log if term or trunc)
        assert len(result.returns[i]) == finished


def test_returns_and_discounted_returns_are_the_protagonists():
    envs, prot, adv, rngs = _setup([3], horizon=10)
    result = run_phase(envs, protagonist=prot, adversary=adv, learner="adversary", episodes=2,
                       episode_rngs=rngs)
    rewards = np.array([r for _, _, r, _, _ in envs[0].log]).reshape(2, 10)
    assert np.allclose(result.returns[0], rewards.sum(1))
    assert np.allclose(result.discounted[0], (rewards * 0.99 ** np.arange(10)).sum(1))
    # the adversary learned from -r
    assert torch.allclose(_rows(adv)[0, :, 2], -torch.tensor(rewards.ravel(), dtype=torch.float32))
    assert prot.stored == 0 and adv.stored == 20


def test_episode_values_are_appended_and_temperatures_stored_per_episode():
    envs, prot, adv, rngs = _setup([0, 1], obs_extra=1, horizon=5)
    values = np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    seen = []
    result = run_phase(envs, protagonist=prot, adversary=adv, learner="adversary", episodes=3,
                       episode_rngs=rngs, values=values, temperatures=values * 10,
                       on_episode=lambda i, v, r, d: seen.append((i, v)))
    rows = _rows(adv).numpy()
    slots = np.repeat(np.arange(3), 5)
    assert np.allclose(rows[:, :, 1], values[:, slots])  # obs = [x, value]
    assert np.allclose(rows[:, :, 5], values[:, slots])  # next obs carries the same value
    assert np.allclose(rows[:, :, -1], 10 * values[:, slots])
    assert np.allclose(result.values, values)
    assert sorted(seen) == sorted((i, v) for i in range(2) for v in values[i])


def test_wrong_observation_width_is_refused():
    envs, prot, adv, rngs = _setup([0], horizon=5)
    with pytest.raises(ValueError, match="expects obs"):
        run_phase(envs, protagonist=prot, adversary=adv, learner="protagonist", episodes=1,
                  episode_rngs=rngs, values=np.zeros((1, 1)))


def test_adversary_scale_shrinks_only_the_executed_force():
    envs, prot, adv, rngs = _setup([0], horizon=5)
    run_phase(envs, protagonist=prot, adversary=adv, learner="adversary", episodes=2,
              episode_rngs=rngs, adversary_scale=np.array([[0.25, 1.0]]))
    executed = np.array([a[0] for _, a, *_ in envs[0].log])
    stored = _rows(adv)[0, :, 1].numpy()
    assert np.allclose(executed[:5], 0.25 * stored[:5], atol=1e-6)
    assert np.allclose(executed[5:], stored[5:], atol=1e-6)


def test_without_adversary_no_force_is_applied():
    envs, prot, _, rngs = _setup([0], horizon=5)
    run_phase(envs, protagonist=prot, adversary=None, learner="protagonist", episodes=1,
              episode_rngs=rngs)
    assert all(a is None for _, a, *_ in envs[0].log)
    with pytest.raises(ValueError):
        run_phase(envs, protagonist=prot, adversary=None, learner="adversary", episodes=1,
                  episode_rngs=rngs)


def test_uniform_warmup_plays_uniform_actions_until_learning_starts():
    params = SMALL.model_copy(update={"warmup_actions": "uniform", "learning_starts": 8})
    envs, prot, adv, rngs = _setup([0], params=params, horizon=10)
    gens = [torch.Generator().set_state(g.get_state()) for g in prot.act_rng]
    run_phase(envs, protagonist=prot, adversary=adv, learner="protagonist", episodes=1,
              episode_rngs=rngs)
    noise = per_seed_randn(gens, (10, 1), torch.device("cpu"))[0, :, 0]
    uniform = torch.erf(noise / math.sqrt(2.0))
    stored = _rows(prot)[0, :, 1]
    assert torch.allclose(stored[:8], uniform[:8])
    assert not torch.allclose(stored[8:], uniform[8:])


def _train(seeds):
    envs, prot, adv, rngs = _setup(seeds, horizon=10, escape=1.2)
    for _ in range(2):
        for learner in ("adversary", "protagonist"):
            run_phase(envs, protagonist=prot, adversary=adv, learner=learner, episodes=4,
                      episode_rngs=rngs)
    return prot, adv


def test_a_seed_trains_identically_alone_and_inside_a_batch():
    alone_p, alone_a = _train([1])
    batch_p, batch_a = _train([4, 1, 9])
    assert alone_p.updates > 10 and alone_a.updates > 10
    for alone, batch in ((alone_p, batch_p), (alone_a, batch_a)):
        for (name, x), (_, y) in zip(alone.actor.state_dict().items(),
                                     batch.actor.state_dict().items(), strict=True):
            assert torch.equal(x[0], y[1]), name
        for (name, x), (_, y) in zip(alone.critic.state_dict().items(),
                                     batch.critic.state_dict().items(), strict=True):
            assert torch.equal(x[0:2], y[2:4]), name
        assert torch.equal(alone.log_temperature[0], batch.log_temperature[1])
    # and the other seeds really are different
    assert not torch.equal(batch_p.actor.net.layers[0].weight[0],
                           batch_p.actor.net.layers[0].weight[1])


def test_one_transfer_each_way_per_step_for_the_whole_group(monkeypatch):
    from qarl_bench.sac import engine

    counts = {"up": 0, "down": 0}
    real_upload, real_download = engine.upload, engine.download

    def upload(array, device):
        counts["up"] += 1
        return real_upload(array, device)

    def download(tensor):
        counts["down"] += 1
        return real_download(tensor)

    monkeypatch.setattr(engine, "upload", upload)
    monkeypatch.setattr(engine, "download", download)
    envs, prot, adv, rngs = _setup([0, 1, 2], obs_extra=1, horizon=10, escape=0.9, dt=0.6)
    result = run_phase(envs, protagonist=prot, adversary=adv, learner="adversary", episodes=3,
                       episode_rngs=rngs, values=np.full((3, 3), 0.5))
    assert sum(map(len, result.returns)) > 9  # early terminations restarted episodes mid-phase
    # both players act on one upload of the observations, their actions come down together, and
    # the step's transitions travel up with the next step's observations (the first step's
    # observations alone, the last step's transitions alone)
    assert counts == {"up": 31, "down": 30} and adv.stored == 30
