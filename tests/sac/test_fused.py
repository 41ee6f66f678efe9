"""``update: fused``: the same gradient step as eager to rounding, a member's numbers independent of
its batch mates (on CPU always; on CUDA, through the CUDA graph, when ``QARL_BENCH_DEVICE=cuda``), the
capturable Adam of the graph path run on CPU, and the fallback when capture fails."""

import copy
import logging
import os

import pytest
import torch

from qarl_bench.sac.fused import FusedUpdate, graphs_available
from qarl_bench.sac.learner import SAC, SACParams

DEVICE = os.environ.get("QARL_BENCH_DEVICE", "cpu")
OBS, ACT, ROWS = 5, 2, 100


def _player(update: str, seeds=(0, 1, 2), device: str = "cpu", learn_temperature: bool = True,
            **params) -> SAC:
    settings = dict(hidden=(32, 32), batch_size=16, learning_starts=1, actor_starts=1)
    p = SACParams(update=update, **{**settings, **params})
    player = SAC(p, obs_dim=OBS, act_dim=ACT, seeds=list(seeds), role="protagonist", gamma=0.99,
                 capacity=ROWS, device=device, learn_temperature=learn_temperature)
    # each seed's replay rows depend on the seed alone
    rows = [torch.randn(ROWS, player.buffer.row_dim, generator=torch.Generator().manual_seed(s))
            for s in seeds]
    player.buffer.data.copy_(torch.stack(rows))
    player.buffer.data[..., -1].abs_()  # stored temperatures are positive
    player.buffer.size = ROWS
    return player


def _state(player: SAC) -> list[torch.Tensor]:
    return [t.detach().cpu() for t in (*player.actor.parameters(), *player.critic.parameters(),
                                        *player.critic_target.parameters(), player.log_temperature)]


def _train(player: SAC, n: int = 12) -> list[dict[str, float]]:
    for i in range(n):
        player.update(actor=i >= 2)  # the critic-only steps before actor_starts, too
    return player.pop_logs()


@pytest.mark.parametrize("activation", ["relu", "tanh", "elu"])
@pytest.mark.parametrize("learn_temperature", [True, False])
def test_fused_follows_eager_to_rounding(activation, learn_temperature):
    torch.set_num_threads(1)
    eager = _player("eager", activation=activation, learn_temperature=learn_temperature)
    fused = _player("fused", activation=activation, learn_temperature=learn_temperature)
    logs_e, logs_f = _train(eager), _train(fused)
    for a, b in zip(_state(eager), _state(fused), strict=True):
        torch.testing.assert_close(b, a, rtol=1e-5, atol=1e-6)
    fresh = _state(_player("eager"))
    assert not all(torch.equal(a, b) for a, b in zip(_state(eager), fresh, strict=True)), \
        "the players did not learn"
    for e, f in zip(logs_e, logs_f, strict=True):
        assert e.keys() == f.keys()
        for name in e:
            assert f[name] == pytest.approx(e[name], rel=1e-5, abs=1e-6), name


@pytest.mark.parametrize("capturable", [False, True])
def test_a_member_trains_alike_alone_and_batched(capturable):
    torch.set_num_threads(1)
    batched, alone = _player("fused", seeds=(0, 1, 2), device=DEVICE), _player(
        "fused", seeds=(2,), device=DEVICE)
    for player in (batched, alone):
        player._fused.capturable = capturable or player._fused.graphs_wanted
    many, one = _train(batched), _train(alone)
    assert many[-1] == one[0]
    for a, b in zip(_state(batched), _state(alone), strict=True):
        torch.testing.assert_close(a[-b.shape[0]:] if a.shape[0] > b.shape[0] else a, b,
                                   rtol=0, atol=0)


def test_capturable_adam_follows_seed_adam():
    torch.set_num_threads(1)
    plain, graph_body = _player("fused"), _player("fused")
    graph_body._fused.capturable = True
    _train(plain), _train(graph_body)
    for a, b in zip(_state(plain), _state(graph_body), strict=True):
        torch.testing.assert_close(b, a, rtol=1e-5, atol=1e-6)
    # the state stays where the checkpoint expects it, and a checkpoint resumes into eager Adam
    restored = _player("fused")
    restored.load_state_dict(copy.deepcopy(graph_body.state_dict()))  # as through a file
    _train(restored, 2), _train(graph_body, 2)
    for a, b in zip(_state(restored), _state(graph_body), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)


def test_failed_capture_falls_back_and_says_so(caplog):
    player = _player("fused")
    reference = _player("fused")
    reference._fused.capturable = player._fused.capturable = True
    player._fused.graphs_wanted = True  # on CPU torch.cuda.Stream() raises: capture fails
    with caplog.at_level(logging.WARNING, logger="qarl_bench.sac"):
        logs = _train(player)
    assert player._fused.fallback is not None
    assert "CUDA graph capture of the fused update failed" in caplog.text
    assert logs == _train(reference)  # the fallback is the fused step itself


