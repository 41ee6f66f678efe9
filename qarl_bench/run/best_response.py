"""A fresh adversary trained against a frozen protagonist: the worst case it really faces.

Any algorithm's protagonist works (it is only called through the host's batched Policy). The fresh
adversary is a plain SAC with the paper's settings, learning from the start of its budget
(learning and actor updates begin after a fifth of it, at most the paper's 3000 / 5000
transitions), on the environment's own adversary axes, rewarded -r. Its seeds are the evaluation's
best-response seed plus the trial seed, so they are separate from every training stream.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from qarl_bench.api import Agent, EnvFactory, Policy
from qarl_bench.sac.agent import SACPolicy
from qarl_bench.sac.buffer import make_rows
from qarl_bench.sac.learner import SAC, SACParams
from qarl_bench.sac.seeding import torch_streams


def train_best_response(agent: Agent, make_env: EnvFactory, cfg, *, seeds: Sequence[int],
                        deterministic: bool = True, device: str = "cpu",
                        params: SACParams | None = None) -> Policy | None:
    """Train a fresh SAC adversary for ``cfg.steps`` env steps per seed; None without adversary."""
    envs = [make_env() for _ in seeds]
    try:
        spec = envs[0].spec
        if spec.adversary_action_dim == 0:
            return None
        start = max(1, min(3000, cfg.steps // 5))
        base = params or SACParams()
        params = base.model_copy(update={"learning_starts": min(base.learning_starts, start),
                                         "actor_starts": min(base.actor_starts, start)})
        br_seeds = [cfg.seed + int(s) for s in seeds]
        adversary = SAC(params, obs_dim=spec.obs_dim, act_dim=spec.adversary_action_dim,
                        seeds=br_seeds, role="adversary", gamma=spec.gamma,
                        capacity=min(params.buffer_size, cfg.steps), device=device)
        protagonist = agent.protagonist()
        rngs = [np.random.default_rng([s, 7]) for s in br_seeds]
        obs = np.stack([env.reset(int(rng.integers(2**31))) for env, rng in zip(envs, rngs,
                                                                                strict=True)])
        chunk = 1000
        for begin in range(0, cfg.steps, chunk):
            noise = adversary.action_noise(min(chunk, cfg.steps - begin))
            for t in range(noise.shape[1]):
                a_p = protagonist.act(obs, deterministic)
                x = torch.as_tensor(obs, dtype=torch.float32, device=adversary.device)
                a_a = adversary.act(x, noise[:, t]).cpu().numpy()
                next_obs = np.empty_like(obs)
                reward = np.empty(len(envs))
                done = np.zeros(len(envs), dtype=np.float32)
                ended = np.zeros(len(envs), dtype=bool)
                for i, env in enumerate(envs):
                    o, r, term, trunc = env.step(a_p[i], a_a[i].astype(np.float64))
                    next_obs[i], reward[i], done[i], ended[i] = o, r, float(term), term or trunc
                adversary.observe(torch.from_numpy(make_rows(
                    obs.astype(np.float32), a_a, -reward, next_obs.astype(np.float32), done,
                    np.zeros(len(envs)))).to(adversary.device))
                obs = next_obs
                for i in np.flatnonzero(ended):
                    obs[i] = envs[i].reset(int(rngs[i].integers(2**31)))
        return SACPolicy(adversary, torch_streams(br_seeds, "adversary", "evaluate",
                                                  device=adversary.device))
    finally:
        for env in envs:
            env.close()
