"""The SAC update without an autograd graph (``update: fused``): forward passes that keep each
layer's input, backward passes written out for the batched MLPs and the squashed Gaussian head, and
the activations' backward as one ATen kernel each.

Eager SAC (``SAC.update``) records every operation for autograd and replays it backwards; about
two thirds of its ~290 ATen calls per update are not matrix products. Here the same matrix products
run (forward, input gradients and weight gradients as ``bmm``, the width-one layers elementwise, as
nets.py lays them out), the chain rule of the losses is written in closed form (tanh's log-Jacobian
has derivative 2 tanh(u)), and everything runs under ``no_grad``. The numbers agree with eager to
rounding, not to the bit (tests/sac/test_fused.py), so ``fused`` is an option that enters the trial
id; every operation acts on each member's rows alone, so a member's numbers do not depend on its
batch mates.

On CUDA the whole step (gather, losses, gradients, Adam, target update) is captured once per kind of
step as a CUDA graph over static buffers: the batch indices and noise are drawn outside the graph
from each member's own generators and copied into those buffers, and Adam runs in its capturable form
(step counts on the device). When capture fails the update stays fused and eager, and the log says
why. ``capturable=True`` runs that same graph body on any device, which is how the CPU tests check it.

``FusedUpdate(player, compiled=True)`` is that graph body compiled whole by ``torch.compile``
(inductor; on CPU with its C++ wrapper, on CUDA with its own CUDA graphs). It is not a suite option:
on CPU inductor's vectorised kernels round a member's numbers differently with K (3e-8 after 8 steps,
tests/sac/test_fused.py), which breaks batch independence; the benchmarks time it
(``speed_bare.py ... updates='["eager","compiled"]'``).
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import torch

from qarl_bench.sac.nets import LOG_STD_MAX, LOG_STD_MIN, BatchedMLP, batched_affine, softplus
from qarl_bench.sac.seeding import per_seed_randn

if TYPE_CHECKING:
    from qarl_bench.sac.learner import SAC, SeedAdam

log = logging.getLogger("qarl_bench.sac")
_HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)
_LOG2 = math.log(2.0)


def graphs_available(device: torch.device) -> bool:
    """Whether the stacked update can be captured as a CUDA graph on ``device``."""
    return device.type == "cuda" and torch.cuda.is_available()


# --- the batched MLP, forward with its inputs kept, and backward ----------------------------------
def mlp_forward(net: BatchedMLP, x: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
    """Output of ``net`` for x (M, B, in) and the input of every layer (the previous activation)."""
    layers = list(net.layers._modules.values())
    inputs = []
    for i, layer in enumerate(layers):
        inputs.append(x)
        x = batched_affine(x, layer.weight, layer.bias)
        if i < len(layers) - 1:
            x = net._act(x)
    return x, inputs


def _activation_backward(activation: str, grad: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
    """The gradient through the activation, from its output (as autograd does for the in-place ones)."""
    if activation == "relu":
        return torch.ops.aten.threshold_backward(grad, out, 0.0)
    if activation == "tanh":
        return torch.ops.aten.tanh_backward(grad, out)
    return torch.ops.aten.elu_backward(grad, 1.0, 1.0, 1.0, True, out)


def mlp_backward(
    net: BatchedMLP, inputs: list[torch.Tensor], grad: torch.Tensor, *, weights: bool,
    input_grad: bool = False,
) -> tuple[list[tuple[torch.Tensor, torch.Tensor]], torch.Tensor | None]:
    """Back-propagate ``grad`` (M, B, out) of the output: per layer (weight, bias) gradients in layer
    order (empty unless ``weights``) and the gradient of the input (None unless ``input_grad``)."""
    layers = list(net.layers._modules.values())
    grads: list[tuple[torch.Tensor, torch.Tensor]] = []
    for i in reversed(range(len(layers))):
        x, w = inputs[i], layers[i].weight
        fan_in, fan_out = w.shape[1:]
        if weights:
            if fan_out == 1:
                gw = (x * grad).sum(dim=1, keepdim=True).transpose(1, 2)
            elif fan_in == 1:
                gw = (x * grad).sum(dim=1, keepdim=True)
            else:
                gw = torch.bmm(x.transpose(1, 2), grad)
            grads.append((gw, grad.sum(dim=1, keepdim=True)))
        if i == 0 and not input_grad:
            break
        if fan_out == 1:
            gx = grad * w.transpose(1, 2)
        elif fan_in == 1:
            gx = (grad * w).sum(dim=-1, keepdim=True)
        else:
            gx = torch.bmm(grad, w.transpose(1, 2))
        grad = gx if i == 0 else _activation_backward(net.activation, gx, x)
    grads.reverse()
    return grads, (grad if input_grad else None)


def _set_grads(net: BatchedMLP, grads: list[tuple[torch.Tensor, torch.Tensor]]) -> None:
    for layer, (gw, gb) in zip(net.layers._modules.values(), grads, strict=True):
        layer.weight.grad = gw.contiguous()
        layer.bias.grad = gb


# --- Adam in its capturable form ---------------------------------------------------------------------
def capturable_adam_step(opt: SeedAdam) -> None:
    """Adam over ``opt``'s parameters with every step count and bias correction on the device (no host
    synchronisation, so a CUDA graph can hold it); the state lives in ``opt``'s ``torch.optim.Adam``
    objects, so checkpoints keep their format. Rounds differently from ``SeedAdam.step``."""
    for adam in opt.optimizers:
        for group in adam.param_groups:
            lr, eps = group["lr"], group["eps"]
            beta1, beta2 = group["betas"]
            for p in group["params"]:
                if p.grad is None:
                    continue
                state = adam.state[p]
                if len(state) == 0:
                    state["step"] = torch.zeros((), dtype=torch.float32, device=p.device)
                    state["exp_avg"] = torch.zeros_like(p)
                    state["exp_avg_sq"] = torch.zeros_like(p)
                elif state["step"].device != p.device:
                    state["step"] = state["step"].to(p.device)
                step = state["step"]
                step.add_(1)
                state["exp_avg"].lerp_(p.grad, 1 - beta1)
                state["exp_avg_sq"].mul_(beta2).addcmul_(p.grad, p.grad, value=1 - beta2)
                step_size = lr / (1 - torch.pow(beta1, step))
                correction2 = (1 - torch.pow(beta2, step)).sqrt()
                denom = (state["exp_avg_sq"].sqrt() / correction2).add_(eps)
                p.addcdiv_(state["exp_avg"] * step_size, denom, value=-1.0)


# --- the update ----------------------------------------------------------------------------------------
def _critic_input(obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """The twin critics' input, (K, B, O + A) -> (2K, B, O + A), seed-major as ``TwinCritic`` does."""
    x = torch.cat([obs, action], dim=-1)
    k, b, d = x.shape
    return x.unsqueeze(1).expand(k, 2, b, d).reshape(2 * k, b, d)


