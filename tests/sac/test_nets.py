import math

import pytest
import torch
from torch.distributions import Normal, TanhTransform, TransformedDistribution

from qarl_bench.sac.nets import BatchedLinear, BatchedMLP, TanhGaussianActor, TwinCritic
from qarl_bench.sac.seeding import torch_streams


@pytest.mark.parametrize("fan_in,fan_out", [(1, 16), (16, 1), (7, 16), (32, 32)])
def test_a_seed_computes_the_same_numbers_alone_and_in_a_batch(fan_in, fan_out):
    torch.manual_seed(0)
    big = BatchedLinear(3, fan_in, fan_out)
    big.reset(torch_streams([4, 5, 6], "init"), gain=1.0)
    alone = BatchedLinear(1, fan_in, fan_out)
    alone.reset(torch_streams([5], "init"), gain=1.0)
    assert torch.equal(big.weight[1], alone.weight[0])
    x = torch.randn(3, 64, fan_in)
    grad = torch.randn(3, 64, fan_out)
    big(x).backward(grad)
    alone(x[1:2]).backward(grad[1:2])
    assert torch.equal(big(x)[1], alone(x[1:2])[0])
    assert torch.equal(big.weight.grad[1], alone.weight.grad[0])
    assert torch.equal(big.bias.grad[1], alone.bias.grad[0])


def test_xavier_bound_and_zero_bias():
    layer = BatchedLinear(2, 100, 50)
    layer.reset(torch_streams([0, 1], "init"), gain=1.0)
    bound = math.sqrt(6 / 150)
    assert layer.weight.abs().max() <= bound
    assert layer.weight.abs().max() > 0.95 * bound
    assert torch.count_nonzero(layer.bias) == 0
    assert not torch.equal(layer.weight[0], layer.weight[1])


def test_mlp_members_are_independent_functions():
    mlp = BatchedMLP(2, [3, 8, 8, 2])
    mlp.reset(torch_streams([0, 1], "init"))
    x = torch.randn(2, 5, 3)
    y = mlp(x)
    x2 = x.clone()
    x2[1] += 1.0  # changing member 1's input leaves member 0's output alone
    assert torch.equal(mlp(x2)[0], y[0])
    assert y.shape == (2, 5, 2)


def test_tanh_gaussian_log_prob_matches_torch_distributions():
    torch.manual_seed(0)
    actor = TanhGaussianActor(2, 3, 2, (16,), "relu")
    actor.reset(torch_streams([0, 1], "init"))
    obs = torch.randn(2, 10, 3)
    noise = torch.randn(2, 10, 2)
    action, log_prob = actor.sample(obs, noise)
    mean, log_std = actor(obs)
    ref = TransformedDistribution(Normal(mean, log_std.exp()), [TanhTransform()])
    u = mean + log_std.exp() * noise
    expected = (Normal(mean, log_std.exp()).log_prob(u)
                - TanhTransform().log_abs_det_jacobian(u, torch.tanh(u))).sum(-1)
    assert torch.allclose(log_prob, expected, atol=1e-5)
    unsaturated = action.abs().amax(-1) < 0.99  # where tanh's inverse is still accurate
    assert torch.allclose(log_prob[unsaturated], ref.log_prob(action).sum(-1)[unsaturated],
                          atol=1e-3)
    assert action.abs().max() < 1


def test_log_std_is_clamped():
    actor = TanhGaussianActor(1, 2, 1, (8,), "relu")
    actor.reset(torch_streams([0], "init"))
    with torch.no_grad():
        actor.net.layers[-1].bias[0, 0, 1] = 100.0
    _, log_std = actor(torch.zeros(1, 4, 2))
    assert torch.all(log_std == 2.0)
    with torch.no_grad():
        actor.net.layers[-1].bias[0, 0, 1] = -100.0
    _, log_std = actor(torch.zeros(1, 4, 2))
    assert torch.all(log_std == -20.0)


def test_twin_critic_shapes_and_distinct_twins():
    critic = TwinCritic(3, 4, 2, (16, 16), "relu")
    critic.reset(torch_streams([0, 1, 2], "init"))
    q = critic(torch.randn(3, 7, 4), torch.rand(3, 7, 2))
    assert q.shape == (3, 2, 7)
    assert not torch.equal(q[:, 0], q[:, 1])
