"""The ``cat`` algorithm's agent and its radius schedule (imported with torch when a trial trains; see
``builtins/cat/__init__.py``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch

from qarl_bench.api import AgentContext, Policy
from qarl_bench.builtins.cat.attack import (
    attack,
    density_gradient,
    gaussian_density_gradient,
    gradient_of,
    released_attack,
)
from qarl_bench.sac import SACFamilyAgent

if TYPE_CHECKING:
    from qarl_bench.builtins.cat import CATParams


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
            density = (gaussian_density_gradient if self.params.attack_variant == "released"
                       else density_gradient)
            return density(mean.squeeze(1), log_std.squeeze(1))

        def value(a: torch.Tensor) -> torch.Tensor:
            with player.autocast():
                return player.critic(x, a.unsqueeze(1)).min(dim=1).values.squeeze(1).float()

        return gradient_of(value)

    def attack(self, obs: torch.Tensor, action: torch.Tensor, radius: float) -> torch.Tensor:
        """The protagonist's actions (K, A) at observations (K, O), attacked inside the radius."""
        p = self.params
        run = released_attack if p.attack_variant == "released" else attack
        return run(action, self.gradient(obs), radius, norm=p.norm, lr=p.attack_lr,
                   steps=p.attack_steps, tolerance=p.attack_tolerance)

    def attacked(self, obs, protagonist_action, adversary_action, slot):
        """The ActionTransform of the training rollouts: the protagonist's action, attacked."""
        executed = self.attack(obs, protagonist_action, self.radius)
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

    def adversary_point(self) -> tuple[Policy, Policy | None] | None:
        if self.params.vs_adversary == "none":
            return None
        return _Attacked(self), None


class _Attacked:
    """CAT's protagonist under a fresh attack at the target radius (its evaluation streams)."""

    def __init__(self, agent: CATAgent):
        self.agent, self.policy = agent, agent.protagonist()

    def act(self, obs: np.ndarray, deterministic: bool) -> np.ndarray:
        action = self.policy.act(obs, deterministic)
        device = self.agent.device
        x = torch.as_tensor(obs, dtype=torch.float32, device=device)
        a = torch.as_tensor(action, dtype=torch.float32, device=device)
        attacked = self.agent.attack(x, a, self.agent.params.radius)
        return attacked.cpu().numpy().astype(np.float64)
