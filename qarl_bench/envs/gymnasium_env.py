"""The gymnasium backend: a MuJoCo environment of gymnasium (HalfCheetah-v5, Hopper-v5...).

The environment is made with ``gymnasium.make(id, **options)`` and stepped unwrapped: its TimeLimit
is replaced by the horizon, and the order-enforcing and checking wrappers are skipped. One step spans
``frame_skip`` physics steps, all under the same adversary force. Observation and reward are the
environment's own; ``reset(seed)`` is ``env.reset(seed=seed)``.
"""

from __future__ import annotations

from functools import cache

import gymnasium
import numpy as np

from qarl_bench.api import EnvironmentDecl
from qarl_bench.envs.base import MujocoTwoPlayerEnv
from qarl_bench.errors import UserError, did_you_mean

# Gymnasium environments whose episodes end early (unhealthy states) under their default settings.
_NEVER_TERMINATE = ("HalfCheetah", "Swimmer", "Reacher", "Pusher")


@cache
def known_ids() -> tuple[str, ...]:
    return tuple(sorted(
        env_id for env_id, spec in gymnasium.registry.items()
        if isinstance(spec.entry_point, str) and "mujoco" in spec.entry_point
    ))


def id_problem(env_id: str) -> str | None:
    if env_id in known_ids():
        return None
    return (f"unknown gymnasium MuJoCo id {env_id!r}{did_you_mean(env_id, known_ids())}; valid ids: "
            + ", ".join(known_ids()))


def make_unwrapped(env_id: str, options: dict):
    problem = id_problem(env_id)
    if problem:
        raise UserError(problem)
    try:
        env = gymnasium.make(env_id, **options)
    except TypeError as exc:
        raise UserError(f"gymnasium {env_id}: bad options {sorted(options)}: {exc}") from exc
    return env.unwrapped


class GymnasiumEnv(MujocoTwoPlayerEnv):
    def __init__(self, decl: EnvironmentDecl, horizon: int):
        self._env = make_unwrapped(decl.task, dict(decl.options))
        space = self._env.action_space
        obs_dim = int(np.prod(self._env.observation_space.shape))
        terminates = not decl.task.startswith(_NEVER_TERMINATE)
        self._setup(decl, horizon, self._env.model, self._env.data, obs_dim, space.low, space.high,
                    terminates_early=terminates)

    def _reset_sim(self, seed: int) -> np.ndarray:
        obs, _ = self._env.reset(seed=seed)
        return np.asarray(obs, dtype=np.float64)

    def _step_sim(self, action: np.ndarray) -> tuple[np.ndarray, float, bool]:
        obs, reward, terminated, _, _ = self._env.step(action)
        return obs, float(reward), bool(terminated)

    def close(self) -> None:
        self._env.close()
