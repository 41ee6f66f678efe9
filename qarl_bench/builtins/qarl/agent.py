"""The ``qarl`` algorithm's agent (imported with torch when a trial trains; see ``__init__.py``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from qarl_bench.api import AgentContext
from qarl_bench.builtins.curricula.self_paced import default_teacher
from qarl_bench.sac import CurriculumAgent, EpisodePlan, PhaseResult, SACPolicy

if TYPE_CHECKING:
    from qarl_bench.builtins.qarl import QARLParams


class QARLAgent(CurriculumAgent):
    fallback_curriculum = staticmethod(default_teacher)

    def __init__(self, params: QARLParams, ctx: AgentContext):
        super().__init__(params, ctx, with_adversary=True, obs_extra=1,
                         protagonist_learns_temperature=not params.homogeneous,
                         adversary_learns_temperature=False)

    def plan(self, iteration: int) -> EpisodePlan:
        n = self.ctx.budget.episodes_per_phase
        temperatures = self.draw(n)
        return EpisodePlan(
            values=temperatures,
            adversary_temperatures=temperatures,
            protagonist_temperatures=temperatures if self.params.homogeneous else None,
            adversary_scale=self.params.train_force_scale,
        )

    def finish(
        self, iteration: int, adversary_phase: PhaseResult, protagonist_phase: PhaseResult
    ) -> list[dict[str, float]]:
        values, returns = [], []
        for s in range(self.k):
            v_a, j_a = adversary_phase.pairs(s)
            v_p, j_p = protagonist_phase.pairs(s)
            values.append(np.concatenate([v_a, v_p]))
            returns.append(np.concatenate([j_a, j_p]))
        return self.teach(iteration, values, returns)

    def protagonist_extra(self) -> np.ndarray:
        return np.zeros(self.k)

    def adversary_extra(self) -> np.ndarray:
        if self.params.final_adversary_temperature == "zero":
            return np.zeros(self.k)
        return self.curriculum_mean()

    def curve_adversary(self) -> SACPolicy | None:
        if self.adversary_player is None:
            return None
        return SACPolicy(self.adversary_player, self.evaluation_rngs["adversary"],
                         self.curriculum_mean)
