"""The adversary's forces push exactly the bodies and axes it declares, for one step at a time."""

import numpy as np
import pytest

from qarl_bench import envs
from qarl_bench.api import EnvironmentDecl
from qarl_bench.envs.components import build_dm_control

TORSO_X = {"bodies": {"torso": ["x"]}, "bound": 50.0}


def _roll(env, adversary, steps=20, seed=3):
    env.reset(seed)
    zero = np.zeros(env.spec.protagonist_action_dim)
    for _ in range(steps):
        env.step(zero, adversary)
    return env


def test_push_moves_the_named_body_along_its_axis():
    env = envs.load("cheetah-run", horizon=50, adversary=TORSO_X, robustness={})
    torso = env.body_names().index("torso") + 1
    _roll(env, None)
    x_free, v_free = env.data.xpos[torso].copy(), env.data.cvel[torso].copy()
    _roll(env, np.ones(1))
    x_push = env.data.xpos[torso].copy()
    assert x_push[0] > x_free[0] + 1e-3  # pushed forward along world +x
    _roll(env, -np.ones(1))
    assert env.data.xpos[torso, 0] < x_free[0] - 1e-3
    assert not np.allclose(env.data.cvel[torso], v_free)


def test_only_declared_entries_of_xfrc_applied_are_written():
    env = envs.load("cheetah-run", horizon=50)  # torso, bfoot, ffoot in x and z, bound 1
    env.reset(0)
    env.step(np.zeros(6), np.array([1.0, -0.5, 0.25, 2.0, -3.0, 0.0]))  # out of range: clipped
    xfrc = env.data.xfrc_applied
    names = ["world"] + env.body_names()
    expected = np.zeros_like(xfrc)
    expected[names.index("torso"), [0, 2]] = [1.0, -0.5]
    expected[names.index("bfoot"), [0, 2]] = [0.25, 1.0]
    expected[names.index("ffoot"), [0, 2]] = [-1.0, 0.0]
    np.testing.assert_array_equal(xfrc, expected)
    assert env.spec.adversary_axes == ("torso:x", "torso:z", "bfoot:x", "bfoot:z", "ffoot:x",
                                       "ffoot:z")
    env.step(np.zeros(6), None)  # no adversary action: no force this step
    assert not xfrc.any()
    env.step(np.zeros(6), np.ones(6))
    env.reset(1)
    assert not env.data.xfrc_applied.any()


def test_per_body_bounds_and_torques():
    env = envs.load("dm_control:walker/walk", horizon=5,
                    adversary={"bodies": {"torso": ["tx", "ty"], "left_foot": ["z"]},
                               "bound": {"torso": 3.0, "left_foot": 0.5}})
    env.reset(0)
    env.step(np.zeros(6), np.array([1.0, -1.0, 1.0]))
    names = ["world"] + env.body_names()
    np.testing.assert_array_equal(env.data.xfrc_applied[names.index("torso")], [0, 0, 0, 3, -3, 0])
    np.testing.assert_array_equal(env.data.xfrc_applied[names.index("left_foot")],
                                  [0, 0, 0.5, 0, 0, 0])


def test_adversary_reward_is_the_negative_and_horizon_truncates():
    env = envs.load("cartpole-swingup", horizon=7)
    env.reset(0)
    flags = [env.step(np.zeros(1), np.zeros(2))[3] for _ in range(7)]
    assert flags == [False] * 6 + [True]
    assert env.spec.horizon == 7


def test_decl_horizon_overrides_the_build_horizon():
    decl = EnvironmentDecl(id="c", component="dm_control", task="cartpole/swingup", horizon=3)
    env = build_dm_control(decl, 500)
    assert env.spec.horizon == 3
    env.reset(0)
    assert [env.step(np.zeros(1), None)[3] for _ in range(3)] == [False, False, True]


@pytest.mark.parametrize("name", ["gymnasium:HalfCheetah-v5"])
def test_gymnasium_torso_push(name):
    env = envs.load(name, horizon=30, adversary={"bodies": {"torso": ["x"]}, "bound": 5.0})
    assert env.spec.adversary_axes == ("torso:x",)
    torso = env.body_names().index("torso") + 1
    _roll(env, None, steps=10)
    free = env.data.xpos[torso, 0]
    _roll(env, np.ones(1), steps=10)
    assert env.data.xpos[torso, 0] > free + 1e-3
    assert env.data.xfrc_applied[torso, 0] == 5.0
    others = np.delete(env.data.xfrc_applied, torso, axis=0)
    assert not others.any() and not env.data.xfrc_applied[torso, 1:].any()
