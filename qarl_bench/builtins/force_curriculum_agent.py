"""The ``force-curriculum`` algorithm's agent and its map from latent to force budget (imported with
torch when a trial trains; see ``builtins/force_curriculum.py``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from qarl_bench.api import AgentContext, CurriculumContext, TwoPlayerEnv
from qarl_bench.builtins.curricula.params import SelfPacedGammaParams
from qarl_bench.builtins.curricula.self_paced import SelfPacedGamma
from qarl_bench.sac import (
    EpisodePlan,
    PhaseResult,
    TwoPhaseAgent,
    load_numpy_states,
    numpy_states,
    numpy_streams,
)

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


class ForceCurriculumAgent(TwoPhaseAgent):
    def __init__(self, params: ForceCurriculumParams, ctx: AgentContext):
        make_env = ctx.make_env
        ctx = dataclasses.replace(ctx, make_env=lambda: _EpisodeClock(make_env()))
        super().__init__(params, ctx, with_adversary=True, obs_extra=1)
        if ctx.curriculum is not None:
            self.curricula = [ctx.curriculum() for _ in self.seeds]
        else:
            cctx = CurriculumContext(ctx.budget.iterations, ctx.budget.episodes_per_phase,
                                     ctx.spec.gamma, ctx.spec.horizon)
            self.curricula = [SelfPacedGamma(SelfPacedGammaParams(), cctx) for _ in self.seeds]
        self.curriculum_rngs = numpy_streams(self.seeds, "curriculum")
        self.latents = np.zeros((self.k, ctx.budget.episodes_per_phase))
        self.budget = np.ones_like(self.latents)
        self._budget_t = torch.ones(self.k, self.latents.shape[1], 1, device=self.device)
        self._seed_index = torch.arange(self.k, device=self.device)
        self._pairs: list[list[tuple[np.ndarray, np.ndarray]]] = []

    # --- an iteration ------------------------------------------------------------------------------
    def plan(self, iteration: int) -> EpisodePlan:
        n = self.ctx.budget.episodes_per_phase
        self.latents = np.stack(
            [c.sample(n, rng) for c, rng in zip(self.curricula, self.curriculum_rngs, strict=True)]
        )
        self.budget = budget_fraction(self.latents, self.params)
        self._budget_t = torch.as_tensor(self.budget, dtype=torch.float32,
                                         device=self.device).unsqueeze(-1)
        scale = self.budget if self.params.force_limit == "scale" else 1.0
        return EpisodePlan(values=self.budget, adversary_scale=scale)

    def clip_force(self, obs, protagonist_action, adversary_action, slot):
        """The ActionTransform of training: the adversary's action clipped to +-F of its episode."""
        limit = self._budget_t[self._seed_index, torch.as_tensor(slot, device=self.device)]
        return protagonist_action, torch.maximum(torch.minimum(adversary_action, limit), -limit)

    def phase(self, learner: str, **kwargs) -> PhaseResult:
        for env in self.envs:
            env.start_phase()
        if self.params.force_limit == "clip":
            kwargs.setdefault("transform", self.clip_force)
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
        out = []
        for s, curriculum in enumerate(self.curricula):
            latents = np.concatenate([phase[s][0] for phase in self._pairs])
            returns = np.concatenate([phase[s][1] for phase in self._pairs])
            # The curve records the state this iteration trained with, before the teacher moves.
            row = {f"curriculum/{k}": float(v) for k, v in curriculum.log_state().items()}
            curriculum.observe(latents, returns)
            curriculum.end_iteration(iteration)
            row["force/budget"] = float(self.budget[s].mean())
            out.append(row)
        self._pairs = []
        return out

    # --- evaluation: the whole bound ---------------------------------------------------------------
    def protagonist_extra(self) -> np.ndarray:
        return np.ones(self.k)

    # --- checkpoint (at iteration boundaries, where latents and pairs are spent) ------------------
    def extra_state(self) -> dict[str, Any]:
        return {
            "curricula": [c.state_dict() for c in self.curricula],
            "curriculum_rngs": numpy_states(self.curriculum_rngs),
        }

    def load_extra_state(self, state: dict[str, Any]) -> None:
        for c, s in zip(self.curricula, state["curricula"], strict=True):
            c.load_state_dict(s)
        load_numpy_states(self.curriculum_rngs, state["curriculum_rngs"])
