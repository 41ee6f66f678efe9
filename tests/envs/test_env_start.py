"""Every preset starts its episodes in a state the episode can go on from."""

import numpy as np
import pytest

from qarl_bench import envs

PRESETS = [name for name, c in envs.all_components().items() if "backend" not in c.tags]
SEEDS = 200


@pytest.mark.parametrize("name", PRESETS)
def test_no_preset_episode_ends_at_its_first_step(name):
    env = envs.load(name, horizon=5)
    rng = np.random.default_rng(0)
    ended = []
    for seed in range(SEEDS):
        env.reset(seed)
        action = rng.uniform(-1, 1, env.spec.protagonist_action_dim)
        _, _, terminated, _ = env.step(action, None)
        if terminated:
            ended.append(seed)
    env.close()
    assert not ended, f"{name}: {len(ended)} of {SEEDS} episodes end at the first step (seeds {ended[:5]})"


def test_quadruped_presets_start_at_the_initial_pose_facing_x():
    for name in ("quadruped-walk", "quadruped-run", "quadruped-navigation-wind"):
        env = envs.load(name, horizon=5)
        starts = []
        for seed in range(3):
            env.reset(seed)
            starts.append(env.physics.data.qpos.copy())
            xmat = env.physics.named.data.xmat["torso"].reshape(3, 3)
            assert env.physics.torso_upright() > 0.999
            assert xmat[0, 0] > 0.999  # the torso's x axis points along world +x (to the goal)
            assert env.physics.data.ncon == 0
        np.testing.assert_array_equal(starts[0], starts[1])
        np.testing.assert_array_equal(env.physics.model.qpos0[:3], starts[0][:3])
        env.close()


def test_the_suite_start_stays_available():
    plain = envs.load("quadruped-walk", horizon=5, options={"start": "suite"})
    upright = envs.load("quadruped-walk", horizon=5, options={"start": "upright"})
    drawn = []
    for seed in range(6):
        plain.reset(seed)
        upright.reset(seed)
        drawn.append(float(plain.physics.torso_upright()))
        assert upright.physics.torso_upright() > 0.99
    assert min(drawn) < 0  # the suite's own start can be upside down


def test_start_is_checked():
    with pytest.raises(Exception, match="start must be one of"):
        envs.load("quadruped-walk", horizon=5, options={"start": "sideways"})
    with pytest.raises(Exception, match="start is for quadruped"):
        envs.load("cheetah-run", horizon=5, options={"start": "initial"})
