"""``sac``: soft actor-critic against a zero-force adversary, one phase per iteration (the baseline
every robust method is compared with). The agent is in ``agent.py``, imported (with torch) only
when a trial trains, so that ``validate`` and ``plan`` stay light."""

from __future__ import annotations

from typing import Literal

from qarl_bench.api import AlgorithmComponent, Capabilities, added_option
from qarl_bench.hookspecs import hookimpl
from qarl_bench.sac import SACParams


class SACAlgorithmParams(SACParams):
    """Soft actor-critic settings (defaults: the QARL paper's)."""

    vs_adversary: Literal["none", "zero-force"] = added_option(
        "none", "the final evaluation's adversary point: none (SAC has no adversary), or its "
        "protagonist against a zero-force adversary, a nominal episode on the adversary point's "
        "seeds (the authors' code), so that normalise: same-measure has a SAC reference there"
    )


@hookimpl
def register_algorithms(registry):
    registry.add_algorithm(AlgorithmComponent(
        name="sac",
        description="soft actor-critic with no adversary (one phase of episodes per iteration)",
        params=SACAlgorithmParams,
        build="qarl_bench.builtins.sac.agent:SACAgent",
        capabilities=Capabilities(seed_batching=True, phases_per_iteration=1,
                                  updates_per_env_step=SACAlgorithmParams().update_rate()),
        update_rate=lambda params: params.update_rate(),
    ))
