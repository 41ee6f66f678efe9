"""The quadruped navigation task: goal reward, wind only inside its patch, termination when upside down."""

import mujoco
import numpy as np
import pytest

from qarl_bench import envs


@pytest.fixture(scope="module")
def wind_env():
    return envs.load("quadruped-navigation-wind", horizon=50)


def _place(env, x, y=0.0):
    env.physics.named.data.qpos["root"][:2] = x, y
    mujoco.mj_forward(env.model, env.data)


def test_wind_pushes_all_bodies_along_y_only_inside_the_patch(wind_env):
    env = wind_env
    assert env.spec.adversary_action_dim == 1 and env.spec.adversary_axes == ("wind:y",)
    zero = np.zeros(env.spec.protagonist_action_dim)
    env.reset(0)
    _place(env, 6.0)
    env.step(zero, np.ones(1))  # full wind: 600 N in total over the 17 bodies
    xfrc = env.data.xfrc_applied
    np.testing.assert_allclose(xfrc[1:, 1], 600.0 / 17)
    assert xfrc[1:, 1].sum() == pytest.approx(600.0)
    assert not np.delete(xfrc, 1, axis=1).any() and not xfrc[0].any()
    env.step(zero, -np.ones(1))  # action -1 is no wind
    assert not xfrc.any()
    env.reset(0)
    _place(env, 2.0)
    env.step(zero, np.ones(1))
    assert not env.data.xfrc_applied.any()


def test_wind_robustness_option_is_a_constant_wind(wind_env):
    env = wind_env
    env.reset(0)
    env.perturb({"wind": 1200.0})
    _place(env, 5.0)
    env.step(np.zeros(12), None)
    assert env.data.xfrc_applied[1:, 1].sum() == pytest.approx(1200.0)
    env.restore()
    env.step(np.zeros(12), None)
    assert not env.data.xfrc_applied.any()


def test_goal_reward_and_success(wind_env):
    env = wind_env
    env.reset(0)
    _place(env, 9.5)
    upright = float(env.physics.torso_upright())
    reward = env.task.get_reward(env.physics)
    distance = env.goal_distance()
    assert distance == pytest.approx(0.5, abs=1e-6) and env.success()
    assert reward == pytest.approx(min(1.0, (upright + 1) / 2) * 5 * np.exp(-0.2 * distance))
    _place(env, 0.0)
    assert not env.success() and env.goal_distance() == pytest.approx(10.0, abs=1e-6)
    obs = env.task.get_observation(env.physics)
    assert list(obs)[-1] == "goal" and np.linalg.norm(obs["goal"][:2]) == pytest.approx(10, abs=0.6)


def test_quadruped_ends_when_upside_down():
    env = envs.load("quadruped-walk", horizon=50)
    env.reset(0)
    env.physics.named.data.qpos["root"][3:] = [0.0, 1.0, 0.0, 0.0]  # rolled over
    mujoco.mj_forward(env.model, env.data)
    _, _, terminated, _ = env.step(np.zeros(12), None)
    assert terminated and env.spec.terminates_early
