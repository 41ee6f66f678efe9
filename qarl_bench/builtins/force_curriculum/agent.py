"""The ``force-curriculum`` algorithm's agent and its map from latent to force budget (imported with
torch when a trial trains; see ``builtins/force_curriculum/__init__.py``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

import numpy as np
import torch

from qarl_bench.api import AgentContext, Policy, TwoPlayerEnv
from qarl_bench.builtins.curricula.self_paced import default_teacher
from qarl_bench.sac import CurriculumAgent, EpisodePlan, PhaseResult, SACPolicy

if TYPE_CHECKING:
    from qarl_bench.builtins.force_curriculum import ForceCurriculumParams


def budget_fraction(latent: np.ndarray | float, params: ForceCurriculumParams) -> np.ndarray:
    """The force budget F / Fmax for curriculum latents T (any shape)."""
    start, target = params.latent_start, params.latent_target
    return np.clip((start + target - np.asarray(latent, dtype=np.float64)) / start, 0.0, 1.0)


class _EpisodeClock(TwoPlayerEnv):
    """An environment that notes, phase by phase, the step at which each of its episodes began.

    The rollouts report finished episodes by the value they appended, the budget; several latents
    can share a budget (every T <= T_target is the whole bound), so the curriculum learns which
    latent an episode had from its start instead: its slot is start // horizon.
    """

    def __init__(self, env: TwoPlayerEnv):
        self.env, self.spec = env, env.spec
        self.t, self.starts = 0, []

    def start_phase(self) -> None:
        self.t, self.starts = 0, []

    def reset(self, seed: int) -> np.ndarray:
        self.starts.append(self.t)
        return self.env.reset(seed)

    def step(self, protagonist_action, adversary_action):
        self.t += 1
        return self.env.step(protagonist_action, adversary_action)

    def perturb(self, values: Mapping[str, float]) -> None:
        self.env.perturb(values)

    def restore(self) -> None:
        self.env.restore()

    def body_names(self) -> list[str]:
        return self.env.body_names()

    def close(self) -> None:
        self.env.close()


class _Limited:
    """An adversary held to the budget F / Fmax = limit() of each seed, as in training: its actions
    clipped to +-F, or multiplied by F (force_limit)."""

    def __init__(self, policy: Policy, limit: Callable[[], np.ndarray], scale: bool):
        self.policy, self.limit, self.scale = policy, limit, scale

    def act(self, obs: np.ndarray, deterministic: bool) -> np.ndarray:
        limit = np.asarray(self.limit(), dtype=np.float64)[:, None]
        action = self.policy.act(obs, deterministic)
        return action * limit if self.scale else np.clip(action, -limit, limit)


class ForceCurriculumAgent(CurriculumAgent):
    fallback_curriculum = staticmethod(default_teacher)

    def __init__(self, params: ForceCurriculumParams, ctx: AgentContext):
        make_env = ctx.make_env
        ctx = dataclasses.replace(ctx, make_env=lambda: _EpisodeClock(make_env()))
        super().__init__(params, ctx, with_adversary=True, obs_extra=1)
        self.latents = np.zeros((self.k, ctx.budget.episodes_per_phase))
        self.budget = np.ones_like(self.latents)
        self._budget_t = torch.ones(self.k, self.latents.shape[1], 1, device=self.device)
        self._seed_index = torch.arange(self.k, device=self.device)
        self._pairs: list[list[tuple[np.ndarray, np.ndarray]]] = []
        # What the observation carries per unit of F / Fmax: 1, or the bound (budget_observation).
        self.observed_unit = 1.0
        if params.budget_observation == "force":
            if not ctx.spec.adversary_bounds:
                raise ValueError("budget_observation 'force' needs a force adversary's bound")
            self.observed_unit = float(ctx.spec.adversary_bounds[0])
        # The budget of the curriculum's mean latent in the iteration just trained (curve_budget).
        self.curve_fraction = np.ones(self.k)

    # --- an iteration ------------------------------------------------------------------------------
    def plan(self, iteration: int) -> EpisodePlan:
        n = self.ctx.budget.episodes_per_phase
        self.latents = self.draw(n)
        self.budget = budget_fraction(self.latents, self.params)
        self._budget_t = torch.as_tensor(self.budget, dtype=torch.float32,
                                         device=self.device).unsqueeze(-1)
        scale = self.budget if self.params.force_limit == "scale" else 1.0
        values = self.budget if self.observed_unit == 1.0 else self.budget * self.observed_unit
        return EpisodePlan(values=values, adversary_scale=scale)

    def clip_force(self, obs, protagonist_action, adversary_action, slot):
        """The ActionTransform of training: the adversary's action clipped to +-F of its episode."""
        limit = self._budget_t[self._seed_index, torch.as_tensor(slot, device=self.device)]
        return protagonist_action, torch.maximum(torch.minimum(adversary_action, limit), -limit)

    def phase(self, learner: str, **kwargs) -> PhaseResult:
        for env in self.envs:
            env.start_phase()
        if self.params.force_limit == "clip":
            kwargs.setdefault("transform", self.clip_force)
            kwargs.setdefault("store_executed", self.params.stored_action == "executed")
        result = super().phase(learner, **kwargs)
        n, horizon = self.latents.shape[1], self.spec.horizon
        pairs = []
        for s, env in enumerate(self.envs):
            finished = len(result.returns[s])
            slots = np.minimum(np.asarray(env.starts[:finished], dtype=np.int64) // horizon, n - 1)
            pairs.append((self.latents[s, slots], np.asarray(result.discounted[s])))
        self._pairs.append(pairs)
        return result

    def finish(
        self, iteration: int, adversary_phase: PhaseResult, protagonist_phase: PhaseResult
    ) -> list[dict[str, float]]:
        latents = [np.concatenate([phase[s][0] for phase in self._pairs]) for s in range(self.k)]
        returns = [np.concatenate([phase[s][1] for phase in self._pairs]) for s in range(self.k)]
        # The budget of the mean latent this iteration trained with, before the teacher moves.
        self.curve_fraction[:] = budget_fraction(self.curriculum_mean(), self.params)
        out = self.teach(iteration, latents, returns)
        for s, row in enumerate(out):
            row["force/budget"] = float(self.budget[s].mean())
        self._pairs = []
        return out

    # --- evaluation: the whole bound (the curve: curve_budget) --------------------------------------
    def protagonist_extra(self) -> np.ndarray:
        return np.full(self.k, self.observed_unit)

    def _curve_at_mean(self) -> bool:
        return self.params.curve_budget == "curriculum-mean"

    def curve_protagonist(self) -> SACPolicy:
        if not self._curve_at_mean():
            return self.protagonist()
        return SACPolicy(self.protagonist_player, self.evaluation_rngs["protagonist"],
                         lambda: self.curve_fraction * self.observed_unit)

    def curve_adversary(self) -> Policy | None:
        if not self._curve_at_mean():
            return self.adversary()
        own = SACPolicy(self.adversary_player, self.evaluation_rngs["adversary"],
                        lambda: self.curve_fraction * self.observed_unit)
        return _Limited(own, lambda: self.curve_fraction, self.params.force_limit == "scale")
