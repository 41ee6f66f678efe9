"""The ``sac`` algorithm's agent (imported with torch when a trial trains; see ``__init__.py``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from qarl_bench.api import AgentContext, Policy
from qarl_bench.sac import SACFamilyAgent

if TYPE_CHECKING:
    from qarl_bench.builtins.sac import SACAlgorithmParams


class SACAgent(SACFamilyAgent):
    def __init__(self, params: SACAlgorithmParams, ctx: AgentContext):
        super().__init__(params, ctx, with_adversary=False)

    def train_iteration(self, iteration: int) -> list[dict[str, float]]:
        result = self.phase("protagonist", adversary=False)
        self.iterations_done += 1
        return [
            {"train/return": result.mean_return(s), **logs}
            for s, logs in enumerate(self.player_logs())
        ]

    def adversary_point(self) -> tuple[Policy, Policy | None] | None:
        if self.params.vs_adversary == "none":
            return None
        return self.protagonist(), None  # no force: the zero-force adversary
