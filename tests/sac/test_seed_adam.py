"""SeedAdam calls torch.optim.Adam's kernels directly: the numbers must be those of ``Adam.step`` to the
bit, for the fused and the single-tensor groups, across a checkpoint, and in a whole SAC update."""

import copy

import pytest
import torch

from qarl_bench.sac.learner import SAC, SeedAdam
from qarl_bench.sac.params import SACParams


def _reference_step(self: SeedAdam) -> None:
    for opt in self.optimizers:
        opt.step()


def _reference_zero_grad(self: SeedAdam, set_to_none: bool = True) -> None:
    for opt in self.optimizers:
        opt.zero_grad(set_to_none=set_to_none)


def _params(k: int) -> list[torch.nn.Parameter]:
    g = torch.Generator().manual_seed(1)
    # per member: 128 elements (fused), 12 (single-tensor), 1 (single-tensor), 64 x 3 (fused)
    shapes = [(k, 8, 16), (k, 1, 12), (k,), (k, 64, 3)]
    return [torch.nn.Parameter(torch.randn(s, generator=g)) for s in shapes]


def _run(opt: SeedAdam, params, steps: int, seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    for _ in range(steps):
        opt.zero_grad()
        loss = sum((p * torch.randn(p.shape, generator=g)).sum() + p.pow(2).sum() for p in params)
        loss.backward()
        opt.step()


def _same(a, b) -> None:
    for x, y in zip(a, b, strict=True):
        assert torch.equal(x, y)


@pytest.mark.parametrize("k", [1, 3])
def test_seed_adam_steps_as_torch_adam_does(k, monkeypatch):
    fast_params = _params(k)
    slow_params = [torch.nn.Parameter(p.detach().clone()) for p in fast_params]
    fast = SeedAdam(fast_params, k, lr=3e-4)
    slow = SeedAdam(slow_params, k, lr=3e-4)
    assert len(fast.optimizers) == 2  # both kinds of group are exercised
    with monkeypatch.context() as m:
        m.setattr(SeedAdam, "step", _reference_step)
        m.setattr(SeedAdam, "zero_grad", _reference_zero_grad)
        _run(slow, slow_params, 25, seed=2)
    _run(fast, fast_params, 25, seed=2)
    _same(fast_params, slow_params)
    fast_state, slow_state = fast.state_dict(), slow.state_dict()
    for f, s in zip(fast_state["optimizers"], slow_state["optimizers"], strict=True):
        assert f["param_groups"] == s["param_groups"]
        for i in s["state"]:
            assert sorted(f["state"][i]) == sorted(s["state"][i])
            for name in s["state"][i]:
                assert torch.equal(f["state"][i][name], s["state"][i][name]), name
    # a checkpoint written by either loads into the other and goes on alike
    resumed_params = [torch.nn.Parameter(p.detach().clone()) for p in slow_params]
    resumed = SeedAdam(resumed_params, k, lr=3e-4)
    resumed.load_state_dict(copy.deepcopy(slow_state))
    _run(resumed, resumed_params, 5, seed=3)
    with monkeypatch.context() as m:
        m.setattr(SeedAdam, "step", _reference_step)
        m.setattr(SeedAdam, "zero_grad", _reference_zero_grad)
        _run(slow, slow_params, 5, seed=3)
    _same(resumed_params, slow_params)


def test_a_sac_player_learns_the_same_numbers_with_torch_adam(monkeypatch):
    def player():
        torch.manual_seed(0)
        params = SACParams(hidden=(32, 32), batch_size=16, learning_starts=1, actor_starts=1)
        sac = SAC(params, obs_dim=5, act_dim=2, seeds=[0, 1], role="protagonist", gamma=0.99,
                  capacity=200)
        data = torch.Generator().manual_seed(4)
        sac.buffer.data.normal_(generator=data)
        sac.buffer.size = sac.buffer.capacity
        return sac

    fast, slow = player(), player()
    for _ in range(12):
        fast.update()
    with monkeypatch.context() as m:
        m.setattr(SeedAdam, "step", _reference_step)
        m.setattr(SeedAdam, "zero_grad", _reference_zero_grad)
        for _ in range(12):
            slow.update()
    for net in ("actor", "critic", "critic_target"):
        _same(getattr(fast, net).parameters(), getattr(slow, net).parameters())
    assert torch.equal(fast.log_temperature, slow.log_temperature)
    assert fast.pop_logs() == slow.pop_logs()
