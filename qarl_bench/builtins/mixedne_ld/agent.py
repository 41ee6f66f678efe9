"""The ``mixedne-ld`` algorithm's agent (imported with torch when a trial trains; see
``builtins/mixedne_ld/__init__.py``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from qarl_bench.api import AgentContext, Policy
from qarl_bench.builtins.mixedne_ld.learner import MixedNELearner
from qarl_bench.errors import UserError
from qarl_bench.sac import SACFamilyAgent, SACPolicy

if TYPE_CHECKING:
    from qarl_bench.builtins.mixedne_ld import MixedNEParams


class MixedNEAgent(SACFamilyAgent):
    def __init__(self, params: MixedNEParams, ctx: AgentContext):
        super().__init__(params, ctx, with_adversary=False)
        # The pair acts as the protagonist player of the rollouts; the host evaluates the core.
        self.core = self.protagonist_player
        self.protagonist_player = MixedNELearner(
            self.core, self.seeds, delta=params.delta, exploration=params.exploration,
            lr=params.sgld_lr, noise=params.sgld_noise, lr_decay=params.sgld_lr_decay,
            noise_decay=params.sgld_noise_decay, rms_decay=params.rms_decay,
            rms_eps=params.rms_eps, adversary_scale=self.adversary_scale(params, ctx),
            sequential=params.update_order == "sequential",
            compounded_noise=params.noise_schedule == "compounded",
        )

    @staticmethod
    def adversary_scale(params: MixedNEParams, ctx: AgentContext) -> float:
        if params.adversary_bound == "unit":
            return 1.0
        if not ctx.spec.adversary_bounds:
            raise UserError("mixedne-ld's adversary_bound 'task' needs an environment with a force "
                            "adversary (adversary:) to take the bound from")
        return float(ctx.spec.adversary_bounds[0])

    def train_iteration(self, iteration: int) -> list[dict[str, float]]:
        result = self.phase("protagonist", adversary=False)
        self.iterations_done += 1
        return [
            {"train/return": result.mean_return(s), **logs}
            for s, logs in enumerate(self.player_logs())
        ]

    def protagonist(self) -> SACPolicy:
        # delta = 0: the protagonist's actor alone
        return SACPolicy(self.core, self.evaluation_rngs["protagonist"], self.protagonist_extra)

    def adversary_point(self) -> tuple[Policy, Policy | None] | None:
        if self.params.vs_adversary == "none":
            return None
        # The pair's own act: (1 - delta) protagonist + delta adversary, its exploration noise when
        # stochastic, drawn from the protagonist's evaluation streams.
        mixture = SACPolicy(self.protagonist_player, self.evaluation_rngs["protagonist"],
                            self.protagonist_extra)
        return mixture, None
