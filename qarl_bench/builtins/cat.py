"""``cat``: curriculum adversarial training (Sheng et al., IJCNN 2022). Only the protagonist trains, a
SAC; in training every executed action is attacked in action space (``qarl_bench.sac.attack``):
starting from the protagonist's action, projected gradient steps descend its policy density (or its
critic's value) inside an L2 (or L1) ball. The ball's radius is the curriculum: 0 for the first 20%
of the iterations, then linear up to the target radius at 80%, then constant. The replay buffer keeps
the protagonist's own action, so its critic learns what an intended action is worth under attack
(``stored_action: attacked`` keeps the executed one, as the authors' code does). One phase per
iteration; evaluation plays the protagonist unattacked. Needs no force adversary."""

from __future__ import annotations

from typing import Literal

import numpy as np
import torch
from pydantic import Field, NonNegativeFloat, PositiveFloat, PositiveInt, model_validator

from qarl_bench.api import AgentContext, AlgorithmComponent, Capabilities, added_option
from qarl_bench.hookspecs import hookimpl
from qarl_bench.sac.agent import SACFamilyAgent
from qarl_bench.sac.attack import attack, density_gradient, gradient_of
from qarl_bench.sac.learner import SACParams


class CATParams(SACParams):
    """The protagonist's SAC settings, plus the attack and its radius schedule."""

    radius: NonNegativeFloat = Field(
        1.0, description="target radius of the attack's ball in action space (actions in [-1, 1]; "
        "the released attack's default budget)"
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

    @model_validator(mode="after")
    def _ramp_in_order(self) -> CATParams:
        if self.ramp_end < self.ramp_start:
            raise ValueError(f"ramp_end ({self.ramp_end}) comes before ramp_start ({self.ramp_start})")
        return self


def radius_at(params: CATParams, iteration: int, iterations: int) -> float:
    """The attack's radius in a (0-based) iteration of ``iterations``."""
    progress = iteration / max(iterations, 1)
    span = params.ramp_end - params.ramp_start
    if span <= 0:
        return params.radius if progress >= params.ramp_end else 0.0
    return params.radius * float(np.clip((progress - params.ramp_start) / span, 0.0, 1.0))


class CATAgent(SACFamilyAgent):
    def __init__(self, params: CATParams, ctx: AgentContext):
        super().__init__(params, ctx, with_adversary=False)
        self.radius = 0.0
        self._moved = torch.zeros(self.k, device=self.device)

    def gradient(self, obs: torch.Tensor):
        """The gradient, in the actions (K, A), of what the attack descends at observations (K, O)."""
        player = self.protagonist_player
        x = obs.unsqueeze(1)
        if self.params.objective == "density":
            with torch.no_grad(), player.autocast():
                mean, log_std = player.actor(x)
            return density_gradient(mean.squeeze(1), log_std.squeeze(1))

        def value(a: torch.Tensor) -> torch.Tensor:
            with player.autocast():
                return player.critic(x, a.unsqueeze(1)).min(dim=1).values.squeeze(1).float()

        return gradient_of(value)

    def attacked(self, obs, protagonist_action, adversary_action, slot):
        """The ActionTransform of the training rollouts: the protagonist's action, attacked."""
        p = self.params
        executed = attack(protagonist_action, self.gradient(obs), self.radius, norm=p.norm,
                          lr=p.attack_lr, steps=p.attack_steps, tolerance=p.attack_tolerance)
        self._moved += (executed - protagonist_action).norm(dim=-1)
        return executed, adversary_action

    def train_iteration(self, iteration: int) -> list[dict[str, float]]:
        self.radius = radius_at(self.params, iteration, self.ctx.budget.iterations)
        self._moved.zero_()
        transform = self.attacked if self.radius > 0 else None
        result = self.phase("protagonist", adversary=False, transform=transform,
                            store_executed=self.params.stored_action == "attacked")
        self.iterations_done += 1
        moved = (self._moved / result.env_steps).cpu().tolist()
        return [
            {"train/return": result.mean_return(s), "attack/radius": self.radius,
             "attack/perturbation": moved[s], **logs}
            for s, logs in enumerate(self.player_logs())
        ]


@hookimpl
def register_algorithms(registry):
    registry.add_algorithm(AlgorithmComponent(
        name="cat",
        description="CAT: SAC under an action-space attack whose radius grows over training",
        params=CATParams,
        build=CATAgent,
        capabilities=Capabilities(needs_adversary=False, seed_batching=True, phases_per_iteration=1,
                                  updates_per_env_step=CATParams().update_rate()),
        update_rate=lambda params: params.update_rate(),
    ))
