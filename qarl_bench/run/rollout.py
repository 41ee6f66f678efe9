"""Batched episodes over K environments (one per seed): the host's evaluation loop.

Each environment runs its own episode to its own end; finished ones stop stepping. Returns are
undiscounted sums of the protagonist's reward (the paper's evaluation protocol).
``run_episodes_batched`` plays W episodes of each seed at once (``evaluation.batch_width``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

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


class BatchedPolicy(Policy, Protocol):
    """A Policy that can also act for W episodes of each of its K seeds in one call (the batched
    evaluation of ``evaluation.batch_width``)."""

    def act_batch(self, obs: np.ndarray, deterministic: bool, episodes: np.ndarray,
                  steps: np.ndarray) -> np.ndarray:
        """obs (K, W, obs_dim) -> actions (K, W, action_dim) in [-1, 1].

        ``episodes`` (K, W): each row's episode seed (-1: a padded row, whose action is ignored);
        ``steps`` (K, W): the row's step within its episode. A row's action may depend only on its
        own observation, episode seed and step (stochastic noise included), never on other rows.
        """
        ...


def batched(policy: Policy | None) -> bool:
    """Whether ``policy`` (None: no policy) can play the batched evaluation: it has ``act_batch``
    and does not say otherwise with a false ``batchable``."""
    return policy is None or (callable(getattr(policy, "act_batch", None))
                              and bool(getattr(policy, "batchable", True)))


def run_episodes_batched(
    envs: Sequence[Sequence[TwoPlayerEnv]],
    protagonist: BatchedPolicy,
    adversary: BatchedPolicy | None,
    episode_seeds: np.ndarray,
    width: int,
    deterministic: bool = True,
) -> np.ndarray:
    """Play ``episode_seeds.shape[1]`` episodes for each of K seeds, ``width`` (W) at a time.

    envs: K rows of min(W, n) environments (a slot that would play no episode needs none);
    episode_seeds: (K, n).
    Slot w of seed k plays episodes w, w + W, w + 2W, ... in turn, each to its own end. Every step
    the policies see all K x W rows, finished and unused slots padded with a zero observation, so a
    row's numbers never depend on how many other episodes are running. Returns (K, n) undiscounted
    returns.
    """
    k, n = episode_seeds.shape
    assert len(envs) == k and all(len(row) >= min(width, n) for row in envs)
    returns = np.zeros((k, n))
    episode = np.full((k, width), -1, dtype=np.int64)  # the episode index each slot plays, -1 none
    seeds = np.full((k, width), -1, dtype=np.int64)
    steps = np.zeros((k, width), dtype=np.int64)
    obs: np.ndarray | None = None

    def start(i: int, w: int, e: int) -> None:
        nonlocal obs
        if e >= n:
            episode[i, w], seeds[i, w], steps[i, w] = -1, -1, 0
            if obs is not None:
                obs[i, w] = 0.0
            return
        o = envs[i][w].reset(int(episode_seeds[i, e]))
        if obs is None:
            obs = np.zeros((k, width, len(o)))
        obs[i, w] = o
        episode[i, w], seeds[i, w], steps[i, w] = e, episode_seeds[i, e], 0

    for i in range(k):
        for w in range(min(width, n)):
            start(i, w, w)
    if obs is None:  # no episode at all
        return returns
    while (episode >= 0).any():
        assert obs is not None
        action = protagonist.act_batch(obs, deterministic, seeds, steps)
        adv = adversary.act_batch(obs, deterministic, seeds, steps) if adversary is not None else None
        for i, w in zip(*np.nonzero(episode >= 0), strict=True):
            o, r, terminated, truncated = envs[i][w].step(action[i, w],
                                                          None if adv is None else adv[i, w])
            obs[i, w] = o
            returns[i, episode[i, w]] += r
            steps[i, w] += 1
            if terminated or truncated:
                start(i, w, episode[i, w] + width)
    return returns
