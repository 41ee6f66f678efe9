"""The two-player environments through PettingZoo's parallel API (the optional extra)."""

import numpy as np
import pytest

pettingzoo = pytest.importorskip("pettingzoo", reason="the pettingzoo extra is not installed")

from pettingzoo.test import parallel_api_test  # noqa: E402

from qarl_bench import envs  # noqa: E402
from qarl_bench.envs.pettingzoo import to_pettingzoo  # noqa: E402


def test_passes_pettingzoos_parallel_api_test():
    parallel_api_test(to_pettingzoo(envs.load("cartpole-swingup", horizon=30)), num_cycles=40)


def test_players_get_opposite_rewards_and_the_adversary_pushes():
    pz = to_pettingzoo(envs.load("cartpole-swingup", horizon=20))
    obs, _ = pz.reset(seed=3)
    assert set(obs) == {"protagonist", "adversary"}
    pushed, calm = [], []
    for push, out in ((1.0, pushed), (0.0, calm)):
        pz.reset(seed=3)
        while pz.agents:
            actions = {"protagonist": np.zeros(1, np.float32),
                       "adversary": np.full(pz.action_space("adversary").shape, push, np.float32)}
            o, r, term, trunc, _ = pz.step(actions)
            assert r["adversary"] == -r["protagonist"]
            out.append(o["protagonist"])
    assert len(pushed) == len(calm) == 20 and trunc["protagonist"]
    assert not np.allclose(pushed[-1], calm[-1])  # the force moved the pole


def test_same_seed_same_episode():
    def episode():
        pz = to_pettingzoo(envs.load("cartpole-swingup", horizon=10))
        pz.reset(seed=7)
        rng = np.random.default_rng(0)
        seq = []
        while pz.agents:
            o, *_ = pz.step({a: rng.uniform(-1, 1, pz.action_space(a).shape) for a in pz.agents})
            seq.append(o["adversary"])
        return np.array(seq)

    assert np.array_equal(episode(), episode())
