"""Networks batched over K seeds: every layer holds K independent weight matrices, (K, in, out),
and one ``torch.baddbmm`` evaluates all of them. Row k of every tensor belongs to seed k alone, so a
loss summed over k gives each seed exactly the gradient of its own loss."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn
from torch.nn import functional as F

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
_INPLACE = {
    "relu": torch.relu_,
    "tanh": torch.tanh_,
    "elu": F.elu_,
}
_GAINS = {"relu": math.sqrt(2.0), "tanh": 5.0 / 3.0, "elu": 1.0}


def softplus(z: torch.Tensor) -> torch.Tensor:
    """log(1 + e^z), written as max(z, 0) + log1p(e^-|z|).

    ``F.softplus``'s CPU kernel rounds differently in its vector and scalar paths, so a seed's
    values depended on its offset in the (K, B, A) batch, that is on K; these operations do not
    (tests/sac/test_batch_independence.py).
    """
    return z.clamp(min=0) + torch.log1p(torch.exp(-z.abs()))


class BatchedLinear(nn.Module):
    """K affine maps at once: x (K, B, in) -> (K, B, out)."""

    def __init__(self, k: int, fan_in: int, fan_out: int):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(k, fan_in, fan_out))
        self.bias = nn.Parameter(torch.zeros(k, 1, fan_out))

    def reset(self, generators: Sequence[torch.Generator], gain: float) -> None:
        """Xavier-uniform weights, zero biases; row k draws from ``generators[k]`` only."""
        fan_in, fan_out = self.weight.shape[1:]
        bound = gain * math.sqrt(6.0 / (fan_in + fan_out))
        with torch.no_grad():
            for row, g in zip(self.weight, generators, strict=True):
                row.copy_(torch.rand(row.shape, generator=g) * (2 * bound) - bound)
            self.bias.zero_()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return batched_affine(x, self.weight, self.bias)


def batched_affine(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """x (K, B, in) @ weight (K, in, out) + bias (K, 1, out), with a seed's numbers independent of K.

    A width of one (a critic's output) sends batched matmul down kernels whose rounding depends on
    the number of matrices in the batch (the gradient's outer product, too); a fan-in of one is an
    outer product itself. Both are written elementwise instead, which rounds the same for any K.
    """
    fan_in, fan_out = weight.shape[1:]
    if fan_out == 1:
        return (x * weight.transpose(1, 2)).sum(dim=-1, keepdim=True) + bias
    if fan_in == 1:
        return torch.addcmul(bias, x, weight)
    return torch.baddbmm(bias, x, weight)


class BatchedMLP(nn.Module):
    """K multilayer perceptrons of the same shape; activation between layers, none at the output."""

    def __init__(self, k: int, sizes: Sequence[int], activation: str = "relu"):
        super().__init__()
        self.layers = nn.ModuleList(
            BatchedLinear(k, a, b) for a, b in zip(sizes[:-1], sizes[1:], strict=False)
        )
        self.activation = activation
        self._act = _INPLACE[activation]

    def reset(self, generators: Sequence[torch.Generator]) -> None:
        # Layer after layer, each seed's generator only fills its own rows: a seed's weights are
        # the same whatever K is.
        for i, layer in enumerate(self.layers):
            last = i == len(self.layers) - 1
            layer.reset(generators, 1.0 if last else _GAINS[self.activation])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # Plain attribute access instead of module calls and ModuleList slices (this runs for
        # every environment step), and activations in place: the matmul's backward needs only
        # its inputs, so overwriting its output saves an allocation and a pass over memory.
        layers = self.layers._modules.values()
        last = len(layers) - 1
        for i, layer in enumerate(layers):
            x = batched_affine(x, layer.weight, layer.bias)
            if i < last:
                x = self._act(x)
        return x


class TanhGaussianActor(nn.Module):
    """A squashed Gaussian policy: mean and log-std heads (one output layer of 2 * dim(A))."""

    def __init__(self, k: int, obs_dim: int, act_dim: int, hidden: Sequence[int], activation: str):
        super().__init__()
        self.act_dim = act_dim
        self.net = BatchedMLP(k, [obs_dim, *hidden, 2 * act_dim], activation)

    def reset(self, generators: Sequence[torch.Generator]) -> None:
        self.net.reset(generators)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_std = self.net(obs).float().split(self.act_dim, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def sample(self, obs: torch.Tensor, noise: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Reparameterised actions in (-1, 1) and their log-density, (K, B, A) and (K, B).

        ``noise`` is standard normal of the actions' shape, drawn by the caller from per-seed
        generators.
        """
        mean, log_std = self(obs)
        u = mean + log_std.exp() * noise
        # log N(u; mean, std) minus the log-Jacobian of tanh, in the numerically stable form
        # log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)).
        log_prob = -0.5 * noise.pow(2) - log_std - 0.5 * math.log(2 * math.pi)
        log_prob = log_prob - 2.0 * (math.log(2.0) - u - softplus(-2.0 * u))
        return torch.tanh(u), log_prob.sum(-1)

    @torch.no_grad()
    def act(self, obs: torch.Tensor, noise: torch.Tensor | None) -> torch.Tensor:
        """Actions for one step of K environments: obs (K, obs_dim) -> (K, act_dim)."""
        # Called at every environment step: the fewest operations, in place where a fresh tensor
        # allows it (the numbers are those of ``sample``'s formula).
        mean, log_std = self.net(obs.unsqueeze(1)).float().split(self.act_dim, dim=-1)
        if noise is None:
            return torch.tanh(mean).squeeze(1)
        std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp_()
        return std.mul_(noise.unsqueeze(1)).add_(mean).tanh_().squeeze(1)


class TwinCritic(nn.Module):
    """Two Q networks per seed stacked into one batched MLP of 2K members (seed-major order)."""

    def __init__(self, k: int, obs_dim: int, act_dim: int, hidden: Sequence[int], activation: str):
        super().__init__()
        self.k = k
        self.net = BatchedMLP(2 * k, [obs_dim + act_dim, *hidden, 1], activation)

    def reset(self, generators: Sequence[torch.Generator]) -> None:
        self.net.reset([g for g in generators for _ in range(2)])

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """obs (K, B, O), action (K, B, A) -> Q values (K, 2, B)."""
        x = torch.cat([obs, action.to(obs.dtype)], dim=-1)
        k, b, d = x.shape
        x = x.unsqueeze(1).expand(k, 2, b, d).reshape(2 * k, b, d)
        return self.net(x).float().reshape(k, 2, b)
