"""A best response of an adversary kind hurts a trained protagonist more than a random adversary
of the same kind at the same bound: on cheetah-run, a SAC protagonist briefly trained without
adversary (tests/run/data/cheetah_run_sac_actor.pt: 120 iterations of make_cheetah_actor.py), a best response
trained for 3000 steps, three paired evaluation episodes."""

from pathlib import Path

import numpy as np
import pytest
import torch

from qarl_bench.api import AgentContext, Budget, EnvironmentDecl
from qarl_bench.registry import build_registry
from qarl_bench.run.best_response import train_best_response
from qarl_bench.run.evaluation import UniformAdversaryEnv
from qarl_bench.run.rollout import run_episodes
from qarl_bench.sac.learner import SACParams
from qarl_bench.suite.schema import BestResponseConfig

ACTOR = Path(__file__).parent / "data" / "cheetah_run_sac_actor.pt"
HORIZON, STEPS = 250, 3000
KINDS = {"action": {"kind": "action", "mode": "noisy", "alpha": 0.3}}
# Measured at this budget (3000 best-response steps, 3 episodes), return vs random -> vs best
# response: NR-MDP 3.76 -> 1.58 (and 3.68 -> 1.05 for the same protagonist after 60 iterations);
# force (the preset's) 4.97 -> 5.67 here but 5.32 -> 3.20 after 60 iterations; observation (0.5 std)
# 8.95 -> 3.82 here but 4.95 -> 5.82 after 60 iterations. Forces and observations are therefore not
# checked here: at this budget their best response does not reliably beat the random adversary.


@pytest.fixture(scope="module")
def setup():
    registry = build_registry()
    component = registry.get("environment", "cheetah-run")

    def make(adversary):
        data = {**dict(component.defaults), "id": "cheetah-run"}
        if adversary != "preset":
            data["adversary"] = adversary
        decl = EnvironmentDecl.model_validate(data)
        return lambda: component.build(decl, HORIZON)

    sac = registry.get("algorithm", "sac")
    nominal = make(None)
    agent = sac.build(sac.params.model_validate({"hidden": [64, 64]}),
                      AgentContext(spec=nominal().spec, make_env=nominal, seeds=[0],
                                   budget=Budget(1, 1, HORIZON)))
    agent.protagonist_player.actor.load_state_dict(torch.load(ACTOR))
    return agent, make


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(KINDS))
def test_a_best_response_hurts_more_than_a_random_adversary(setup, kind):
    torch.set_num_threads(1)
    agent, make = setup
    make_env = make(KINDS[kind])
    seeds = np.array([[101, 102, 103]])
    random = run_episodes([UniformAdversaryEnv(make_env())], agent.protagonist(), None, seeds)
    best = train_best_response(agent, make_env, BestResponseConfig(steps=STEPS), seeds=[0],
                               params=SACParams(hidden=(64, 64)))
    worst = run_episodes([make_env()], agent.protagonist(), best, seeds)
    assert worst.mean() < random.mean(), (kind, worst, random)
