"""``cat``: curriculum adversarial training (Sheng et al., IJCNN 2022). Only the protagonist trains, a
SAC; in training every executed action is attacked in action space (``attack.py``):
starting from the protagonist's action, projected gradient steps descend its policy density (or its
critic's value) inside an L2 (or L1) ball. The ball's radius is the curriculum: 0 for the first 20%
of the iterations, then linear up to the target radius at 80%, then constant. The replay buffer keeps
the protagonist's own action, so its critic learns what an intended action is worth under attack
(``stored_action: attacked`` keeps the executed one, as the authors' code does). One phase per
iteration; evaluation plays the protagonist unattacked (``vs_adversary: attack`` adds an adversary
point under a fresh attack at the target radius). ``attack_variant: released`` is the authors'
attack (``attack.released_attack``). Needs no force adversary.

The agent, and its radius schedule ``radius_at``, are in ``agent.py``, imported (with torch) only
when a trial trains."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, NonNegativeFloat, PositiveFloat, PositiveInt, model_validator

from qarl_bench.api import AlgorithmComponent, Capabilities, added_option
from qarl_bench.hookspecs import hookimpl
from qarl_bench.sac import SACParams


class CATParams(SACParams):
    """The protagonist's SAC settings, plus the attack and its radius schedule."""

    radius: NonNegativeFloat = Field(
        1.0, description="target radius of the attack's ball in action space (actions in [-1, 1]; "
        "the released attack's default budget; the authors' runs took it from their "
        "--new_adv_max_force flag, whose values are not in their repository)"
    )
    norm: Literal["l2", "l1"] = Field("l2", description="the ball's norm")
    objective: Literal["density", "value"] = Field(
        "density", description="what the attack descends: the protagonist's policy density at the "
        "action (the paper's), or its critic's value min Q(s, a)"
    )
    attack_lr: PositiveFloat = Field(3.0, description="step size of the attack's gradient descent")
    attack_steps: PositiveInt = Field(25, description="at most this many attack steps per action")
    attack_tolerance: PositiveFloat = Field(
        1e-3, description="an environment's attack stops once no action element moves by more"
    )
    ramp_start: float = Field(0.2, ge=0, le=1, description="share of iterations with radius 0")
    ramp_end: float = Field(
        0.8, ge=0, le=1, description="share of iterations after which the radius is the target"
    )
    stored_action: Literal["intended", "attacked"] = added_option(
        "intended", "the action the replay buffer keeps: the protagonist's own (its critic values "
        "intentions under attack), or the attacked, executed one (the authors' code, whose attack "
        "adds to the stored action in place)"
    )
    attack_variant: Literal["projected", "released"] = added_option(
        "projected", "projected: every step projected onto the ball and clipped to [-1, 1], the "
        "density that of the squashed Gaussian; released, the authors' code: unprojected steps "
        "(two, then at most attack_steps more), one projection at the end, no clip, the density "
        "that of the pre-tanh Gaussian evaluated at the squashed action"
    )
    vs_adversary: Literal["none", "attack"] = added_option(
        "none", "the final evaluation's adversary point: none (CAT has no force adversary), or its "
        "protagonist under a fresh attack at the target radius (the authors' code)"
    )

    @model_validator(mode="after")
    def _ramp_in_order(self) -> CATParams:
        if self.ramp_end < self.ramp_start:
            raise ValueError(f"ramp_end ({self.ramp_end}) comes before ramp_start ({self.ramp_start})")
        return self


@hookimpl
def register_algorithms(registry):
    registry.add_algorithm(AlgorithmComponent(
        name="cat",
        description="CAT: SAC under an action-space attack whose radius grows over training",
        params=CATParams,
        build="qarl_bench.builtins.cat.agent:CATAgent",
        capabilities=Capabilities(needs_adversary=False, seed_batching=True, phases_per_iteration=1,
                                  updates_per_env_step=CATParams().update_rate()),
        update_rate=lambda params: params.update_rate(),
    ))
