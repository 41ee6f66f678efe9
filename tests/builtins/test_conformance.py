"""Every registered algorithm, a tiny run on cartpole-swingup the way the runner drives it: it trains,
its checkpoint survives torch.save / torch.load, a resumed run ends exactly as an uninterrupted one,
and the same seeds give the same results."""

from functools import partial
from typing import Any

import numpy as np
import pytest
import torch

from qarl_bench import envs
from qarl_bench.api import AgentContext, Budget, CurriculumContext
from qarl_bench.registry import default_registry
from qarl_bench.run.rollout import run_episodes

HORIZON, ITERATIONS, EPISODES = 30, 3, 1
TINY = dict(hidden=(16,), batch_size=16, learning_starts=16, actor_starts=16, attack_steps=5)
REGISTRY = default_registry()
ALGORITHMS = REGISTRY.names("algorithm")
make_env = partial(envs.load, "cartpole-swingup", horizon=HORIZON)


@pytest.fixture(scope="module")
def spec():
    env = make_env()
    yield env.spec
    env.close()


@pytest.fixture(scope="module")
def curve_envs():
    pair = [make_env(), make_env()]
    yield pair
    for env in pair:
        env.close()


def build(name: str, spec):
    component = REGISTRY.get("algorithm", name)
    caps = component.capabilities
    fields = component.params.model_fields
    params = component.params(**{k: v for k, v in TINY.items() if k in fields})
    curriculum = None
    if caps.uses_curriculum and caps.default_curriculum:
        teacher = REGISTRY.get("curriculum", caps.default_curriculum)
        cctx = CurriculumContext(ITERATIONS, EPISODES, spec.gamma, HORIZON)
        curriculum = partial(teacher.build, teacher.params(), cctx)
    seeds = [0, 1] if caps.seed_batching else [0]
    ctx = AgentContext(spec=spec, make_env=make_env, seeds=seeds,
                       budget=Budget(ITERATIONS, EPISODES, HORIZON), curriculum=curriculum)
    return component.build(params, ctx)


def curve(agent, curve_envs, iteration: int) -> np.ndarray:
    """The runner's learning-curve episodes (stochastic here, to exercise the evaluation streams)."""
    k = len(agent.counters())
    seeds = np.full((k, 1), 1000 + iteration)
    protagonist = agent.protagonist()
    nominal = run_episodes(curve_envs[:k], protagonist, None, seeds, deterministic=False)
    adversary = agent.curve_adversary()
    if adversary is None:
        return nominal
    return np.concatenate([nominal, run_episodes(curve_envs[:k], protagonist, adversary, seeds,
                                                 deterministic=False)], axis=1)


def train(agent, curve_envs, iterations) -> list[Any]:
    out = []
    for it in iterations:
        records = agent.train_iteration(it)
        out.append((records, curve(agent, curve_envs, it), agent.counters()))
    return out


def assert_same(a: Any, b: Any, where: str = "state") -> None:
    """Exact equality of nested checkpoint contents (tensors, arrays, RNG states, numbers)."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and torch.equal(a, b), where
    elif isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    else:
        np.testing.assert_equal(a, b, err_msg=where)


def actions(agent, deterministic: bool) -> list[np.ndarray]:
    k = len(agent.counters())
    obs = np.tile(np.linspace(-0.5, 0.5, 5), (k, 1))
    policies = [agent.protagonist(), agent.adversary()]
    return [p.act(obs, deterministic) for p in policies if p is not None]


@pytest.mark.parametrize("name", ALGORITHMS)
def test_trains_checkpoints_and_resumes_to_the_same_result(name, spec, curve_envs, tmp_path):
    component = REGISTRY.get("algorithm", name)
    uninterrupted = build(name, spec)
    untrained = actions(uninterrupted, deterministic=True)
    straight = train(uninterrupted, curve_envs, range(ITERATIONS))

    first = build(name, spec)
    before = train(first, curve_envs, range(ITERATIONS - 1))
    np.testing.assert_equal(before, straight[:-1])  # same seeds, same results
    path = tmp_path / "checkpoint.pt"
    torch.save({"agent": first.state_dict()}, path)
    del first

    resumed = build(name, spec)
    resumed.load_state_dict(torch.load(path, map_location="cpu", weights_only=False)["agent"])
    after = train(resumed, curve_envs, [ITERATIONS - 1])
    np.testing.assert_equal(after, straight[-1:])
    assert_same(resumed.state_dict(), uninterrupted.state_dict())
    for deterministic in (True, False):
        np.testing.assert_equal(actions(resumed, deterministic), actions(uninterrupted, deterministic))

    steps = component.capabilities.phases_per_iteration * EPISODES * HORIZON * ITERATIONS
    counters = uninterrupted.counters()
    assert all(c["env_steps"] == steps for c in counters)
    if component.capabilities.updates_per_env_step > 0:  # it learned something
        assert all(c["updates"] > 0 for c in counters)
        trained = actions(uninterrupted, deterministic=True)
        assert not all(np.array_equal(a, b) for a, b in zip(untrained, trained, strict=True))
    for records, returns, _ in straight:
        assert len(records) == len(counters) and np.isfinite(returns).all()
        assert all(np.isfinite(v) for row in records for v in row.values())


def test_the_baselines_are_registered():
    assert {"force-curriculum", "mixedne-ld", "cat"} <= set(ALGORITHMS)
