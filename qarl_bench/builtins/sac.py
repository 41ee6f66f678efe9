"""``sac``: soft actor-critic against a zero-force adversary, one phase per iteration (the baseline
every robust method is compared with)."""

from __future__ import annotations

from qarl_bench.api import AgentContext, AlgorithmComponent, Capabilities
from qarl_bench.hookspecs import hookimpl
from qarl_bench.sac.agent import SACFamilyAgent
from qarl_bench.sac.learner import SACParams


class SACAlgorithmParams(SACParams):
    """Soft actor-critic settings (defaults: the QARL paper's)."""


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


@hookimpl
def register_algorithms(registry):
    registry.add_algorithm(AlgorithmComponent(
        name="sac",
        description="soft actor-critic with no adversary (one phase of episodes per iteration)",
        params=SACAlgorithmParams,
        build=SACAgent,
        capabilities=Capabilities(seed_batching=True, phases_per_iteration=1,
                                  updates_per_env_step=SACAlgorithmParams().update_rate()),
        update_rate=lambda params: params.update_rate(),
    ))
