"""Batched episodes over K environments (one per seed): the host's evaluation loop.

Each environment runs its own episode to its own end; finished ones stop stepping. Returns are
undiscounted sums of the protagonist's reward (the paper's evaluation protocol).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from qarl_bench.api import Policy, TwoPlayerEnv


def run_episodes(
    envs: Sequence[TwoPlayerEnv],
    protagonist: Policy,
    adversary: Policy | None,
    episode_seeds: np.ndarray,
    deterministic: bool = True,
) -> np.ndarray:
    """Play ``episode_seeds.shape[1]`` episodes in each of the K environments.

    episode_seeds: (K, n) integer seeds, one per episode. Returns undiscounted returns, shape (K, n).
    Policies are called once per control step for all K environments together.
    """
    k, n = episode_seeds.shape
    assert len(envs) == k
    returns = np.zeros((k, n))
    for e in range(n):
        obs = np.stack([env.reset(int(episode_seeds[i, e])) for i, env in enumerate(envs)])
        alive = np.ones(k, dtype=bool)
        while alive.any():
            action = protagonist.act(obs, deterministic)
            adv = adversary.act(obs, deterministic) if adversary is not None else None
            for i in np.flatnonzero(alive):
                o, r, terminated, truncated = envs[i].step(action[i], None if adv is None else adv[i])
                obs[i] = o
                returns[i, e] += r
                if terminated or truncated:
                    alive[i] = False
    return returns
