"""``mixedne-ld``: MixedNE-LD (Kamalaruban et al., NeurIPS 2020), robust RL by Langevin dynamics in the
noisy-action robust MDP. The executed action is (1 - delta) * protagonist(s) + delta * adversary(s),
with an adversary in the protagonist's own action space (not the environment's force adversary); one
critic on the mixed action; both actors by preconditioned SGLD. One phase per iteration, in which both
players learn; evaluation plays the protagonist alone (delta = 0). The learner and its choices (e.g.
deterministic actors) are described in ``learner.py``. The agent is in
``agent.py``, imported (with torch) only when a trial trains."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, NonNegativeFloat, PositiveFloat

from qarl_bench.api import (
    AlgorithmComponent,
    Capabilities,
    EnvironmentDecl,
    Problems,
    added_option,
)
from qarl_bench.hookspecs import hookimpl
from qarl_bench.sac import SACParams


class MixedNEParams(SACParams):
    """The SAC settings (critic, buffer, update schedule, networks), plus the game and the SGLD actors.

    The SAC fields actor_lr, temperature_lr, initial_temperature and target_entropy do not apply.
    """

    update: Literal["eager"] = added_option(
        "eager", "how the gradient step runs: eager only (MixedNE-LD's own SGLD update has no fused "
        "or compiled form)"
    )
    delta: float = Field(0.1, ge=0, le=1, description="share of the adversary in the executed action")
    exploration: NonNegativeFloat = Field(
        0.1, description="std of the Gaussian noise on the executed action in training (and of a "
        "stochastic evaluation)"
    )
    sgld_lr: PositiveFloat = Field(3e-4, description="initial SGLD learning rate of both actors")
    sgld_lr_decay: float = Field(
        1e-5, ge=0, lt=1, description="the learning rate shrinks by (1 - this) each step"
    )
    sgld_noise: NonNegativeFloat = Field(1e-3, description="initial thermal noise of SGLD")
    sgld_noise_decay: float = Field(
        5e-5, ge=0, lt=1, description="the thermal noise shrinks by (1 - this) each step"
    )
    rms_decay: float = Field(
        0.999, ge=0, lt=1, description="decay of the RMSProp preconditioner's mean square"
    )
    rms_eps: PositiveFloat = Field(1e-8, description="the RMSProp preconditioner's epsilon")
    adversary_bound: Literal["unit", "task"] = added_option(
        "unit", "the range of the adversary's action before mixing: unit, [-1, 1] like the "
        "protagonist's (so it moves the executed action by at most delta); task, the task's force "
        "bound (its first adversary dimension's), as the authors' code does (e.g. +-10 on "
        "quadruped, +-0.005 on ball_in_cup)"
    )
    update_order: Literal["simultaneous", "sequential"] = added_option(
        "simultaneous", "simultaneous: the critic's step, then both actors from one gradient "
        "(gradient play); sequential, the authors' order: the protagonist's step, the adversary's "
        "against the updated protagonist, then the critic's"
    )
    noise_schedule: Literal["per-step", "compounded"] = added_option(
        "per-step", "per-step: the thermal noise decays by (1 - sgld_noise_decay) per actor step; "
        "compounded, the authors' code: its base is also decayed by (1 - sgld_noise_decay) to the "
        "half of the updates done, so the two decays multiply"
    )
    vs_adversary: Literal["none", "mixture"] = added_option(
        "none", "the final evaluation's adversary point: none (the nominal and robustness points "
        "play the protagonist's actor alone), or the executed mixture of both actors at delta, "
        "the authors' 'vs internal adversary'"
    )


def validate(params: MixedNEParams, environment: EnvironmentDecl) -> Problems:
    """adversary_bound 'task' takes the bound of a force adversary (N), not another kind's."""
    adversary = environment.adversary
    if params.adversary_bound == "task" and adversary is not None and adversary.kind != "force":
        return [(("adversary_bound",), f"'task' takes the bound of a force adversary; environment "
                 f"{environment.id!r} declares kind {adversary.kind!r} (use 'unit')")]
    return []


@hookimpl
def register_algorithms(registry):
    registry.add_algorithm(AlgorithmComponent(
        name="mixedne-ld",
        description="MixedNE-LD: noisy-action robust MDP, protagonist and action adversary by SGLD",
        params=MixedNEParams,
        build="qarl_bench.builtins.mixedne_ld.agent:MixedNEAgent",
        capabilities=Capabilities(needs_adversary=False, seed_batching=True, phases_per_iteration=1,
                                  updates_per_env_step=MixedNEParams().update_rate()),
        update_rate=lambda params: params.update_rate(),
        validate=validate,
    ))
