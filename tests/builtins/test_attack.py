"""The action-space attack: projections onto L2 / L1 balls, and attacked actions that never leave them."""

import numpy as np
import pytest
import torch

from qarl_bench.builtins.cat.attack import (
    attack,
    density_gradient,
    gaussian_density_gradient,
    gradient_of,
    project_l1,
    project_l2,
    released_attack,
    squashed_gaussian_density,
)

NORMS = {"l2": 2, "l1": 1}


def l1_projection_by_bisection(v: np.ndarray, radius: float) -> np.ndarray:
    """Reference: soft-threshold at the theta that makes the L1 norm the radius."""
    if np.abs(v).sum() <= radius:
        return v
    lo, hi = 0.0, np.abs(v).max()
    for _ in range(80):
        theta = (lo + hi) / 2
        if np.maximum(np.abs(v) - theta, 0).sum() > radius:
            lo = theta
        else:
            hi = theta
    return np.sign(v) * np.maximum(np.abs(v) - hi, 0)


@pytest.mark.parametrize("dim", [1, 2, 6])
def test_l2_projection_is_the_nearest_point_of_the_ball(dim):
    g = torch.Generator().manual_seed(dim)
    delta = torch.randn(2000, dim, generator=g, dtype=torch.float64) * 2
    radius = torch.rand(2000, generator=g, dtype=torch.float64) * 2
    out = project_l2(delta, radius)
    norm = delta.norm(dim=-1)
    inside = norm <= radius
    assert torch.equal(out[inside], delta[inside])
    torch.testing.assert_close(out[~inside].norm(dim=-1), radius[~inside])
    cosine = (out[~inside] * delta[~inside]).sum(-1) / (radius[~inside] * norm[~inside])
    torch.testing.assert_close(cosine, torch.ones_like(cosine))


@pytest.mark.parametrize("dim", [1, 2, 6])
def test_l1_projection_matches_the_reference(dim):
    rng = np.random.default_rng(dim)
    delta = rng.normal(size=(200, dim)) * 2
    radius = rng.uniform(0, 2, size=200)
    out = project_l1(torch.from_numpy(delta), torch.from_numpy(radius)).numpy()
    expected = np.stack([l1_projection_by_bisection(d, r) for d, r in zip(delta, radius, strict=True)])
    np.testing.assert_allclose(out, expected, atol=1e-9)
    assert (np.abs(out).sum(-1) <= radius + 1e-9).all()
    np.testing.assert_allclose(project_l1(torch.tensor([[3.0, 1.0]]), 2.0).numpy(), [[2.0, 0.0]])
    np.testing.assert_allclose(project_l1(torch.tensor([[1.0, -1.0]]), 1.0).numpy(), [[0.5, -0.5]])
    assert torch.equal(project_l1(torch.tensor([[1.0, -1.0]]), 0.0), torch.zeros(1, 2))


def density_objective(mean, log_std):
    return lambda a: squashed_gaussian_density(a, mean, log_std).sum(-1)


def test_the_closed_form_density_gradient_is_the_autograd_one():
    g = torch.Generator().manual_seed(5)
    mean = torch.randn(3, 16, 2, generator=g, dtype=torch.float64)
    log_std = torch.rand(3, 16, 2, generator=g, dtype=torch.float64) * 3 - 2
    a = torch.rand(3, 16, 2, generator=g, dtype=torch.float64) * 1.98 - 0.99
    by_autograd = gradient_of(density_objective(mean, log_std))(a)
    torch.testing.assert_close(density_gradient(mean, log_std)(a), by_autograd.double(),
                               rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("norm", ["l2", "l1"])
@pytest.mark.parametrize("trial", range(4))
def test_the_attacked_action_never_leaves_its_ball_or_the_action_box(norm, trial):
    g = torch.Generator().manual_seed(100 + trial)
    k, b, dim = 3, 64, [1, 2, 3, 6][trial]
    action = torch.rand(k, b, dim, generator=g) * 2 - 1
    mean = torch.randn(k, b, dim, generator=g)
    log_std = torch.rand(k, b, dim, generator=g) * 4 - 3
    radius = torch.rand(k, b, generator=g) * 2
    radius[0, :8] = 0.0
    out = attack(action, density_gradient(mean, log_std), radius, norm=norm)
    moved = (out - action).norm(p=NORMS[norm], dim=-1)
    assert (moved <= radius + 1e-5).all()
    assert out.abs().max() <= 1.0
    assert torch.equal(out[0, :8], action[0, :8])  # radius 0: untouched
    assert (moved > 1e-3).float().mean() > 0.5  # it does attack


def test_the_attack_lowers_the_policy_density():
    g = torch.Generator().manual_seed(7)
    mean = torch.randn(2, 256, 2, generator=g) * 0.5
    log_std = torch.full((2, 256, 2), -1.5)
    action = torch.tanh(mean + log_std.exp() * torch.randn(2, 256, 2, generator=g))
    objective = density_objective(mean, log_std)
    out = attack(action, density_gradient(mean, log_std), 0.5)
    before, after = objective(action), objective(out)
    assert (after <= before + 1e-6).float().mean() > 0.95
    assert after.mean() < 0.5 * before.mean()


def test_it_stops_once_the_actions_stop_moving():
    g = torch.Generator().manual_seed(8)
    mean, log_std = torch.randn(4, 3, generator=g), torch.full((4, 3), -1.0)
    action = torch.rand(4, 3, generator=g) * 2 - 1
    gradient = density_gradient(mean, log_std)
    one_step = attack(action, gradient, 0.3, steps=1)
    assert torch.equal(attack(action, gradient, 0.3, tolerance=10.0), one_step)
    assert not torch.equal(attack(action, gradient, 0.3, lr=0.01), one_step)


def test_the_released_variant_descends_unprojected_then_projects_once_without_clipping():
    """A constant gradient: 2 + steps plain steps of lr * g (it never stops moving), then one
    projection of the whole move onto the ball, and nothing clips the result to [-1, 1]."""
    start = torch.tensor([[0.95, 0.0], [0.0, 0.0]], dtype=torch.float64)
    g = torch.tensor([-1.0, 0.0], dtype=torch.float64)
    out = released_attack(start, lambda a: g.expand_as(a), torch.tensor([0.2, 100.0]), lr=0.1,
                          steps=3)
    np.testing.assert_allclose(out.numpy(), [[1.15, 0.0], [0.5, 0.0]])  # 5 steps of 0.1 on the 2nd


def test_the_released_variant_stops_at_its_first_small_move():
    calls = []

    def gradient(a):
        calls.append(a.clone())
        return torch.zeros_like(a)

    out = released_attack(torch.full((3, 2), 0.3), gradient, 0.5, steps=25)
    assert len(calls) == 2  # the two unconditional steps, then no element moved
    np.testing.assert_allclose(out.numpy(), 0.3)


def test_the_released_density_gradient_is_the_pre_tanh_gaussians_at_the_action():
    mean, log_std = torch.tensor([[0.2, -0.4]]), torch.tensor([[-0.5, 0.1]])
    action = torch.tensor([[0.5, 0.3]], dtype=torch.float64, requires_grad=True)
    normal = torch.distributions.Normal(mean.double(), log_std.double().exp())
    (expected,) = torch.autograd.grad(normal.log_prob(action).exp().sum(), action)
    got = gaussian_density_gradient(mean, log_std)(action.detach())
    np.testing.assert_allclose(got.numpy(), expected.numpy(), rtol=1e-10)
