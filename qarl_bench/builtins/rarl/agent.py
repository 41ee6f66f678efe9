"""The ``rarl`` algorithm's agent (imported with torch when a trial trains; see ``__init__.py``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from qarl_bench.api import AgentContext
from qarl_bench.sac import EpisodePlan, TwoPhaseAgent

if TYPE_CHECKING:
    from qarl_bench.builtins.rarl import RARLParams


class RARLAgent(TwoPhaseAgent):
    def __init__(self, params: RARLParams, ctx: AgentContext):
        super().__init__(params, ctx, with_adversary=True)

    def plan(self, iteration: int) -> EpisodePlan:
        return EpisodePlan(adversary_scale=self.params.train_force_scale)
