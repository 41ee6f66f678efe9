"""Preconditioned stochastic gradient Langevin dynamics (pSGLD, Li et al. 2016), the actor optimiser of
MixedNE-LD (Kamalaruban et al., 2020).

Each step, for every parameter element (t counts this parameter's steps from 1)::

    V     <- alpha * V + (1 - alpha) * g^2          RMSProp's running mean square, V_0 = 0
    G      = 1 / (eps + sqrt(V))                    the preconditioner
    lr_t   = lr * (1 - lr_decay) ** (t - 1)
    sigma_t = noise * (1 - noise_decay) ** (t - 1)
    theta <- theta - lr_t * G * g + sigma_t * sqrt(2 * lr_t * G) * xi,    xi ~ N(0, 1)

With ``noise = 0`` and ``lr_decay = 0`` this is exactly ``torch.optim.RMSprop`` (non-centred, no
momentum, no weight decay). The Langevin term is the pSGLD noise N(0, 2 lr G) scaled by the thermal
noise sigma_t, so sigma_t = 1 samples the posterior exp(-loss) and smaller values anneal toward it.

Everything is elementwise, so parameters stacked over K seeds, shape (K, ...), stay K independent
optimisations. Given ``generators`` (one per seed), row k of every parameter's noise is drawn from
``generators[k]`` alone, so a seed's trajectory does not depend on which other seeds share its
batch; the generators' states are part of ``state_dict()``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import torch


class SGLD(torch.optim.Optimizer):
    def __init__(
        self,
        params: Iterable[torch.Tensor] | Iterable[dict[str, Any]],
        lr: float = 3e-4,
        *,
        alpha: float = 0.999,
        eps: float = 1e-8,
        noise: float = 1e-3,
        lr_decay: float = 1e-5,
        noise_decay: float = 5e-5,
        generators: Sequence[torch.Generator] | None = None,
    ):
        if lr <= 0 or eps <= 0 or noise < 0:
            raise ValueError(f"SGLD needs lr > 0, eps > 0, noise >= 0 (got {lr}, {eps}, {noise})")
        for name, value in (("alpha", alpha), ("lr_decay", lr_decay), ("noise_decay", noise_decay)):
            if not 0 <= value < 1:
                raise ValueError(f"SGLD's {name} must lie in [0, 1), got {value}")
        defaults = dict(lr=lr, alpha=alpha, eps=eps, noise=noise, lr_decay=lr_decay,
                        noise_decay=noise_decay)
        super().__init__(params, defaults)
        self.generators = list(generators) if generators is not None else None
        if self.generators is not None:
            k = len(self.generators)
            for group in self.param_groups:
                for p in group["params"]:
                    if p.dim() == 0 or p.shape[0] != k:
                        raise ValueError(f"a parameter of shape {tuple(p.shape)} is not stacked over "
                                         f"the {k} seeds of the generators")

    def current(self, group: int = 0) -> tuple[float, float]:
        """(learning rate, thermal noise) the next step of a parameter group will use."""
        g = self.param_groups[group]
        steps = max((self.state[p].get("step", 0) for p in g["params"]), default=0)
        return (g["lr"] * (1 - g["lr_decay"]) ** steps, g["noise"] * (1 - g["noise_decay"]) ** steps)

    def _noise(self, params: list[torch.Tensor]) -> list[torch.Tensor]:
        """Standard normal noise shaped like ``params``; per seed from its generator when given."""
        if self.generators is None:
            return [torch.randn_like(p) for p in params]
        sizes = [p[0].numel() for p in params]
        device = params[0].device
        rows = torch.stack([torch.randn(sum(sizes), generator=g, device=device)
                            for g in self.generators])
        return [chunk.reshape(p.shape).to(p.dtype)
                for chunk, p in zip(rows.split(sizes, dim=1), params, strict=True)]

    @torch.no_grad()
    def step(self, closure=None):  # noqa: D102 - the module docstring states the update
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()
        for group in self.param_groups:
            params = [p for p in group["params"] if p.grad is not None]
            if not params:
                continue
            steps = []
            for p in params:
                state = self.state[p]
                if not state:
                    state["step"] = 0
                    state["square_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                steps.append(state["step"])
                state["step"] += 1
            scale = [math.sqrt(2.0 * group["lr"] * (1 - group["lr_decay"]) ** t)
                     * group["noise"] * (1 - group["noise_decay"]) ** t for t in steps]
            xis = self._noise(params) if any(s > 0 for s in scale) else [None] * len(params)
            alpha, eps = group["alpha"], group["eps"]
            for p, t, s, xi in zip(params, steps, scale, xis, strict=True):
                square_avg = self.state[p]["square_avg"]
                g = p.grad
                square_avg.mul_(alpha).addcmul_(g, g, value=1 - alpha)
                avg = square_avg.sqrt().add_(eps)  # 1 / G
                p.addcdiv_(g, avg, value=-group["lr"] * (1 - group["lr_decay"]) ** t)
                if xi is not None and s > 0:
                    p.addcdiv_(xi, avg.sqrt(), value=s)  # s * sqrt(G) * xi
        return loss

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        if self.generators is not None:
            state["generators"] = [g.get_state() for g in self.generators]
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        state_dict = dict(state_dict)
        generators = state_dict.pop("generators", None)
        super().load_state_dict(state_dict)
        if self.generators is not None:
            if generators is None or len(generators) != len(self.generators):
                raise ValueError("the checkpoint's SGLD noise generators do not match this optimiser")
            for g, s in zip(self.generators, generators, strict=True):
                g.set_state(s.cpu() if isinstance(s, torch.Tensor) else s)
