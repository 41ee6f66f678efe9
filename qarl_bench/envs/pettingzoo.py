"""A two-player environment as a PettingZoo ``ParallelEnv``, so MARL libraries can train on our tasks.

``to_pettingzoo(env)`` gives agents ``protagonist`` (acts on the actuators, reward r) and ``adversary``
(acts in the environment's adversary kind's space, reward -r: forces on the declared bodies, an
NR-/PR-MDP action, or an observation perturbation; docs/threat-models.md). Both observe what the
environment returns (with an observation adversary: the perturbed observation). Spaces: Box(-inf, inf,
(obs_dim,), float64) observations, Box(-1, 1, (action_dim,), float32) actions. An episode ends for both
players at once: ``terminated`` on the task's own end, ``truncated`` at the horizon; the next ``step``
needs a ``reset``. ``reset(seed=None)`` draws the episode seed from the wrapper's own generator (seeded
by the first ``reset(seed=...)``), so a seeded wrapper repeats itself.

Needs the optional extra: ``pip install 'qarl-bench[pettingzoo]'``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from qarl_bench.api import TwoPlayerEnv
from qarl_bench.errors import UserError

try:
    import gymnasium
    from pettingzoo import ParallelEnv
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise UserError("qarl_bench.envs.pettingzoo needs PettingZoo: pip install 'qarl-bench[pettingzoo]'"
                    f" ({exc})") from exc

PROTAGONIST, ADVERSARY = "protagonist", "adversary"


class TwoPlayerParallelEnv(ParallelEnv):
    """The protagonist and the adversary of one ``TwoPlayerEnv`` stepping together."""

    metadata: dict[str, Any] = {"name": "qarl_bench_two_player_v0", "render_modes": []}

    def __init__(self, env: TwoPlayerEnv):
        if env.spec.adversary_action_dim == 0:
            raise UserError("this environment declares no adversary: nothing for a second agent to do")
        self.env = env
        self.possible_agents = [PROTAGONIST, ADVERSARY]
        self.agents: list[str] = []
        obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (env.spec.obs_dim,), np.float64)
        self._observation_spaces = {a: obs_space for a in self.possible_agents}
        self._action_spaces = {
            PROTAGONIST: gymnasium.spaces.Box(-1.0, 1.0, (env.spec.protagonist_action_dim,), np.float32),
            ADVERSARY: gymnasium.spaces.Box(-1.0, 1.0, (env.spec.adversary_action_dim,), np.float32),
        }
        self._rng = np.random.default_rng()

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        obs = self.env.reset(int(self._rng.integers(2**31)))
        self.agents = list(self.possible_agents)
        return {a: obs for a in self.agents}, {a: {} for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]):
        if not self.agents:
            raise RuntimeError("step() after the episode ended: call reset() first")
        protagonist = np.asarray(actions[PROTAGONIST], np.float64)
        adversary = np.asarray(actions[ADVERSARY], np.float64)
        obs, reward, terminated, truncated = self.env.step(np.clip(protagonist, -1.0, 1.0),
                                                           np.clip(adversary, -1.0, 1.0))
        agents = self.agents
        rewards = {PROTAGONIST: float(reward), ADVERSARY: -float(reward)}
        terminations = {a: bool(terminated) for a in agents}
        truncations = {a: bool(truncated) and not terminated for a in agents}
        if terminated or truncated:
            self.agents = []
        return ({a: obs for a in agents}, rewards, terminations, truncations, {a: {} for a in agents})

    def close(self) -> None:
        self.env.close()


def to_pettingzoo(env: TwoPlayerEnv) -> TwoPlayerParallelEnv:
    """``env`` (e.g. ``qarl_bench.envs.load("cheetah-run")``) as a PettingZoo ``ParallelEnv``."""
    return TwoPlayerParallelEnv(env)
