"""The navigation task: dm_control's quadruped walks to a goal at (10, 0) through a patch of wind.

Task ``quadruped/reach_goal``: the suite's quadruped model (floor enlarged) with a goal sphere at
(10, 0) and, for show, the wind patch; the quadruped starts at the origin, upright, with a random
heading (the presets start it at the model's initial pose instead, facing the goal: option
``start``). Observation: the suite quadruped's (egocentric_state, torso_velocity, torso_upright, imu,
force_torque) then ``goal``, the goal's position in the torso frame. Reward per step:
``upright * 5 * exp(-0.2 * d)``, with ``upright`` the suite's upright reward in [0, 1] and ``d`` the
horizontal distance from the torso to the goal. Success: final ``d`` < 1 m (``success()``).

Wind (``NavigationEnv``, option ``wind: true``): the declared adversary becomes one wind. Its action
is one number a in [-1, 1]; every declared (body, axis) is pushed with ``(a + 1) / 2`` times its bound,
and only while the torso's x is inside ``wind_patch`` (default [4, 8]). The paper's wind pushes all 17
bodies along +y with 600 N in total (preset ``quadruped-navigation-wind``: bound 600 / 17 per body).
The robustness option ``wind`` adds a constant wind of that many newtons in total, split evenly over
the same entries under the same rule: the evaluation's wind sweep without an adversary.
"""

from __future__ import annotations

import numpy as np

from qarl_bench.api import EnvironmentDecl
from qarl_bench.envs.dm_control_env import DmControlEnv
from qarl_bench.envs.dm_tasks import (  # the task's model and dm_control Task
    GOAL,
    REWARD_SCALE,
    SUCCESS_DISTANCE,
    WIND_PATCH,
    ReachGoal,
    goal_distance,
    initial_start,
    reach_goal,
    upright_start,
)
from qarl_bench.errors import UserError

__all__ = [
    "GOAL", "REWARD_SCALE", "SUCCESS_DISTANCE", "WIND_PATCH", "WIND_TOTAL", "NavigationEnv", "ReachGoal",
    "goal_distance", "initial_start", "reach_goal", "upright_start",
]

WIND_TOTAL = 600.0  # N, the paper's wind at adversary action +1


class NavigationEnv(DmControlEnv):
    """``quadruped/reach_goal``, optionally with the wind adversary and the ``wind`` robustness option."""

    OPTIONS = {
        **DmControlEnv.OPTIONS,
        "wind": "true: the adversary is one wind pushing every declared axis at once, one-sided, only "
                "inside the wind patch (default false: an ordinary force adversary)",
        "wind_patch": f"[low, high] of the torso's x where the wind blows (default {list(WIND_PATCH)})",
    }
    options = ("wind",)

    def __init__(self, decl: EnvironmentDecl, horizon: int):
        self._wind = bool(decl.options.get("wind", False))
        self._patch = tuple(float(x) for x in decl.options.get("wind_patch", WIND_PATCH))
        if self._wind and decl.adversary is None:
            raise UserError("options.wind needs an adversary: the bodies and axes the wind pushes")
        if self._wind and decl.adversary.kind != "force":
            raise UserError("options.wind needs a force adversary (kind: force), not "
                            f"kind: {decl.adversary.kind}")
        self._wind_level = 0.0  # the "wind" robustness option, N in total
        if self._wind:
            axes = sorted({a for axes in decl.adversary.bodies.values() for a in axes})
            self._wind_label = "wind:" + "+".join(axes)
        super().__init__(decl, horizon)
        self._torso = self.physics.model.name2id("torso", "body")

    def _adversary_axes(self) -> tuple[str, ...] | None:
        return (self._wind_label,) if self._wind else None

    def _set_option(self, name: str, value: float | None) -> None:
        if name != "wind" or not self._wind:
            raise KeyError(f"{name!r} (the wind option needs options.wind: true)")
        self._wind_level = 0.0 if value is None else value

    def _apply_adversary(self, protagonist_action: np.ndarray,
                         adversary_action: np.ndarray | None) -> np.ndarray:
        if not self._wind:
            return super()._apply_adversary(protagonist_action, adversary_action)
        forces = self.forces
        lo, hi = self._patch
        if not lo <= self.data.xpos[self._torso, 0] <= hi:
            self._xfrc_flat[forces.flat_index] = 0.0
            return protagonist_action
        push = self._wind_level / forces.dim
        if adversary_action is not None:
            level = (float(np.clip(adversary_action[0], -1.0, 1.0)) + 1.0) / 2.0
            push = push + level * forces.scale
        self._xfrc_flat[forces.flat_index] = push
        return protagonist_action

    def goal_distance(self) -> float:
        return goal_distance(self.physics)

    def success(self) -> bool:
        """The episode's success criterion, read at its end: the torso within 1 m of the goal."""
        return self.goal_distance() < SUCCESS_DISTANCE
