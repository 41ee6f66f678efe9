"""``rarl``: robust adversarial RL (Pinto et al., 2017) with SAC players. Each iteration an
adversary phase (only the adversary learns, reward -r) then a protagonist phase, each against the
other frozen. The agent is in ``agent.py``, imported (with torch) only when a trial trains."""

from __future__ import annotations

from pydantic import Field, PositiveFloat, PositiveInt

from qarl_bench.api import AlgorithmComponent, Capabilities, added_option
from qarl_bench.hookspecs import hookimpl
from qarl_bench.sac import SACParams


class RARLParams(SACParams):
    """Soft actor-critic settings of both players, plus the adversary's training force."""

    train_force_scale: PositiveFloat = Field(
        1.0, le=1.0, description="share of the force bound the adversary may use in training "
        "(evaluation always uses the whole bound; the original RARL trained at 0.25)"
    )
    adversary_hidden: tuple[PositiveInt, ...] | None = added_option(
        None, "hidden layer widths of the adversary's actor and critics (None: hidden, the "
        "protagonist's); the authors' RARL gives the quadruped adversary (64, 64, 64)"
    )


@hookimpl
def register_algorithms(registry):
    registry.add_algorithm(AlgorithmComponent(
        name="rarl",
        description="RARL with SAC players: alternating adversary and protagonist phases",
        params=RARLParams,
        build="qarl_bench.builtins.rarl.agent:RARLAgent",
        capabilities=Capabilities(needs_adversary=True, seed_batching=True,
                                  phases_per_iteration=2,
                                  updates_per_env_step=RARLParams().update_rate()),
        update_rate=lambda params: params.update_rate(),
    ))
