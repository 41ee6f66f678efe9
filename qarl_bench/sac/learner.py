"""Soft actor-critic for one player, batched over K seeds.

Each seed has its own actor, twin critics, target critics, temperature, replay buffer and random
streams; they share only the arithmetic. Losses are summed over seeds, so every seed receives the
gradient of its own loss alone, and Adam acts elementwise, so the K optimisations never mix.

The entropy temperature is either learned per seed (target entropy -dim(A)) or read from the
replay buffer: each transition then carries the temperature it was played at, and the losses use
that value (the QARL adversary, whose temperature the curriculum sets episode by episode).
"""

from __future__ import annotations

import contextlib
import copy
import math
from collections.abc import Iterable, Sequence
from typing import Any

import torch

from qarl_bench.sac.allocator import keep_freed_memory
from qarl_bench.sac.buffer import ReplayBuffer
from qarl_bench.sac.nets import TanhGaussianActor, TwinCritic
from qarl_bench.sac.params import SACParams
from qarl_bench.sac.seeding import load_torch_states, per_seed_randn, torch_states, torch_streams

FUSED_SLAB = 64


class SeedAdam:
    """Adam over parameters stacked over ``k`` members, whose per-member numbers do not depend on k.

    The fused CPU kernel is faster, but it runs vector and scalar code paths that round differently
    (measured: torch 2.13, AVX512), and which path an element takes depends on its offset in the
    flat tensor, so a seed's update of a small parameter (an output bias, the temperature) changed
    with the number of seeds stacked with it. A member's slab of ``FUSED_SLAB`` elements or a
    multiple keeps every element in the same lane of the vector loop whatever k is; those go to the
    fused kernel, the rest to the single-tensor kernel, whose elementwise operations round the same
    on either path. The split depends only on the per-member shape, never on k.

    ``step`` and ``zero_grad`` call the kernels of ``torch.optim.Adam`` directly, with its state and
    its arithmetic (the same numbers to the bit: tests/sac/test_seed_adam.py), but without its
    per-call machinery (hooks, profiler regions, argument grouping), which took a third of the
    Python time of an update at K = 1. The ``torch.optim.Adam`` objects hold the state, so
    checkpoints keep their format.
    """

    def __init__(self, params: Iterable[torch.nn.Parameter], k: int, lr: float):
        params = list(params)
        fused = [p for p in params if (p.numel() // k) % FUSED_SLAB == 0]
        plain = [p for p in params if (p.numel() // k) % FUSED_SLAB != 0]
        self.params = params
        self.optimizers = [torch.optim.Adam(fused, lr=lr, fused=True)] if fused else []
        if plain:
            self.optimizers.append(torch.optim.Adam(plain, lr=lr, foreach=False))

    def zero_grad(self, set_to_none: bool = True) -> None:
        if not set_to_none:
            for opt in self.optimizers:
                opt.zero_grad(set_to_none=False)
            return
        for p in self.params:
            p.grad = None

    def step(self) -> None:
        for opt in self.optimizers:
            for group in opt.param_groups:
                _adam_group(opt, group)

    def state_dict(self) -> dict[str, Any]:
        return {"optimizers": [opt.state_dict() for opt in self.optimizers]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for opt, s in zip(self.optimizers, state["optimizers"], strict=True):
            opt.load_state_dict(s)


def _adam_group(opt: torch.optim.Adam, group: dict[str, Any]) -> None:
    """``opt.step()`` for one parameter group of plain Adam (no weight decay, amsgrad, maximize or
    capturable): torch.optim.adam's ``_fused_adam`` or ``_single_tensor_adam``, operation for
    operation, including its lazy state initialisation."""
    if group["weight_decay"] or group["amsgrad"] or group["maximize"] or group["capturable"]:
        raise ValueError("SeedAdam runs plain Adam only")
    params, grads, exp_avgs, exp_avg_sqs, steps = [], [], [], [], []
    fused = bool(group["fused"])
    for p in group["params"]:
        if p.grad is None:
            continue
        state = opt.state[p]
        if len(state) == 0:
            state["step"] = (torch.zeros((), dtype=torch.float32, device=p.device) if fused
                             else torch.tensor(0.0, dtype=torch.float32))
            state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
            state["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
        params.append(p)
        grads.append(p.grad)
        exp_avgs.append(state["exp_avg"])
        exp_avg_sqs.append(state["exp_avg_sq"])
        steps.append(state["step"])
    if not params:
        return
    lr, eps = group["lr"], group["eps"]
    beta1, beta2 = group["betas"]
    if fused:
        torch._foreach_add_(steps, 1)
        torch._fused_adam_(params, grads, exp_avgs, exp_avg_sqs, [], steps, amsgrad=False, lr=lr,
                           beta1=beta1, beta2=beta2, weight_decay=0.0, eps=eps, maximize=False,
                           grad_scale=None, found_inf=None)
        return
    with torch.no_grad():
        for param, grad, exp_avg, exp_avg_sq, step_t in zip(params, grads, exp_avgs, exp_avg_sqs, steps,
                                                            strict=True):
            step_t += 1
            exp_avg.lerp_(grad, 1 - beta1)
            exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
            step = step_t.item()
            step_size = lr / (1 - beta1**step)
            bias_correction2_sqrt = (1 - beta2**step) ** 0.5
            denom = (exp_avg_sq.sqrt() / bias_correction2_sqrt).add_(eps)
            param.addcdiv_(exp_avg, denom, value=-step_size)


class SAC:
    """One player (protagonist or adversary) of K seeds: networks, optimisers, buffer, RNG."""

    def __init__(
        self,
        params: SACParams,
        *,
        obs_dim: int,
        act_dim: int,
        seeds: Sequence[int],
        role: str,
        gamma: float,
        capacity: int,
        device: str | torch.device = "cpu",
        precision: str = "fp32",
        learn_temperature: bool = True,
    ):
        keep_freed_memory()
        self.params, self.role, self.gamma = params, role, gamma
        self.k, self.obs_dim, self.act_dim = len(seeds), obs_dim, act_dim
        self.device = torch.device(device)
        self.bf16 = precision == "bf16"
        self.learn_temperature = learn_temperature
        self.target_entropy = (
            -float(act_dim) if params.target_entropy is None else params.target_entropy
        )
        k, hidden, act = self.k, params.hidden, params.activation

        init = torch_streams(seeds, role, "init")
        self.actor = TanhGaussianActor(k, obs_dim, act_dim, hidden, act)
        self.critic = TwinCritic(k, obs_dim, act_dim, hidden, act)
        self.actor.reset(init)
        self.critic.reset(init)
        self.actor.to(self.device)
        self.critic.to(self.device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self._critic_params = list(self.critic.parameters())
        self._target_params = list(self.critic_target.parameters())
        self.log_temperature = torch.nn.Parameter(
            torch.full((k,), math.log(params.initial_temperature), device=self.device)
        )
        self.actor_opt = SeedAdam(self.actor.parameters(), k, lr=params.actor_lr)
        self.critic_opt = SeedAdam(self.critic.parameters(), 2 * k, lr=params.critic_lr)
        self.temperature_opt = SeedAdam([self.log_temperature], k, lr=params.temperature_lr)
        self.buffer = ReplayBuffer(k, capacity, obs_dim, act_dim, self.device)
        self.update_rng = torch_streams(seeds, role, "update", device=self.device)
        self.act_rng = torch_streams(seeds, role, "act", device=self.device)
        self.stored = 0  # transitions inserted, per seed (all seeds insert together)
        self.updates = 0  # gradient steps, per seed
        self._logs: dict[str, torch.Tensor] = {}
        self._log_counts: dict[str, int] = {}
        self._fused = None
        if params.update == "fused":
            from qarl_bench.sac.fused import FusedUpdate

            self._fused = FusedUpdate(self)

    # --- acting ------------------------------------------------------------------------------------
    def autocast(self) -> contextlib.AbstractContextManager:
        if not self.bf16:
            return contextlib.nullcontext()
        return torch.autocast(self.device.type, dtype=torch.bfloat16)

    def action_noise(self, steps: int) -> torch.Tensor:
        """Standard normal noise for ``steps`` acting steps of each seed: (K, steps, A)."""
        return per_seed_randn(self.act_rng, (steps, self.act_dim), self.device)

    @torch.no_grad()
    def act(self, obs: torch.Tensor, noise: torch.Tensor | None) -> torch.Tensor:
        """obs (K, O) -> actions (K, A); ``noise`` None means the deterministic (mean) action."""
        with self.autocast():
            return self.actor.act(obs, noise)

    def warming_up(self) -> bool:
        return self.buffer.size < self.params.learning_starts

    def temperature(self) -> torch.Tensor:
        return self.log_temperature.detach().exp()

    # --- learning ----------------------------------------------------------------------------------
    def observe(self, rows: torch.Tensor) -> None:
        """Store one transition per seed and take the gradient steps that are due."""
        self.buffer.add(rows)
        self.stored += 1
        p = self.params
        if self.buffer.size >= p.learning_starts and self.stored % p.update_every == 0:
            for _ in range(p.gradient_steps):
                self.update(actor=self.stored >= p.actor_starts)

    def update(self, actor: bool = True) -> None:
        """One gradient step of the critics, then (if ``actor``) of the actor and temperature."""
        if self._fused is not None:
            return self._fused(actor)
        p = self.params
        batch = self.buffer.sample(p.batch_size, self.update_rng)
        noise = per_seed_randn(self.update_rng, (p.batch_size, 2 * self.act_dim), self.device)
        noise_next, noise_now = noise.split(self.act_dim, dim=-1)
        if self.learn_temperature:
            temperature = self.temperature().unsqueeze(1).expand(self.k, p.batch_size)
        else:
            temperature = batch.temperature

        with torch.no_grad(), self.autocast():
            next_action, next_log_prob = self.actor.sample(batch.next_obs, noise_next)
            next_q = self.critic_target(batch.next_obs, next_action).min(dim=1).values
            soft_value = next_q - temperature * next_log_prob
            target = batch.reward + self.gamma * (1.0 - batch.done) * soft_value
        with self.autocast():
            q = self.critic(batch.obs, batch.action)
        critic_loss = (q - target.unsqueeze(1)).pow(2).mean(dim=2).sum(dim=1)  # (K,)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.sum().backward()
        self.critic_opt.step()
        # The actor step leaves the critic as it is: the targets follow it now, while the new
        # weights are still in cache, rather than after the actor's pass has evicted them.
        with torch.no_grad():
            torch._foreach_lerp_(self._target_params, self._critic_params, p.tau)
        self._log("loss/critic", critic_loss.detach())
        self._log("q", q.detach().mean(dim=(1, 2)))

        if actor:
            for param in self._critic_params:
                param.requires_grad_(False)
            with self.autocast():
                action, log_prob = self.actor.sample(batch.obs, noise_now)
                q_new = self.critic(batch.obs, action).min(dim=1).values
            actor_loss = (temperature * log_prob - q_new).mean(dim=1)
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.sum().backward()
            self.actor_opt.step()
            for param in self._critic_params:
                param.requires_grad_(True)
            log_prob = log_prob.detach()
            if self.learn_temperature:
                gap = (log_prob + self.target_entropy).mean(dim=1)
                # the gradient of the loss -(log_temperature * gap).sum() is -gap: set, not
                # back-propagated (the same number, without a third backward pass per update)
                self.log_temperature.grad = torch.neg(gap)
                self.temperature_opt.step()
            self._log("loss/actor", actor_loss.detach())
            self._log("entropy", -log_prob.mean(dim=1))

        self._log("temperature", temperature.mean(dim=1))
        self.updates += 1

    # --- logging -----------------------------------------------------------------------------------
    def _log(self, name: str, value: torch.Tensor) -> None:
        if name in self._logs:
            self._logs[name] += value
            self._log_counts[name] += 1
        else:
            self._logs[name] = value.clone()
            self._log_counts[name] = 1

    def pop_logs(self) -> list[dict[str, float]]:
        """Per seed, the mean of every logged quantity since the last call (one device sync)."""
        names = sorted(self._logs)
        out: list[dict[str, float]] = [{} for _ in range(self.k)]
        if names:
            table = torch.stack([self._logs[n] / self._log_counts[n] for n in names]).cpu()
            for i, name in enumerate(names):
                for s in range(self.k):
                    out[s][name] = float(table[i, s])
        self._logs.clear()
        self._log_counts.clear()
        return out

    # --- checkpoint --------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "log_temperature": self.log_temperature.detach().clone(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "temperature_opt": self.temperature_opt.state_dict(),
            "buffer": self.buffer.state_dict(),
            "update_rng": torch_states(self.update_rng),
            "act_rng": torch_states(self.act_rng),
            "stored": self.stored,
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        with torch.no_grad():
            self.log_temperature.copy_(state["log_temperature"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.temperature_opt.load_state_dict(state["temperature_opt"])
        self.buffer.load_state_dict(state["buffer"])
        load_torch_states(self.update_rng, state["update_rng"])
        load_torch_states(self.act_rng, state["act_rng"])
        self.stored, self.updates = state["stored"], state["updates"]