class FusedUpdate:
    """``SAC.update`` for ``update: fused``: the same losses and optimiser, gradients written out."""

    def __init__(self, player: SAC, *, capturable: bool | None = None, compiled: bool = False):
        if player.bf16:
            raise ValueError("update: fused runs fp32 only (precision: bf16 needs update: eager)")
        self.player = player
        self.graphs_wanted = graphs_available(player.device) and not compiled
        self.capturable = self.graphs_wanted or compiled if capturable is None else capturable
        if compiled:
            # One compiled region for the whole step: no autograd graph to compile (the backward is
            # written out) and no host synchronisation in it (capturable Adam); inductor's C++
            # wrapper calls the kernels without Python. On CUDA inductor replays it as CUDA graphs.
            options = ({"triton.cudagraphs": True} if player.device.type == "cuda"
                       else {"cpp_wrapper": True})
            self.step = torch.compile(self.step, dynamic=False, options=options)
        self._graphs: dict[bool, tuple[torch.cuda.CUDAGraph, dict[str, torch.Tensor]]] = {}
        self._static: tuple[torch.Tensor, torch.Tensor] | None = None
        self.fallback: str | None = None  # why the CUDA graph is not used, once capture failed

    def __call__(self, actor: bool) -> None:
        player, p = self.player, self.player.params
        # Each member's indices and noise come from its own generators, in eager's order, outside any
        # graph: a member's batch is the same whatever its batch mates draw.
        index = player.buffer.sample_index(p.batch_size, player.update_rng)
        noise = per_seed_randn(player.update_rng, (p.batch_size, 2 * player.act_dim), player.device)
        if self.graphs_wanted and self.fallback is None:
            logs = self._replay(index, noise, actor)
        else:
            logs = self.step(index, noise, actor)
        for name, value in logs.items():
            player._log(name, value)
        player.updates += 1

    # On CUDA: static buffers, one graph per kind of step (with and without the actor's step).
    def _replay(self, index: torch.Tensor, noise: torch.Tensor, actor: bool) -> dict[str, torch.Tensor]:
        if self._static is None:
            self._static = (index.clone(), noise.clone())
        static_index, static_noise = self._static
        static_index.copy_(index)
        static_noise.copy_(noise)
        if actor not in self._graphs:
            warm: list[dict[str, torch.Tensor]] = []
            try:
                graph, outputs = self._capture(actor, warm)
            except Exception as exc:  # noqa: BLE001 - any capture failure falls back, said in the log
                self.fallback = f"{type(exc).__name__}: {exc}"
                log.warning("%s: CUDA graph capture of the fused update failed (%s); the update "
                            "runs fused without a graph", self.player.role, self.fallback)
                self._graphs.clear()
                if torch.cuda.is_available():
                    torch.cuda.synchronize()
                # the warm step, when it ran, was this call's update
                return warm[0] if warm else self.step(index, noise, actor)
            self._graphs[actor] = (graph, outputs)
            return warm[0]  # this call's update is the warm step that preceded the capture
        graph, outputs = self._graphs[actor]
        graph.replay()
        return {name: value.clone() for name, value in outputs.items()}

    def _capture(self, actor: bool, warm: list[dict[str, torch.Tensor]]
                 ) -> tuple[torch.cuda.CUDAGraph, dict[str, torch.Tensor]]:
        # The first step runs uncaptured on a side stream: it creates the optimiser state, and what
        # it computes is this update's own result (capture itself does not run the kernels); its
        # logs go to ``warm``.
        static_index, static_noise = self._static
        stream = torch.cuda.Stream()
        stream.wait_stream(torch.cuda.current_stream())
        with torch.cuda.stream(stream):
            warm.append(self.step(static_index, static_noise, actor))
        torch.cuda.current_stream().wait_stream(stream)
        graph = torch.cuda.CUDAGraph()
        saved = self._snapshot()
        try:
            with torch.cuda.graph(graph):
                outputs = self.step(static_index, static_noise, actor)
        finally:
            self._restore(saved)  # the state is the warm step's, whatever capture did
        log.info("%s: fused update captured as a CUDA graph (actor step: %s)", self.player.role, actor)
        return graph, outputs

    def _snapshot(self) -> list[torch.Tensor]:
        return [t.clone() for t in self._state_tensors()]

    def _restore(self, saved: list[torch.Tensor]) -> None:
        with torch.no_grad():
            for t, s in zip(self._state_tensors(), saved, strict=True):
                t.copy_(s)

    def _state_tensors(self) -> list[torch.Tensor]:
        player = self.player
        out = [*player.actor.parameters(), *player.critic.parameters(),
               *player.critic_target.parameters(), player.log_temperature]
        for opt in (player.actor_opt, player.critic_opt, player.temperature_opt):
            for adam in opt.optimizers:
                for state in adam.state.values():
                    out.extend(v for v in state.values() if isinstance(v, torch.Tensor))
        return out

    def _adam(self, opt: SeedAdam) -> None:
        if self.capturable:
            capturable_adam_step(opt)
        else:
            opt.step()

    @torch.no_grad()
    def step(self, index: torch.Tensor, noise: torch.Tensor, actor: bool,
             logs: bool = True) -> dict[str, torch.Tensor]:
        """One gradient step from the batch at ``index`` (K, B) with ``noise`` (K, B, 2A); returns the
        logged quantities (K,) each."""
        player, p = self.player, self.player.params
        k, b_size, act_dim, obs_dim = player.k, p.batch_size, player.act_dim, player.obs_dim
        batch = player.buffer.gather(index)
        noise_next, noise_now = noise.split(act_dim, dim=-1)
        if player.learn_temperature:
            temperature = player.log_temperature.exp().unsqueeze(1).expand(k, b_size)
        else:
            temperature = batch.temperature

        next_action, next_log_prob = player.actor.sample(batch.next_obs, noise_next)
        next_q = player.critic_target(batch.next_obs, next_action).min(dim=1).values
        target = batch.reward + player.gamma * (1.0 - batch.done) * (next_q - temperature * next_log_prob)

        critic_net = player.critic.net
        q, inputs = mlp_forward(critic_net, _critic_input(batch.obs, batch.action))
        diff = q.reshape(k, 2, b_size) - target.unsqueeze(1)
        critic_loss = diff.pow(2).mean(dim=2).sum(dim=1)
        grads, _ = mlp_backward(critic_net, inputs, (diff * (2.0 / b_size)).reshape(2 * k, b_size, 1),
                                weights=True)
        _set_grads(critic_net, grads)
        self._adam(player.critic_opt)
        torch._foreach_lerp_(player._target_params, player._critic_params, p.tau)
        out = {"loss/critic": critic_loss, "q": q.reshape(k, 2, b_size).mean(dim=(1, 2))} if logs else {}

        if actor:
            actor_net = player.actor.net
            head, actor_inputs = mlp_forward(actor_net, batch.obs)
            mean, raw = head.split(act_dim, dim=-1)
            log_std = raw.clamp(LOG_STD_MIN, LOG_STD_MAX)
            std = log_std.exp()
            u = mean + std * noise_now
            action = torch.tanh(u)
            log_prob = (-0.5 * noise_now.pow(2) - log_std - _HALF_LOG_2PI
                        - 2.0 * (_LOG2 - u - softplus(-2.0 * u))).sum(-1)
            q_twin, critic_inputs = mlp_forward(critic_net, _critic_input(batch.obs, action))
            q_new, which = q_twin.reshape(k, 2, b_size).min(dim=1)
            actor_loss = (temperature * log_prob - q_new).mean(dim=1)
            # d loss / d q: -1/B on the smaller twin of each transition, 0 on the other
            grad_q = torch.zeros(k, 2, b_size, device=q.device)
            grad_q.scatter_(1, which.unsqueeze(1), -1.0 / b_size)
            _, grad_x = mlp_backward(critic_net, critic_inputs, grad_q.reshape(2 * k, b_size, 1),
                                     weights=False, input_grad=True)
            grad_action = grad_x.reshape(k, 2, b_size, -1).sum(dim=1)[..., obs_dim:]
            grad_log_prob = (temperature / b_size).unsqueeze(-1)
            # log_prob's tanh term -2 (log 2 - u - softplus(-2u)) has derivative 2 tanh(u)
            grad_u = grad_action * (1.0 - action * action) + grad_log_prob * (2.0 * action)
            grad_log_std = grad_u * std * noise_now - grad_log_prob
            grad_raw = grad_log_std * ((raw >= LOG_STD_MIN) & (raw <= LOG_STD_MAX))
            grads, _ = mlp_backward(actor_net, actor_inputs, torch.cat([grad_u, grad_raw], dim=-1),
                                    weights=True)
            _set_grads(actor_net, grads)
            self._adam(player.actor_opt)
            if player.learn_temperature:
                gap = (log_prob + player.target_entropy).mean(dim=1)
                player.log_temperature.grad = torch.neg(gap)
                self._adam(player.temperature_opt)
            if logs:
                out["loss/actor"] = actor_loss
                out["entropy"] = -log_prob.mean(dim=1)
        if logs:
            out["temperature"] = temperature.mean(dim=1)
        return out
