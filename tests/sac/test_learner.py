"""SAC's losses on problems whose answer is known."""

import math

import numpy as np
import torch
from torch import nn

from qarl_bench.sac.buffer import make_rows
from qarl_bench.sac.learner import SAC, SACParams

SMALL = dict(hidden=(32, 32), batch_size=64, learning_starts=1, actor_starts=1)


def _player(learn_temperature=True, seeds=(0,), **kw):
    params = SACParams(**{**SMALL, **kw})
    return SAC(params, obs_dim=1, act_dim=1, seeds=list(seeds), role="protagonist", gamma=0.5,
               capacity=256, learn_temperature=learn_temperature)


def _fill(player, reward=1.0, temperature=0.0, n=256):
    k = player.k
    rng = np.random.default_rng(0)
    for _ in range(n):
        action = rng.uniform(-1, 1, (k, 1))
        player.buffer.add(torch.from_numpy(make_rows(
            np.zeros((k, 1)), action, np.full(k, reward), np.zeros((k, 1)), np.zeros(k),
            np.full(k, temperature))))


def test_critic_regresses_to_the_discounted_constant_reward():
    # One state, reward 1 at every step, no entropy bonus (stored temperature 0): Q = r / (1 - gamma).
    player = _player(learn_temperature=False, critic_lr=3e-3, tau=0.1)
    _fill(player, reward=1.0, temperature=0.0)
    for _ in range(400):
        player.update(actor=False)
    with torch.no_grad():
        q = player.critic(torch.zeros(1, 32, 1), torch.linspace(-1, 1, 32).view(1, 32, 1))
    assert torch.allclose(q, torch.full_like(q, 1.0 / (1 - 0.5)), atol=0.05)


def test_stored_temperature_enters_the_soft_target():
    # With a fixed temperature the soft value is r + gamma (Q - alpha log pi): a larger stored
    # temperature means a larger Q (the policy's log-density is negative here, entropy > 0).
    qs = []
    for temperature in (0.0, 1.0):
        player = _player(learn_temperature=False, critic_lr=3e-3, tau=0.1)
        _fill(player, temperature=temperature)
        for _ in range(200):
            player.update(actor=False)
        with torch.no_grad():
            qs.append(float(player.critic(torch.zeros(1, 8, 1), torch.zeros(1, 8, 1)).mean()))
    assert qs[1] > qs[0] + 0.3


class _KnownQ(nn.Module):
    """Q(s, a) = -10 (a - 0.3)^2 for both twins (a fixed critic; its one parameter is unused)."""

    def __init__(self):
        super().__init__()
        self.dummy = nn.Parameter(torch.zeros(()))

    def forward(self, obs, action):
        q = -10.0 * (action[..., 0] - 0.3).pow(2) + 0.0 * self.dummy
        return q.unsqueeze(1).expand(-1, 2, -1)


def test_actor_converges_to_the_argmax_of_a_known_q():
    player = _player(learn_temperature=False, actor_lr=1e-2)
    player.critic, player.critic_target = _KnownQ(), _KnownQ()
    player.critic_opt = torch.optim.Adam(player.critic.parameters(), lr=1e-3)
    _fill(player, temperature=1e-3)
    for _ in range(600):
        player.update(actor=True)
    action = player.act(torch.zeros(1, 1), noise=None)
    assert abs(float(action) - 0.3) < 0.03


def _entropy_shift(log_std_bias):
    player = _player(initial_temperature=0.1)
    with torch.no_grad():
        player.actor.net.layers[-1].weight[..., 1] = 0.0
        player.actor.net.layers[-1].bias[..., 1] = log_std_bias
    _fill(player)
    before = float(player.log_temperature.detach()[0])
    player.update(actor=True)
    return float(player.log_temperature.detach()[0]) - before, player.pop_logs()[0]["entropy"]


def test_temperature_rises_when_entropy_is_below_target():
    shift, entropy = _entropy_shift(-6.0)  # std e^-6: entropy far below -dim(A) = -1
    assert entropy < -1 and shift > 0


def test_temperature_falls_when_entropy_is_above_target():
    shift, entropy = _entropy_shift(0.0)
    assert entropy > -1 and shift < 0


def test_target_entropy_defaults_to_minus_action_dim():
    params = SACParams(**SMALL)
    player = SAC(params, obs_dim=3, act_dim=4, seeds=[0], role="adversary", gamma=0.99,
                 capacity=10)
    assert player.target_entropy == -4.0
    assert math.isclose(float(player.temperature()[0]), 0.005, rel_tol=1e-6)


def test_fixed_temperature_is_never_learned():
    player = _player(learn_temperature=False)
    _fill(player, temperature=0.2)
    before = player.log_temperature.detach().clone()
    for _ in range(5):
        player.update(actor=True)
    assert torch.equal(player.log_temperature.detach(), before)
    assert math.isclose(player.pop_logs()[0]["temperature"], 0.2, rel_tol=1e-6)


def test_updates_start_and_repeat_as_configured():
    params = SACParams(**{**SMALL, "learning_starts": 10, "actor_starts": 20, "update_every": 3})
    player = SAC(params, obs_dim=1, act_dim=1, seeds=[0, 1], role="protagonist", gamma=0.9,
                 capacity=100)
    actor_before = [p.detach().clone() for p in player.actor.parameters()]
    rows = torch.from_numpy(make_rows(np.zeros((2, 1)), np.zeros((2, 1)), np.ones(2),
                                      np.zeros((2, 1)), np.zeros(2), np.zeros(2)))
    for _ in range(19):
        player.observe(rows)
    # critic steps at stored = 12, 15, 18; the actor has not moved yet
    assert player.updates == 3
    assert all(torch.equal(a, b) for a, b in zip(actor_before, player.actor.parameters(),
                                                 strict=True))
    for _ in range(11):
        player.observe(rows)
    assert player.updates == 7  # and at 21, 24, 27, 30, the actor too from 20 on
    assert not all(torch.equal(a, b) for a, b in zip(actor_before, player.actor.parameters(),
                                                     strict=True))


def test_losses_are_logged_per_seed_once_per_call():
    player = _player(seeds=(0, 1))
    _fill(player)
    for _ in range(3):
        player.update()
    logs = player.pop_logs()
    assert len(logs) == 2 and set(logs[0]) == {"loss/critic", "loss/actor", "q", "entropy",
                                               "temperature"}
    assert logs[0]["loss/critic"] != logs[1]["loss/critic"]
    assert player.pop_logs() == [{}, {}]


def test_bf16_runs_and_keeps_fp32_weights():
    player = _player(precision="bf16")
    _fill(player)
    player.bf16 = True
    player.update()
    assert player.actor.net.layers[0].weight.dtype == torch.float32
    assert np.isfinite(player.pop_logs()[0]["loss/critic"])
