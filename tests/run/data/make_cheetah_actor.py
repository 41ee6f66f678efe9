"""Writes cheetah_run_sac_actor.pt, the briefly trained protagonist of test_threat_best_response.py:
SAC (64 x 64 networks, learning from 1000 transitions on) on cheetah-run without adversary, seed 0,
ITERATIONS iterations of one 250-step episode; the actor's weights alone.

    PYTHONPATH=. MUJOCO_GL=disable python tests/run/data/make_cheetah_actor.py ITERATIONS OUT
"""

import sys

import numpy as np
import torch

from qarl_bench.api import AgentContext, Budget, EnvironmentDecl
from qarl_bench.registry import build_registry
from qarl_bench.run.rollout import run_episodes

HORIZON = 250


def main(iterations: int, out: str) -> None:
    torch.set_num_threads(1)
    registry = build_registry()
    component = registry.get("environment", "cheetah-run")
    decl = EnvironmentDecl.model_validate({**dict(component.defaults), "id": "cheetah-run",
                                           "adversary": None})

    def make():
        return component.build(decl, HORIZON)

    sac = registry.get("algorithm", "sac")
    params = sac.params.model_validate({"hidden": [64, 64], "learning_starts": 1000,
                                        "actor_starts": 1000})
    agent = sac.build(params, AgentContext(spec=make().spec, make_env=make, seeds=[0],
                                           budget=Budget(iterations, 1, HORIZON)))
    for i in range(iterations):
        agent.train_iteration(i)
    returns = run_episodes([make()], agent.protagonist(), None, np.array([[101, 102]]))
    print(f"{iterations} iterations: nominal return {returns.mean():.3f}")
    torch.save(agent.protagonist_player.actor.state_dict(), out)


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2])
