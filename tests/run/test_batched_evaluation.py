"""The batched evaluation (``evaluation.batch_width``): an episode's return depends only on its own
seed and the width, never on its neighbours, their number or a resume; a real SAC-family agent on
real physics."""

from __future__ import annotations

import numpy as np
import pytest

from qarl_bench.registry import build_registry
from qarl_bench.run.evaluation import evaluate
from qarl_bench.run.rollout import batched, run_episodes_batched
from qarl_bench.run.worker import build_agent
from qarl_bench.suite.resolve import resolve_file
from qarl_bench.suite.schema import EvaluationConfig

WIDTH = 6  # >= 5: a (1, W, 256) product's rows differ from W one-row products here

SUITE = """
name: batched
seeds: 2
budget: {iterations: 1, episodes_per_phase: 1, horizon: 25}
environments: [cartpole-swingup]
algorithms: [qarl]
"""


@pytest.fixture(scope="module")
def group(tmp_path_factory):
    path = tmp_path_factory.mktemp("suite") / "suite.yaml"
    path.write_text(SUITE)
    plan = resolve_file(path)
    agent, make_env, _ = build_agent(plan.trials, registry=build_registry())
    envs = [[make_env() for _ in range(WIDTH)] for _ in range(2)]
    yield agent, make_env, plan.trials[0].environment, envs
    for row in envs:
        for env in row:
            env.close()


def _returns(group, seeds, deterministic):
    agent, _, _, envs = group
    policy, adversary = agent.protagonist(), agent.adversary()
    assert batched(policy) and batched(adversary)
    return run_episodes_batched(envs, policy, adversary, np.tile(seeds, (2, 1)), WIDTH, deterministic)


@pytest.mark.parametrize("deterministic", [True, False], ids=["mean", "stochastic"])
def test_an_episode_is_the_same_in_any_batch(group, deterministic):
    full = _returns(group, [11, 12, 13, 14, 15, 16], deterministic)  # every slot busy
    alone = _returns(group, [11], deterministic)  # five padded slots
    late = _returns(group, [21, 22, 23, 11], deterministic)  # another slot, other neighbours
    queued = _returns(group, [31, 32, 33, 34, 35, 36, 37, 11], deterministic)  # its slot's 2nd
    assert np.array_equal(full[:, 0], alone[:, 0])
    assert np.array_equal(full[:, 0], late[:, 3])
    assert np.array_equal(full[:, 0], queued[:, 7])
    assert np.all(full != 0.0) and len(set(full[0])) == WIDTH  # real, distinct episodes


def test_stochastic_noise_is_each_episodes_own(group):
    a = _returns(group, [11, 12], deterministic=False)
    b = _returns(group, [11, 12], deterministic=False)  # the policy's streams did not move on
    mean = _returns(group, [11, 12], deterministic=True)
    assert np.array_equal(a, b) and not np.array_equal(a, mean)


def test_resume_mid_evaluation_keeps_the_digits(group):
    agent, make_env, decl, _ = group
    cfg = EvaluationConfig(episodes=3, deterministic=False, grid=False, batch_width=WIDTH)
    full = list(evaluate(agent, make_env, decl, cfg, 2))
    assert len({(r.kind, r.point) for _, r in full}) >= 4
    done = {(r.kind, r.point) for _, r in full[:4]}  # stored before an interruption
    resumed = list(evaluate(agent, make_env, decl, cfg, 2, skip=done))
    assert resumed == [(i, r) for i, r in full if (r.kind, r.point) not in done]


def test_unset_width_is_todays_path_and_leaves_the_dump(group):
    agent, make_env, decl, _ = group
    cfg = EvaluationConfig(episodes=2, grid=False, sweeps=False)
    assert "batch_width" not in cfg.model_dump(mode="json")
    today = list(evaluate(agent, make_env, decl, cfg, 2))
    wide = list(evaluate(agent, make_env, decl, cfg.model_copy(update={"batch_width": 4}), 2))
    assert [(i, r.kind, r.point) for i, r in today] == [(i, r.kind, r.point) for i, r in wide]
    assert EvaluationConfig(batch_width=4).model_dump(mode="json")["batch_width"] == 4


@pytest.mark.parametrize("deterministic", [True, False], ids=["mean", "stochastic"])
def test_a_seed_plays_the_same_alone_and_in_a_seed_batch(group, deterministic, tmp_path):
    agent, make_env, _, envs = group
    path = tmp_path / "suite.yaml"
    path.write_text(SUITE)
    alone, _, _ = build_agent(resolve_file(path).trials[:1],  # seed 0 of the group, K = 1
                              registry=build_registry())
    seeds = np.array([[11, 12, 13]])
    one = run_episodes_batched(envs[:1], alone.protagonist(), alone.adversary(), seeds, WIDTH,
                               deterministic)
    both = _returns(group, seeds[0], deterministic)
    assert np.array_equal(one[0], both[0])


def test_the_width_is_in_the_evaluation_id_and_the_manifest_not_the_training_id(tmp_path):
    plans = []
    for name, extra in (("unset", ""), ("set", "evaluation: {batch_width: 4}\n")):
        path = tmp_path / f"{name}.yaml"
        path.write_text(SUITE + extra)
        plans.append(resolve_file(path))
    unset, wide = plans
    assert [t.id for t in unset.trials] == [t.id for t in wide.trials]  # training untouched
    assert all(a.evaluation_id != b.evaluation_id for a, b in zip(unset.trials, wide.trials, strict=True))
    assert "batch_width" not in unset.trials[0].evaluation
    assert wide.trials[0].evaluation.batch_width == 4
    assert wide.resolved["evaluation"]["batch_width"] == 4  # the manifest's resolved_suite
