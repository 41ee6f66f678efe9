"""The learner of MixedNE-LD (Kamalaruban et al., NeurIPS 2020) for K seeds: the noisy-action robust
MDP, in which the executed action is (1 - delta) * protagonist(s) + delta * adversary(s).

The adversary acts in the protagonist's own action space. One twin critic Q(s, a) is trained on the
executed (mixed) action by Adam; the protagonist ascends and the adversary descends
Q(s, mix(protagonist(s), adversary(s))), both actors by preconditioned SGLD (``sgld.py``).

Actors: deterministic, a = tanh(f(s)) for a batched MLP f, with Gaussian exploration noise of a fixed
scale on the executed action in training. That is the method's own form (a DDPG-style learner): its
mixed strategies come from the Langevin noise on the actors' parameters, not from stochastic
policies; and without an entropy term a Gaussian actor's log-std would only be pushed around by the
game (the minimising adversary gains from widening it) instead of meaning anything. The critic's
target takes the next action from the target actors of both players, each its own (the released
re-implementation drew the adversary's next action from the protagonist's policy).

The learner wraps the ``SAC`` player that ``SACFamilyAgent`` builds for the protagonist and reuses its
twin critic, target critic, critic optimiser (Adam), replay buffer, random streams, counters and
checkpoint; it swaps in the deterministic actor with SGLD for the Gaussian actor with Adam, so the
core's ``act`` (and the host's ``SACPolicy`` over it) plays the protagonist alone, delta = 0. Toward
the training rollouts (``run_phase``) the learner itself is the protagonist player: its actions are
the mixed ones, so the buffer stores exactly the executed action the critic learns on.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import torch
from torch import nn

from qarl_bench.builtins.mixedne_ld.sgld import SGLD
from qarl_bench.sac.buffer import Batch
from qarl_bench.sac.learner import SAC
from qarl_bench.sac.nets import BatchedMLP
from qarl_bench.sac.seeding import torch_streams

SGLD_STREAM = 41  # a seeding tag of its own for the Langevin noise


class DeterministicActor(nn.Module):
    """K deterministic policies tanh(f(s)); ``act`` adds exploration noise when given noise."""

    def __init__(self, k: int, obs_dim: int, act_dim: int, hidden: Sequence[int], activation: str,
                 exploration: float):
        super().__init__()
        self.act_dim, self.exploration = act_dim, exploration
        self.net = BatchedMLP(k, [obs_dim, *hidden, act_dim], activation)

    def reset(self, generators: Sequence[torch.Generator]) -> None:
        self.net.reset(generators)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """obs (K, B, O) -> actions (K, B, A) in (-1, 1)."""
        return torch.tanh(self.net(obs).float())

    def act(self, obs: torch.Tensor, noise: torch.Tensor | None) -> torch.Tensor:
        """Actions for one step of K environments, (K, O) -> (K, A) (the SAC actor's interface)."""
        a = self(obs.unsqueeze(1)).squeeze(1)
        return a if noise is None else (a + self.exploration * noise).clamp(-1.0, 1.0)


class MixedNELearner:
    """The protagonist-adversary pair of K seeds, acting and learning as one player."""

    def __init__(
        self,
        core: SAC,
        seeds: list[int],
        *,
        delta: float,
        exploration: float,
        lr: float,
        noise: float,
        lr_decay: float,
        noise_decay: float,
        rms_decay: float,
        rms_eps: float,
        adversary_scale: float = 1.0,
        sequential: bool = False,
        compounded_noise: bool = False,
    ):
        self.core, self.delta, self.exploration = core, delta, exploration
        # The adversary's actions in [-1, 1] are scaled by adversary_scale (the authors' code: the
        # task's force bound), so executed actions may leave [-1, 1]: noise clips to the reachable box.
        self.adversary_scale, self.sequential = adversary_scale, sequential
        self.limit = 1.0 if adversary_scale == 1.0 else (1.0 - delta) + delta * adversary_scale
        self.compounded_noise, self.noise, self.noise_decay = compounded_noise, noise, noise_decay
        self.params, self.role, self.device = core.params, core.role, core.device
        self.obs_dim, self.act_dim, self.k = core.obs_dim, core.act_dim, core.k
        p = core.params

        def actor(role: str) -> DeterministicActor:
            net = DeterministicActor(self.k, self.obs_dim, self.act_dim, p.hidden, p.activation,
                                     exploration)
            net.reset(torch_streams(seeds, role, "init", SGLD_STREAM))
            return net.to(self.device)

        def sgld(net: DeterministicActor, role: str) -> SGLD:
            return SGLD(net.parameters(), lr=lr, alpha=rms_decay, eps=rms_eps, noise=noise,
                        lr_decay=lr_decay, noise_decay=noise_decay,
                        generators=torch_streams(seeds, role, SGLD_STREAM, device=self.device))

        # The core's checkpoint holds its actor and actor_opt: the protagonist's travel in it.
        core.actor = actor("protagonist")
        core.actor_opt = sgld(core.actor, "protagonist")
        self.adversary_actor = actor("adversary")
        self.adversary_opt = sgld(self.adversary_actor, "adversary")
        self.protagonist_target = copy.deepcopy(core.actor).requires_grad_(False)
        self.adversary_target = copy.deepcopy(self.adversary_actor).requires_grad_(False)

    # --- the player interface of run_phase -----------------------------------------------------------
    @property
    def updates(self) -> int:
        return self.core.updates

    def mix(self, protagonist: torch.Tensor, adversary: torch.Tensor) -> torch.Tensor:
        if self.adversary_scale != 1.0:
            adversary = self.adversary_scale * adversary
        return (1.0 - self.delta) * protagonist + self.delta * adversary

    def action_noise(self, steps: int) -> torch.Tensor:
        return self.core.action_noise(steps)

    def warming_up(self) -> bool:
        return self.core.warming_up()

    @torch.no_grad()
    def act(self, obs: torch.Tensor, noise: torch.Tensor | None) -> torch.Tensor:
        """The executed (mixed) actions of K environments, (K, O) -> (K, A)."""
        x = obs.unsqueeze(1)
        with self.core.autocast():
            a = self.mix(self.core.actor(x), self.adversary_actor(x)).squeeze(1)
        if noise is not None:
            a = (a + self.exploration * noise).clamp(-self.limit, self.limit)
        return a

    def observe(self, rows: torch.Tensor) -> None:
        core, p = self.core, self.params
        core.buffer.add(rows)
        core.stored += 1
        if core.buffer.size >= p.learning_starts and core.stored % p.update_every == 0:
            for _ in range(p.gradient_steps):
                self.update(actors=core.stored >= p.actor_starts)

    @torch.no_grad()
    def bootstrap(self, batch: Batch) -> torch.Tensor:
        """The critic's target, (K, B): each player's next action from its own target actor."""
        core = self.core
        with core.autocast():
            next_action = self.mix(self.protagonist_target(batch.next_obs),
                                   self.adversary_target(batch.next_obs))
            next_q = core.critic_target(batch.next_obs, next_action).min(dim=1).values
        return batch.reward + core.gamma * (1.0 - batch.done) * next_q.float()

    def update(self, actors: bool = True) -> None:
        """One critic step on the mixed action; then (if ``actors``) one SGLD step of each actor.

        Sequential (the authors' order): the protagonist's step, the adversary's step against the
        updated protagonist, then the critic's step.
        """
        core, p = self.core, self.params
        batch = core.buffer.sample(p.batch_size, core.update_rng)
        if self.compounded_noise:
            self.compound_noise()
        if self.sequential:
            if actors:
                self.sequential_actor_steps(batch)
            self.critic_step(batch)
        else:
            self.critic_step(batch)
            if actors:
                self.simultaneous_actor_steps(batch)
        self.soft_update()

    def compound_noise(self) -> None:
        """The authors' thermal noise: each step's base noise is itself decayed, by (1 - decay) to
        the half of the updates before the previous one, and the optimiser decays it per step again."""
        base = self.noise * (1.0 - self.noise_decay) ** (max(self.core.updates - 1, 0) / 2)
        for opt in (self.core.actor_opt, self.adversary_opt):
            for group in opt.param_groups:
                group["noise"] = base

    def critic_step(self, batch: Batch) -> None:
        core = self.core
        target = self.bootstrap(batch)
        with core.autocast():
            q = core.critic(batch.obs, batch.action)
        critic_loss = (q - target.unsqueeze(1)).pow(2).mean(dim=2).sum(dim=1)  # (K,)
        core.critic_opt.zero_grad(set_to_none=True)
        critic_loss.sum().backward()
        core.critic_opt.step()
        core._log("loss/critic", critic_loss.detach())
        core._log("q", q.detach().mean(dim=(1, 2)))

    def simultaneous_actor_steps(self, batch: Batch) -> None:
        """Both actors from one backward pass (the method's simultaneous gradient play)."""
        core = self.core
        core.critic.requires_grad_(False)
        with core.autocast():
            action = self.mix(core.actor(batch.obs), self.adversary_actor(batch.obs))
            value = core.critic(batch.obs, action).min(dim=1).values.float().mean(dim=1)
        core.actor_opt.zero_grad(set_to_none=True)
        self.adversary_opt.zero_grad(set_to_none=True)
        # One backward pass of -Q serves both: the protagonist descends -Q, and the adversary,
        # which descends Q, takes the same gradient negated.
        (-value).sum().backward()
        for param in self.adversary_actor.parameters():
            if param.grad is not None:
                param.grad.neg_()
        core.actor_opt.step()
        self.adversary_opt.step()
        core.critic.requires_grad_(True)
        core._log("value/mixed", value.detach())

    def sequential_actor_steps(self, batch: Batch) -> None:
        """The protagonist ascends Q; then the adversary, against the updated protagonist, descends it."""
        core = self.core
        core.critic.requires_grad_(False)
        for actor, opt, sign in ((core.actor, core.actor_opt, -1.0),
                                 (self.adversary_actor, self.adversary_opt, 1.0)):
            with core.autocast():
                action = self.mix(core.actor(batch.obs), self.adversary_actor(batch.obs))
                value = core.critic(batch.obs, action).min(dim=1).values.float().mean(dim=1)
            core.actor_opt.zero_grad(set_to_none=True)
            self.adversary_opt.zero_grad(set_to_none=True)
            (sign * value).sum().backward()
            opt.step()
            if actor is core.actor:
                core._log("value/mixed", value.detach())
        core.critic.requires_grad_(True)

    def soft_update(self) -> None:
        core, p = self.core, self.params
        with torch.no_grad():
            for target_net, net in ((core.critic_target, core.critic),
                                    (self.protagonist_target, core.actor),
                                    (self.adversary_target, self.adversary_actor)):
                torch._foreach_lerp_(list(target_net.parameters()), list(net.parameters()), p.tau)
        core.updates += 1

    def pop_logs(self) -> list[dict[str, float]]:
        logs = self.core.pop_logs()
        lr, noise = self.adversary_opt.current()
        for row in logs:
            row["sgld/lr"], row["sgld/noise"] = lr, noise
        return logs

    # --- checkpoint ----------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "core": self.core.state_dict(),
            "adversary_actor": self.adversary_actor.state_dict(),
            "protagonist_target": self.protagonist_target.state_dict(),
            "adversary_target": self.adversary_target.state_dict(),
            "adversary_opt": self.adversary_opt.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.core.load_state_dict(state["core"])
        self.adversary_actor.load_state_dict(state["adversary_actor"])
        self.protagonist_target.load_state_dict(state["protagonist_target"])
        self.adversary_target.load_state_dict(state["adversary_target"])
        self.adversary_opt.load_state_dict(state["adversary_opt"])
