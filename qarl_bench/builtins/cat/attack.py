"""Action-space attacks on a protagonist (CAT's adversary, after the MAS attack of Lee et al., 2020).

Starting from the protagonist's action a0, the attack descends an objective of the action by
projected gradient steps::

    a <- clip(a0 + project(a - lr * grad f(a) - a0, radius), -1, 1)

for at most ``steps`` steps, stopping for each environment once no element of its action moved by
more than ``tolerance``. ``project`` is the Euclidean projection onto the L2 or L1 ball of the radius;
clipping to the action box afterwards only shrinks each element's move, so the perturbation stays
inside the ball. The attack is given the objective's gradient; the objectives CAT uses:

- the sum over action dimensions of the protagonist's per-dimension policy density at a (its
  squashed Gaussian; ``density_gradient``, in closed form): the attack pushes toward actions the
  policy considers unlikely. The paper's attack; the released code differentiated the
  per-dimension densities the same way.
- the protagonist's own critic, min of the twin Q(s, a) (``gradient_of``, by autograd): the action
  it values least.

``released_attack`` is the variant of the authors' released code (``attack_variant: released``):
plain gradient steps from a0, without projecting, until no element moves by more than ``tolerance``
(two steps, then at most ``steps`` more), then one projection of the whole move onto the ball, and
no clip to [-1, 1]. Its density objective (``gaussian_density_gradient``) is the per-dimension
density of the policy's pre-tanh Gaussian N(mean, std) evaluated at the squashed action itself.

Shapes: actions (..., A) with any leading batch dimensions, e.g. (K, A) for K seeds with one
environment each, or (K, B, A); the radius is a number or broadcasts against (...,).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal

import torch

Norm = Literal["l2", "l1"]
_EDGE = 1.0 - 1e-6  # the density of a squashed Gaussian is undefined at +-1
_MAX_GRAD = 1e6


def project_l2(delta: torch.Tensor, radius: torch.Tensor | float) -> torch.Tensor:
    """The Euclidean projection of each delta (..., A) onto the L2 ball of its radius (...,)."""
    radius = torch.as_tensor(radius, dtype=delta.dtype, device=delta.device)
    norm = delta.norm(dim=-1)
    factor = torch.where(norm > radius, radius / norm.clamp_min(1e-30), torch.ones_like(norm))
    return delta * factor.unsqueeze(-1)


def project_l1(delta: torch.Tensor, radius: torch.Tensor | float) -> torch.Tensor:
    """The Euclidean projection of each delta (..., A) onto the L1 ball of its radius (...,).

    Duchi et al. (2008): soft-threshold |delta| by the theta that makes its L1 norm the radius.
    """
    radius = torch.as_tensor(radius, dtype=delta.dtype, device=delta.device)
    radius = radius.expand(delta.shape[:-1])
    magnitude = delta.abs()
    u = magnitude.sort(dim=-1, descending=True).values
    cumulative = u.cumsum(dim=-1)
    j = torch.arange(1, delta.shape[-1] + 1, device=delta.device, dtype=delta.dtype)
    # the support is a prefix of the sorted magnitudes: count it, at least one element
    support = (u - (cumulative - radius.unsqueeze(-1)) / j > 0).sum(dim=-1).clamp_min(1)
    theta = (cumulative.gather(-1, (support - 1).unsqueeze(-1)).squeeze(-1) - radius) / support
    shrunk = delta.sign() * (magnitude - theta.clamp_min(0).unsqueeze(-1)).clamp_min(0)
    inside = magnitude.sum(dim=-1) <= radius
    out = torch.where(inside.unsqueeze(-1), delta, shrunk)
    return torch.where((radius > 0).unsqueeze(-1), out, torch.zeros_like(delta))


PROJECTIONS: dict[str, Callable[[torch.Tensor, torch.Tensor | float], torch.Tensor]] = {
    "l2": project_l2,
    "l1": project_l1,
}


Gradient = Callable[[torch.Tensor], torch.Tensor]
"""Actions (..., A) -> the gradient (..., A) of the objective to descend, at those actions."""


def squashed_gaussian_density(
    action: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor
) -> torch.Tensor:
    """Per-dimension density of tanh(N(mean, exp(log_std)^2)) at action in (-1, 1), shape (..., A)."""
    a = action.clamp(-_EDGE, _EDGE)
    u = torch.atanh(a)
    log_normal = -0.5 * ((u - mean) / log_std.exp()).pow(2) - log_std - 0.5 * math.log(2 * math.pi)
    return (log_normal - torch.log1p(-a.pow(2))).exp()


def density_gradient(mean: torch.Tensor, log_std: torch.Tensor) -> Gradient:
    """The gradient of the summed per-dimension densities, in closed form (no autograd per step).

    With u = atanh(a): p(a) = N(u; mean, std) / (1 - a^2), so
    dp/da = p(a) * (2a - (u - mean) / std^2) / (1 - a^2).
    """
    mean, variance = mean.double(), (2 * log_std.double()).exp()

    def gradient(action: torch.Tensor) -> torch.Tensor:
        a = action.clamp(-_EDGE, _EDGE)
        density = squashed_gaussian_density(a, mean, 0.5 * variance.log())
        return density * (2 * a - (torch.atanh(a) - mean) / variance) / (1 - a.pow(2))

    return gradient


def gradient_of(objective: Callable[[torch.Tensor], torch.Tensor]) -> Gradient:
    """The gradient, by autograd, of an objective mapping actions (..., A) to values (...,)."""

    def gradient(action: torch.Tensor) -> torch.Tensor:
        a = action.detach().float().requires_grad_(True)
        with torch.enable_grad():
            (grad,) = torch.autograd.grad(objective(a).sum(), a)
        return grad.to(action.dtype)

    return gradient


def attack(
    action: torch.Tensor,
    gradient: Gradient,
    radius: torch.Tensor | float,
    *,
    norm: Norm = "l2",
    lr: float = 3.0,
    steps: int = 25,
    tolerance: float = 1e-3,
) -> torch.Tensor:
    """The attacked actions (..., A) for protagonist actions (..., A) in [-1, 1]."""
    project = PROJECTIONS[norm]
    # In double precision: a sharp policy's steps are far longer than the ball, and projecting
    # them in single precision would lose the ball's edge.
    start = action.detach().double()
    radius = torch.as_tensor(radius, dtype=torch.float64, device=start.device)
    current = start.clone()
    active = torch.ones(start.shape[:-1], dtype=torch.bool, device=start.device)
    for _ in range(steps):
        # A sharp policy has huge density gradients; any step this long reaches the ball's edge anyway.
        grad = torch.nan_to_num(gradient(current), nan=0.0).clamp(-_MAX_GRAD, _MAX_GRAD)
        moved = start + project(current - lr * grad - start, radius)
        moved = moved.clamp(-1.0, 1.0)
        still = (moved - current).abs().amax(dim=-1) > tolerance
        current = torch.where(active.unsqueeze(-1), moved, current)
        active = active & still
        if not bool(active.any()):
            break
    return current.to(action.dtype)


def gaussian_density_gradient(mean: torch.Tensor, log_std: torch.Tensor) -> Gradient:
    """The gradient of the summed per-dimension densities of the pre-tanh Gaussian N(mean, std) at
    the action itself (not at atanh of it), as the released attack differentiates them:
    dN(a; mean, std)/da = -N(a; mean, std) (a - mean) / std^2."""
    mean, log_std = mean.double(), log_std.double()
    variance = (2 * log_std).exp()

    def gradient(action: torch.Tensor) -> torch.Tensor:
        a = action.double()
        density = (-0.5 * (a - mean).pow(2) / variance - log_std
                   - 0.5 * math.log(2 * math.pi)).exp()
        return -density * (a - mean) / variance

    return gradient


def released_attack(
    action: torch.Tensor,
    gradient: Gradient,
    radius: torch.Tensor | float,
    *,
    norm: Norm = "l2",
    lr: float = 3.0,
    steps: int = 25,
    tolerance: float = 1e-3,
) -> torch.Tensor:
    """The attacked actions (..., A) of the released code's attack, for actions (..., A)."""
    project = PROJECTIONS[norm]
    start = action.detach().double()
    radius = torch.as_tensor(radius, dtype=torch.float64, device=start.device)

    def step(a: torch.Tensor) -> torch.Tensor:
        return a - lr * torch.nan_to_num(gradient(a), nan=0.0).clamp(-_MAX_GRAD, _MAX_GRAD)

    previous = step(start)
    current = step(previous)
    # Each environment stops at its own first small move, as the per-environment loop did.
    active = (current - previous).abs().amax(dim=-1) > tolerance
    for _ in range(steps):
        if not bool(active.any()):
            break
        moved = step(current)
        still = (moved - current).abs().amax(dim=-1) > tolerance
        current = torch.where(active.unsqueeze(-1), moved, current)
        active = active & still
    return (start + project(current - start, radius)).to(action.dtype)
