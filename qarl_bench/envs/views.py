"""Each player's view of a two-player environment as a plain gymnasium environment.

``ProtagonistView(env, adversary_policy=None)``: the protagonist acts, the adversary is a fixed policy
(None: no force); reward r. ``AdversaryView(env, protagonist_policy)``: the adversary acts against a
fixed protagonist; reward -r. A fixed policy is a batched ``Policy`` (``act(obs (1, d), deterministic)``)
or a plain callable ``obs (d,) -> action``. Spaces: Box(-inf, inf, (obs_dim,), float64) observations,
Box(-1, 1, (action_dim,), float32) actions. ``reset(seed=None)`` draws an episode seed from the view's
own generator (gymnasium's ``np_random``), so a seeded view repeats itself. Both players at once, for
MARL libraries: ``qarl_bench.envs.pettingzoo.to_pettingzoo`` (PettingZoo's parallel API).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from qarl_bench.api import TwoPlayerEnv


def _as_callable(policy: Any, deterministic: bool):
    if policy is None:
        return None
    if hasattr(policy, "act"):
        return lambda obs: np.asarray(policy.act(obs[None], deterministic))[0]
    return policy


class _View(gymnasium.Env):
    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, env: TwoPlayerEnv, action_dim: int):
        self.env = env
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (env.spec.obs_dim,), np.float64)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (action_dim,), np.float32)
        self._obs: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._obs = self.env.reset(int(self.np_random.integers(2**31)))
        return self._obs, {}

    def _step(self, protagonist: np.ndarray, adversary: np.ndarray | None):
        obs, reward, terminated, truncated = self.env.step(protagonist, adversary)
        self._obs = obs
        return obs, reward, terminated, truncated

    def close(self) -> None:
        self.env.close()


class ProtagonistView(_View):
    def __init__(self, env: TwoPlayerEnv, adversary_policy: Any = None, deterministic: bool = True):
        super().__init__(env, env.spec.protagonist_action_dim)
        self._adversary = _as_callable(adversary_policy, deterministic)

    def step(self, action):
        adversary = None if self._adversary is None else self._adversary(self._obs)
        obs, reward, terminated, truncated = self._step(np.asarray(action, np.float64), adversary)
        return obs, reward, terminated, truncated, {}


class AdversaryView(_View):
    def __init__(self, env: TwoPlayerEnv, protagonist_policy: Any, deterministic: bool = True):
        if env.spec.adversary_action_dim == 0:
            raise ValueError("this environment declares no adversary")
        super().__init__(env, env.spec.adversary_action_dim)
        self._protagonist = _as_callable(protagonist_policy, deterministic)

    def step(self, action):
        protagonist = self._protagonist(self._obs)
        obs, reward, terminated, truncated = self._step(protagonist, np.asarray(action, np.float64))
        return obs, -reward, terminated, truncated, {}
