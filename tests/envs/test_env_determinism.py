"""Same seed, same episode; a zero adversary is exactly the plain simulator."""

import gymnasium
import numpy as np
import pytest
from dm_control import suite

from qarl_bench import envs


def actions(dim, n=60, seed=0):
    return np.random.default_rng(seed).uniform(-1, 1, (n, dim))


def run(env, seed, protagonist, adversary=None):
    out = [env.reset(seed)]
    for t, a in enumerate(protagonist):
        obs, reward, terminated, _ = env.step(a, None if adversary is None else adversary[t])
        out.append(np.append(obs, reward))
        if terminated:
            break
    return np.concatenate(out)


@pytest.mark.parametrize("name", ["cheetah-run", "walker-walk", "quadruped-walk",
                                  "gym-hopper-torso"])
def test_same_seed_same_trajectory(name):
    env = envs.load(name, horizon=100)
    a = actions(env.spec.protagonist_action_dim)
    adv = actions(env.spec.adversary_action_dim, seed=1)
    first = run(env, 11, a, adv)
    other = run(env, 12, a, adv)
    np.testing.assert_array_equal(run(env, 11, a, adv), first)
    if name.startswith("quadruped"):  # starts at the model's initial pose, upright: no random start
        np.testing.assert_array_equal(other, first)
    else:
        assert first.shape != other.shape or not np.array_equal(first, other)
    np.testing.assert_array_equal(run(envs.load(name, horizon=100), 11, a, adv), first)


@pytest.mark.parametrize("domain,task", [("cheetah", "run"), ("walker", "walk"), ("hopper", "hop")])
def test_zero_adversary_is_the_plain_dm_control_env(domain, task):
    env = envs.load(f"{domain}-{task}", horizon=100)
    a = actions(env.spec.protagonist_action_dim)
    zero = np.zeros((len(a), env.spec.adversary_action_dim))
    ours = run(env, 4, a, zero)
    no_adversary = run(envs.load(f"dm_control:{domain}/{task}", horizon=100), 4, a)
    np.testing.assert_array_equal(ours, no_adversary)
    bare = suite.load(domain, task, task_kwargs={"random": 4})
    out = [np.concatenate([np.ravel(v) for v in bare.reset().observation.values()])]
    for action in a:
        ts = bare.step(action)
        out.append(np.append(np.concatenate([np.ravel(v) for v in ts.observation.values()]),
                             ts.reward))
    np.testing.assert_array_equal(ours, np.concatenate(out))


def test_zero_adversary_is_the_plain_gymnasium_env():
    env = envs.load("gym-halfcheetah-torso", horizon=100)
    a = actions(6)
    ours = run(env, 9, a, np.zeros((len(a), 2)))
    bare = gymnasium.make("HalfCheetah-v5")
    out = [bare.reset(seed=9)[0]]
    for action in a:
        obs, reward, *_ = bare.step(action)
        out.append(np.append(obs, reward))
    np.testing.assert_array_equal(ours, np.concatenate(out))


def test_gymnasium_time_limit_is_replaced_by_the_horizon():
    env = envs.load("gymnasium:InvertedPendulum-v5", horizon=3)
    env.reset(0)
    assert [env.step(np.zeros(1), None)[3] for _ in range(3)] == [False, False, True]
    env = envs.load("gymnasium:Swimmer-v5", horizon=1005)  # gymnasium's own limit is 1000
    env.reset(0)
    truncated = [env.step(np.zeros(2), None)[3] for _ in range(1005)]
    assert not any(truncated[:-1]) and truncated[-1]
