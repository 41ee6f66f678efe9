"""``qarl``: quantal adversarial RL (Reddi et al., ICLR 2024). RARL whose adversary does not learn
its temperature: a curriculum draws one per episode, from near-random play toward a fully rational
adversary, and the temperature is appended to both players' observations.

Each iteration draws N = episodes_per_phase temperatures per seed; episode i of the adversary phase
and episode i of the protagonist phase both use temperature i, and all their (temperature,
discounted protagonist return) pairs go to the seed's curriculum. At evaluation the protagonist sees
temperature 0; the adversary plays at its curriculum's current mean temperature on the learning curve
and, by default, in the final evaluation (``final_adversary_temperature: zero`` gives it 0 there, as
the authors' code does).

The agent is in ``agent.py``, imported (with torch) only when a trial trains.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from qarl_bench.api import AlgorithmComponent, Capabilities, added_option
from qarl_bench.builtins.rarl import RARLParams
from qarl_bench.hookspecs import hookimpl


class QARLParams(RARLParams):
    """RARL's settings, plus which players the curriculum's temperature governs."""

    homogeneous: bool = Field(
        False, description="the protagonist also plays at the curriculum's temperature instead of "
        "learning its own (the paper's homogeneous QRE ablation)"
    )
    final_adversary_temperature: Literal["curriculum-mean", "zero"] = added_option(
        "curriculum-mean", "the temperature the adversary sees in the final evaluation (the learning "
        "curve always uses the curriculum's mean): the mean its curriculum reached, the level it was "
        "trained at; or 0, the fully rational adversary the authors' code evaluates against"
    )


@hookimpl
def register_algorithms(registry):
    registry.add_algorithm(AlgorithmComponent(
        name="qarl",
        description="QARL: RARL with a curriculum over the adversary's entropy temperature",
        params=QARLParams,
        build="qarl_bench.builtins.qarl.agent:QARLAgent",
        capabilities=Capabilities(needs_adversary=True, uses_curriculum=True,
                                  default_curriculum="self-paced-gamma", seed_batching=True,
                                  phases_per_iteration=2,
                                  updates_per_env_step=QARLParams().update_rate()),
        update_rate=lambda params: params.update_rate(),
    ))
