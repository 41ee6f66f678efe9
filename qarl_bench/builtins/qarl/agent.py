"""The ``qarl`` algorithm's agent (imported with torch when a trial trains; see ``__init__.py``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from qarl_bench.api import AgentContext, CurriculumContext
from qarl_bench.builtins.curricula.params import SelfPacedGammaParams
from qarl_bench.builtins.curricula.self_paced import SelfPacedGamma
from qarl_bench.sac import (
    EpisodePlan,
    PhaseResult,
    SACPolicy,
    TwoPhaseAgent,
    load_numpy_states,
    numpy_states,
    numpy_streams,
)

if TYPE_CHECKING:
    from qarl_bench.builtins.qarl import QARLParams


class QARLAgent(TwoPhaseAgent):
    def __init__(self, params: QARLParams, ctx: AgentContext):
        super().__init__(params, ctx, with_adversary=True, obs_extra=1,
                         protagonist_learns_temperature=not params.homogeneous,
                         adversary_learns_temperature=False)
        if ctx.curriculum is not None:
            self.curricula = [ctx.curriculum() for _ in self.seeds]
        else:
            cctx = CurriculumContext(ctx.budget.iterations, ctx.budget.episodes_per_phase,
                                     ctx.spec.gamma, ctx.spec.horizon)
            self.curricula = [SelfPacedGamma(SelfPacedGammaParams(), cctx) for _ in self.seeds]
        self.curriculum_rngs = numpy_streams(self.seeds, "curriculum")

    def plan(self, iteration: int) -> EpisodePlan:
        n = self.ctx.budget.episodes_per_phase
        temperatures = np.stack(
            [c.sample(n, rng) for c, rng in zip(self.curricula, self.curriculum_rngs, strict=True)]
        )
        return EpisodePlan(
            values=temperatures,
            adversary_temperatures=temperatures,
            protagonist_temperatures=temperatures if self.params.homogeneous else None,
            adversary_scale=self.params.train_force_scale,
        )

    def finish(
        self, iteration: int, adversary_phase: PhaseResult, protagonist_phase: PhaseResult
    ) -> list[dict[str, float]]:
        out = []
        for s, curriculum in enumerate(self.curricula):
            # The curve records the state this iteration trained with, before the teacher moves.
            out.append({f"curriculum/{k}": float(v) for k, v in curriculum.log_state().items()})
            v_a, j_a = adversary_phase.pairs(s)
            v_p, j_p = protagonist_phase.pairs(s)
            curriculum.observe(np.concatenate([v_a, v_p]), np.concatenate([j_a, j_p]))
            curriculum.end_iteration(iteration)
        return out

    def protagonist_extra(self) -> np.ndarray:
        return np.zeros(self.k)

    def adversary_extra(self) -> np.ndarray:
        if self.params.final_adversary_temperature == "zero":
            return np.zeros(self.k)
        return self.curriculum_mean()

    def curriculum_mean(self) -> np.ndarray:
        return np.array([c.mean() for c in self.curricula])

    def curve_adversary(self) -> SACPolicy | None:
        if self.adversary_player is None:
            return None
        return SACPolicy(self.adversary_player, self.evaluation_rngs["adversary"],
                         self.curriculum_mean)

    def extra_state(self) -> dict[str, Any]:
        return {
            "curricula": [c.state_dict() for c in self.curricula],
            "curriculum_rngs": numpy_states(self.curriculum_rngs),
        }

    def load_extra_state(self, state: dict[str, Any]) -> None:
        for c, s in zip(self.curricula, state["curricula"], strict=True):
            c.load_state_dict(s)
        load_numpy_states(self.curriculum_rngs, state["curriculum_rngs"])
