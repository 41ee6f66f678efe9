"""Each player's view is a valid gymnasium environment."""

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from qarl_bench import envs
from qarl_bench.envs.views import AdversaryView, ProtagonistView


class ConstantPolicy:  # the batched Policy protocol
    def __init__(self, value):
        self.value = np.asarray(value, float)

    def act(self, obs, deterministic):
        return np.repeat(self.value[None], len(obs), axis=0)


@pytest.mark.parametrize("name", ["cartpole-swingup", "gym-hopper-torso"])
def test_views_pass_gymnasium_check_env(name):
    env = envs.load(name, horizon=20)
    spec = env.spec
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*Box observation space (minimum|maximum).*")
        check_env(ProtagonistView(env), skip_render_check=True)
        check_env(ProtagonistView(env, ConstantPolicy(np.ones(spec.adversary_action_dim))),
                  skip_render_check=True)
        check_env(AdversaryView(env, lambda obs: np.zeros(spec.protagonist_action_dim)),
                  skip_render_check=True)


def test_adversary_view_reward_is_the_negative_and_forces_apply():
    env = envs.load("cartpole-swingup", horizon=5)
    view = AdversaryView(env, ConstantPolicy([0.3]))
    obs, _ = view.reset(seed=1)
    _, reward, *_ = view.step(np.array([1.0, -1.0], np.float32))
    np.testing.assert_array_equal(env.data.xfrc_applied[2, [0, 2]], [2.0, -2.0])  # pole_1, 2 N
    twin = envs.load("cartpole-swingup", horizon=5)
    twin.reset(int(np.random.default_rng(1).integers(2**31)))  # the view's seed draw
    _, r, *_ = twin.step(np.array([0.3]), np.array([1.0, -1.0]))
    assert reward == -r
