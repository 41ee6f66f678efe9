"""Preconditioned SGLD: RMSProp without noise, the configured Langevin noise with it, per-seed noise."""

import io
import math

import pytest
import torch

from qarl_bench.builtins.mixedne_ld.sgld import SGLD
from qarl_bench.sac.seeding import torch_streams

ALPHA, EPS = 0.999, 1e-8


def quadratic(theta: torch.Tensor) -> torch.Tensor:
    """A convex quadratic of each row (seed) of a (K, n) parameter, summed over rows."""
    n = theta.shape[1]
    scales = torch.arange(1, n + 1, dtype=theta.dtype) / n
    return (scales * (theta - 0.5).pow(2)).sum()


def trajectory(optimiser, theta: torch.Tensor, steps: int, schedule=None) -> list[torch.Tensor]:
    out = []
    for t in range(steps):
        if schedule is not None:
            schedule(optimiser, t)
        optimiser.zero_grad()
        quadratic(theta).backward()
        optimiser.step()
        out.append(theta.detach().clone())
    return out


def test_without_noise_it_is_rmsprop():
    start = torch.randn(3, 4, generator=torch.Generator().manual_seed(0))
    mine, theirs = start.clone().requires_grad_(), start.clone().requires_grad_()
    ours = trajectory(SGLD([mine], lr=1e-2, alpha=ALPHA, eps=EPS, noise=0.0, lr_decay=0.0),
                      mine, 200)
    rms = trajectory(torch.optim.RMSprop([theirs], lr=1e-2, alpha=ALPHA, eps=EPS, centered=False,
                                         foreach=False), theirs, 200)
    for a, b in zip(ours, rms, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-7)
    assert not torch.equal(ours[-1], start)  # it moved


def test_the_learning_rate_decays_by_the_configured_factor_per_step():
    lr, decay = 1e-2, 0.01
    start = torch.randn(2, 5, generator=torch.Generator().manual_seed(1))
    mine, theirs = start.clone().requires_grad_(), start.clone().requires_grad_()
    sgld = SGLD([mine], lr=lr, alpha=ALPHA, eps=EPS, noise=0.0, lr_decay=decay)
    ours = trajectory(sgld, mine, 50)

    def decayed(opt, t):
        opt.param_groups[0]["lr"] = lr * (1 - decay) ** t

    rms = trajectory(torch.optim.RMSprop([theirs], lr=lr, alpha=ALPHA, eps=EPS, foreach=False),
                     theirs, 50, decayed)
    for a, b in zip(ours, rms, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-7)
    assert sgld.current() == pytest.approx((lr * (1 - decay) ** 50, 0.0))


def test_the_noise_has_the_configured_variance_at_every_step():
    # A constant gradient makes the preconditioner deterministic, V_t = (1 - alpha^t) g^2, so each
    # step's increment minus its gradient part is the Langevin noise alone, N(0, 2 lr_t sigma_t^2 G_t).
    lr, noise, lr_decay, noise_decay, g, alpha = 1e-2, 0.3, 0.05, 0.2, 0.5, 0.9
    n = 200_000
    theta = torch.zeros(2, n, requires_grad=True)
    sgld = SGLD([theta], lr=lr, alpha=alpha, eps=EPS, noise=noise, lr_decay=lr_decay,
                noise_decay=noise_decay, generators=torch_streams([0, 1], "update"))
    for t in range(4):
        before = theta.detach().clone()
        theta.grad = torch.full_like(theta, g)
        sgld.step()
        lr_t, sigma_t = lr * (1 - lr_decay) ** t, noise * (1 - noise_decay) ** t
        precondition = 1 / (EPS + math.sqrt((1 - alpha ** (t + 1)) * g * g))
        langevin = (theta.detach() - before) + lr_t * precondition * g
        expected_var = 2 * lr_t * sigma_t**2 * precondition
        for row in langevin:  # each seed's noise alone
            assert row.var().item() == pytest.approx(expected_var, rel=0.02)
            assert abs(row.mean().item()) < 5 * math.sqrt(expected_var / n)


def test_a_seeds_noise_does_not_depend_on_the_seeds_beside_it():
    def run(seeds, start):
        theta = start.clone().requires_grad_()
        opt = SGLD([theta], lr=1e-2, noise=0.1, generators=torch_streams(seeds, "update"))
        return trajectory(opt, theta, 20)[-1]

    start = torch.randn(3, 6, generator=torch.Generator().manual_seed(2))
    together = run([4, 5, 6], start)
    alone = run([5], start[1:2])
    assert torch.equal(together[1], alone[0])
    quiet = start[1:2].clone().requires_grad_()
    noiseless = trajectory(SGLD([quiet], lr=1e-2, noise=0.0), quiet, 20)[-1]
    assert not torch.equal(alone, noiseless)  # the noise did act


def test_a_resumed_optimiser_continues_exactly():
    start = torch.randn(2, 7, generator=torch.Generator().manual_seed(3))

    def make(theta):
        return SGLD([theta], lr=1e-2, noise=0.05, generators=torch_streams([0, 1], "update"))

    straight = start.clone().requires_grad_()
    uninterrupted = trajectory(make(straight), straight, 10)[-1]

    first = start.clone().requires_grad_()
    opt = make(first)
    trajectory(opt, first, 5)
    blob = io.BytesIO()
    torch.save({"theta": first.detach(), "opt": opt.state_dict()}, blob)
    blob.seek(0)
    saved = torch.load(blob, weights_only=False)
    second = saved["theta"].clone().requires_grad_()
    resumed = make(second)
    resumed.load_state_dict(saved["opt"])
    assert torch.equal(trajectory(resumed, second, 5)[-1], uninterrupted)


def test_parameters_must_be_stacked_over_the_generators_seeds():
    with pytest.raises(ValueError, match="not stacked"):
        SGLD([torch.zeros(3, 2, requires_grad=True)], generators=torch_streams([0, 1], "update"))
    with pytest.raises(ValueError, match="alpha"):
        SGLD([torch.zeros(2, requires_grad=True)], alpha=1.0)
