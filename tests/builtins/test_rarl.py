import io

import numpy as np
import pytest
import torch

from qarl_bench.api import AgentContext, Budget
from qarl_bench.builtins.rarl import RARLParams
from qarl_bench.builtins.rarl.agent import RARLAgent
from qarl_bench.registry import build_registry
from qarl_bench.testing import PointMass, same_state, toy_context

SMALL = dict(hidden=(16, 16), batch_size=16, learning_starts=20, actor_starts=30)


def test_registered_as_a_two_phase_adversarial_algorithm():
    component = build_registry().get("algorithm", "rarl")
    caps = component.capabilities
    assert caps.needs_adversary and caps.seed_batching and caps.phases_per_iteration == 2
    assert not caps.uses_curriculum
    assert all(f.description for f in component.params.model_fields.values())
    assert component.params().train_force_scale == 1.0
    with pytest.raises(ValueError):
        RARLParams(train_force_scale=1.5)


class Recording(PointMass):
    forces: list = []

    def step(self, p, a):
        Recording.forces.append(float(a[0]))
        return super().step(p, a)


def test_adversary_phase_then_protagonist_phase_each_learning_alone():
    agent = RARLAgent(RARLParams(**SMALL), toy_context(seeds=[0, 1], episodes=2, horizon=20))
    prot, adv = agent.protagonist_player, agent.adversary_player
    prot_before = [p.detach().clone() for p in prot.actor.parameters()]
    agent.phase("adversary")
    # the protagonist was frozen while the adversary learned
    assert all(torch.equal(a, b) for a, b in zip(prot_before, prot.actor.parameters(),
                                                 strict=True))
    assert (prot.stored, adv.stored) == (0, 40) and adv.updates > 0 and prot.updates == 0
    rows = agent.train_iteration(1)
    assert (prot.stored, adv.stored) == (40, 80)
    assert agent.counters()[0]["env_steps"] == 120
    assert agent.counters()[0]["updates"] == prot.updates + adv.updates
    assert {"train/return", "train/adversary_phase_return", "alpha/adversary",
            "adversary/loss/critic"} <= set(rows[0])
    # the adversary is a plain SAC: it learns its own temperature
    assert adv.learn_temperature and rows[0]["alpha/adversary"] != pytest.approx(0.005, abs=1e-9)


def test_training_force_is_scaled_and_evaluation_force_is_not():
    make = lambda: Recording(horizon=10)  # noqa: E731
    ctx = AgentContext(spec=make().spec, make_env=make, seeds=[0], budget=Budget(2, 1, 10))
    agent = RARLAgent(RARLParams(**SMALL, train_force_scale=0.25), ctx)
    Recording.forces.clear()
    agent.train_iteration(0)
    assert len(Recording.forces) == 20 and max(abs(f) for f in Recording.forces) <= 0.25
    stored = agent.adversary_player.buffer.data[0, :10, 1].numpy()
    assert np.allclose(Recording.forces[:10], 0.25 * stored, atol=1e-6)
    obs = np.array([[0.3]])
    raw = agent.adversary_player.act(torch.tensor([[0.3]]), None).numpy()
    assert np.allclose(agent.adversary().act(obs, True), raw)


def test_resume_equals_uninterrupted():
    ctx = toy_context(seeds=[2, 3], iterations=3, horizon=15)
    whole = RARLAgent(RARLParams(**SMALL), ctx)
    for i in range(3):
        last = whole.train_iteration(i)
    first = RARLAgent(RARLParams(**SMALL), ctx)
    for i in range(2):
        first.train_iteration(i)
    blob = io.BytesIO()
    torch.save(first.state_dict(), blob)
    blob.seek(0)
    resumed = RARLAgent(RARLParams(**SMALL), ctx)
    resumed.load_state_dict(torch.load(blob, weights_only=False))
    assert resumed.train_iteration(2) == last
    assert same_state(whole.state_dict(), resumed.state_dict()) == []


def test_checkpoint_of_other_seeds_is_refused():
    a = RARLAgent(RARLParams(**SMALL), toy_context(seeds=[0, 1]))
    b = RARLAgent(RARLParams(**SMALL), toy_context(seeds=[0, 2]))
    with pytest.raises(ValueError, match="seeds"):
        b.load_state_dict(a.state_dict())


def test_adversary_hidden_sizes_only_the_adversary():
    agent = RARLAgent(RARLParams(**SMALL, adversary_hidden=(8, 8, 8)), toy_context(seeds=[0]))

    def widths(net):
        return [p.shape[-1] for name, p in net.named_parameters() if "bias" in name]

    assert widths(agent.protagonist_player.actor)[:2] == [16, 16]
    assert widths(agent.adversary_player.actor)[:3] == [8, 8, 8]
    assert widths(agent.adversary_player.critic)[:3] == [8, 8, 8]
    assert "adversary_hidden" not in RARLParams().model_dump()