def test_graphs_only_on_cuda():
    assert not graphs_available(torch.device("cpu"))
    assert _player("fused")._fused.graphs_wanted is graphs_available(torch.device(DEVICE))


def test_fused_refuses_bf16():
    params = SACParams(hidden=(8,), update="fused")
    with pytest.raises(ValueError, match="fp32 only"):
        SAC(params, obs_dim=OBS, act_dim=ACT, seeds=[0], role="protagonist", gamma=0.99,
            capacity=10, precision="bf16")


def test_the_option_is_in_the_dump_only_when_set():
    assert "update" not in SACParams().model_dump(mode="json")  # today's trial ids
    assert SACParams(update="fused").model_dump(mode="json")["update"] == "fused"
    assert isinstance(_player("fused")._fused, FusedUpdate) and _player("eager")._fused is None


@pytest.mark.skipif(DEVICE != "cuda" or not torch.cuda.is_available(), reason="needs CUDA "
                    "(QARL_BENCH_DEVICE=cuda, benchmarks/gpu.sh)")
def test_cuda_graph_is_captured_and_follows_the_fused_step():
    graphed, plain = _player("fused", device="cuda"), _player("fused", device="cuda")
    plain._fused.graphs_wanted = False
    plain._fused.capturable = True
    _train(graphed), _train(plain)
    assert graphed._fused.fallback is None and graphed._fused._graphs
    for a, b in zip(_state(graphed), _state(plain), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)


def _compiled(seeds) -> SAC:
    player = _player("fused", seeds=seeds)
    player._fused = FusedUpdate(player, compiled=True)
    return player


def test_compiled_is_the_capturable_fused_step_compiled_whole():
    player = _compiled((0,))  # building it compiles nothing: the first update does
    assert player._fused.capturable and not player._fused.graphs_wanted
    assert player._fused.step is not FusedUpdate.step.__get__(player._fused)
    with pytest.raises(ValueError):
        SACParams(update="compiled")  # not a suite option: see the test below


@pytest.mark.skipif(os.environ.get("QARL_BENCH_COMPILE_TESTS") != "1", reason="compiles for minutes "
                    "(QARL_BENCH_COMPILE_TESTS=1)")
@pytest.mark.xfail(strict=True, reason="measured: inductor's vectorised CPU kernels round a member's "
                   "numbers differently at K = 3 and K = 1 (3e-8 after 8 steps, hidden 32)")
def test_compiled_keeps_batch_independence():
    torch.set_num_threads(1)
    batched, alone = _compiled((0, 1, 2)), _compiled((2,))
    _train(batched, 8), _train(alone, 8)
    for a, b in zip(_state(batched), _state(alone), strict=True):
        torch.testing.assert_close(a[-b.shape[0]:], b, rtol=0, atol=0)


def test_mixedne_ld_has_no_fused_update():
    from pydantic import ValidationError

    from qarl_bench.builtins.mixedne_ld import MixedNEParams

    assert "update" not in MixedNEParams().model_dump(mode="json")
    with pytest.raises(ValidationError, match="'eager'"):
        MixedNEParams(update="fused")  # its own SGLD update would ignore it


def test_graph_bookkeeping_with_a_stand_in_for_cuda(monkeypatch):
    """The capture path on CPU, CUDA replaced by stand-ins whose 'graph' reruns the step on the static
    buffers: one update per call (the first call's is the warm step; capture's own run is undone),
    and the numbers of the capturable fused step."""
    import contextlib

    player, reference = _player("fused"), _player("fused")
    reference._fused.capturable = player._fused.capturable = True
    fused = player._fused
    graphs = []

    class Stream:
        def wait_stream(self, other):
            pass

    class Graph:  # records what the step run inside its capture returned, reruns it on replay
        def __init__(self):
            graphs.append(self)

        def replay(self):
            fresh = real_step(*fused._static, self.actor)
            for name, value in self.outputs.items():
                value.copy_(fresh[name])

    real_step = fused.step

    def step(index, noise, actor, logs=True):
        out = real_step(index, noise, actor, logs)
        for g in graphs:
            if not hasattr(g, "outputs"):  # the run inside the capture (the warm step precedes it)
                g.actor, g.outputs = actor, out
        return out

    monkeypatch.setattr(torch.cuda, "Stream", Stream)
    monkeypatch.setattr(torch.cuda, "current_stream", Stream)
    monkeypatch.setattr(torch.cuda, "stream", lambda s: contextlib.nullcontext())
    monkeypatch.setattr(torch.cuda, "CUDAGraph", Graph)
    monkeypatch.setattr(torch.cuda, "graph", lambda g: contextlib.nullcontext())
    monkeypatch.setattr(fused, "step", step)
    fused.graphs_wanted = True
    logs = _train(player)
    assert fused.fallback is None and sorted(fused._graphs) == [False, True]
    assert player.updates == 12
    assert logs == _train(reference)
    for a, b in zip(_state(player), _state(reference), strict=True):
        assert torch.equal(a, b)
