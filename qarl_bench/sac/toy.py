"""A tiny two-player environment with a known answer, for tests of SAC-family algorithms.

A point on a line: x' = x + dt * (u + bound * f), protagonist action u, adversary force f, both in
[-1, 1]. Reward 1 - min(x^2, 1): the protagonist wants x = 0, the adversary wants it away. With
``escape`` set, the episode terminates once |x| > escape (to exercise early termination).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from qarl_bench.api import EnvSpec, TwoPlayerEnv


class PointMass(TwoPlayerEnv):
    def __init__(
        self, horizon: int = 20, bound: float = 0.5, dt: float = 0.2, escape: float | None = None,
        gamma: float = 0.99,
    ):
        self.spec = EnvSpec(
            obs_dim=1, protagonist_action_dim=1, adversary_action_dim=1, horizon=horizon,
            gamma=gamma, adversary_axes=("point:x",), adversary_bounds=(bound,),
            terminates_early=escape is not None,
        )
        self.bound, self.dt, self.escape = bound, dt, escape
        self.nominal_dt = dt
        self.x, self.t = 0.0, 0

    def reset(self, seed: int) -> np.ndarray:
        self.x = float(np.random.default_rng(seed).uniform(-1.0, 1.0))
        self.t = 0
        return np.array([self.x])

    def step(self, protagonist_action, adversary_action):
        u = float(np.clip(protagonist_action[0], -1, 1))
        f = 0.0 if adversary_action is None else float(np.clip(adversary_action[0], -1, 1))
        self.x += self.dt * (u + self.bound * f)
        self.t += 1
        reward = 1.0 - min(self.x**2, 1.0)
        terminated = self.escape is not None and abs(self.x) > self.escape
        truncated = not terminated and self.t >= self.spec.horizon
        return np.array([self.x]), reward, terminated, truncated

    def perturb(self, values: Mapping[str, float]) -> None:
        self.dt = float(values.get("dt", self.dt))

    def restore(self) -> None:
        self.dt = self.nominal_dt


def toy_context(
    seeds=(0,), iterations: int = 3, episodes: int = 2, horizon: int = 20, curriculum=None,
    **env_kw,
):
    """An AgentContext over PointMass environments (for tests of SAC-family agents)."""
    from qarl_bench.api import AgentContext, Budget

    def make():
        return PointMass(horizon=horizon, **env_kw)

    return AgentContext(spec=make().spec, make_env=make, seeds=list(seeds),
                        budget=Budget(iterations, episodes, horizon), curriculum=curriculum)


def same_state(a, b, path: str = "") -> list[str]:
    """Where two (nested) state dicts differ: tensors bit for bit, everything else by ==."""
    import torch

    if isinstance(a, dict):
        if set(a) != set(b):
            return [f"{path}: keys {sorted(set(a) ^ set(b))}"]
        return [d for key in a for d in same_state(a[key], b[key], f"{path}/{key}")]
    if isinstance(a, list | tuple):
        if len(a) != len(b):
            return [f"{path}: lengths {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in same_state(x, y, f"{path}[{i}]")]
    if isinstance(a, torch.Tensor):
        return [] if a.shape == b.shape and torch.equal(a, b) else [path]
    if isinstance(a, np.ndarray):
        return [] if np.array_equal(a, b) else [path]
    return [] if a == b else [path]
