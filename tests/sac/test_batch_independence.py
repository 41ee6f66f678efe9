"""Every built-in algorithm that batches seeds gives a seed the same numbers whatever K is and
wherever the seed sits in the batch: its curve records and its policies' actions, trained alone and
trained as the last of three seeds (tests/run/test_batch_independence.py checks whole runs)."""

import textwrap

import numpy as np
import pytest
import torch

SMALL = "hidden: [24, 24], batch_size: 20, learning_starts: 30, actor_starts: 40"
ALGORITHMS = {
    "sac": f"{{name: sac, params: {{{SMALL}}}}}",
    "sac-tanh": f"{{name: sac, label: sac-tanh, params: {{{SMALL}, activation: tanh}}}}",
    "sac-elu": f"{{name: sac, label: sac-elu, params: {{{SMALL}, activation: elu}}}}",
    "sac-fused": f"{{name: sac, label: sac-fused, params: {{{SMALL}, update: fused}}}}",
    "rarl": f"{{name: rarl, params: {{{SMALL}}}}}",
    "qarl": f"{{name: qarl, curriculum: c, params: {{{SMALL}}}}}",
    "force-curriculum": f"{{name: force-curriculum, curriculum: c, params: {{{SMALL}}}}}",
    "mixedne-ld": f"{{name: mixedne-ld, params: {{{SMALL}}}}}",
    "cat": f"{{name: cat, params: {{{SMALL}}}}}",
}


def _trials(tmp_path, algorithm: str):
    from qarl_bench.suite.resolve import resolve_file

    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(f"""
        name: s
        seeds: 3
        budget: {{iterations: 3, episodes_per_phase: 1, horizon: 30, checkpoint_every: 1}}
        environments: [cartpole-swingup]
        curricula:
          c: {{name: self-paced-gamma, xi: 1, buffer_size: 2}}
        algorithms: [{ALGORITHMS[algorithm]}]
        evaluation: {{episodes: 1}}
    """))
    return sorted(resolve_file(path).trials, key=lambda t: t.seed)


def _actions(agent, obs: np.ndarray) -> list[np.ndarray]:
    policies = [agent.protagonist(), agent.adversary()]
    return [p.act(obs, deterministic) for p in policies if p is not None
            for deterministic in (True, False)]


@pytest.mark.parametrize("algorithm", sorted(ALGORITHMS))
def test_a_seed_trains_alike_alone_and_batched(tmp_path, algorithm):
    from qarl_bench.registry import build_registry
    from qarl_bench.run.worker import build_agent

    torch.set_num_threads(1)
    trials = _trials(tmp_path, algorithm)
    registry = build_registry()
    batched, _, spec = build_agent(trials, registry=registry)
    alone, _, _ = build_agent(trials[-1:], registry=registry)
    obs = np.random.default_rng(0).normal(size=(3, spec.obs_dim))
    for iteration in range(3):
        many, one = batched.train_iteration(iteration), alone.train_iteration(iteration)
        assert many[-1] == one[0], f"iteration {iteration}"
    assert any("loss" in k for k in one[0]), sorted(one[0])  # the players did learn
    for a, b in zip(_actions(batched, obs), _actions(alone, obs[-1:]), strict=True):
        np.testing.assert_array_equal(a[-1:], b)
