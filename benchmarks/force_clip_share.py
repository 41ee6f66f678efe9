"""How often Force-Curriculum's budget clips its adversary's action in training, i.e. how much
``stored_action`` (intended, ours, or executed, the authors') changes what the adversary learns from.

    PYTHONPATH=. python benchmarks/force_clip_share.py [preset] [iterations]

Trains one seed with the paper's settings (5 x 500 steps per phase) and prints, per iteration, the
curriculum's mean budget F / Fmax and the share of the adversary's actions (both phases) that the
budget clipped in at least one dimension.
"""

from __future__ import annotations

import sys

import torch

from qarl_bench.api import AgentContext, Budget, EnvironmentDecl
from qarl_bench.builtins.force_curriculum import ForceCurriculumParams
from qarl_bench.builtins.force_curriculum.agent import ForceCurriculumAgent
from qarl_bench.registry import build_registry


class Counting(ForceCurriculumAgent):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.clipped, self.actions = 0, 0

    def clip_force(self, obs, protagonist_action, adversary_action, slot):
        out = super().clip_force(obs, protagonist_action, adversary_action, slot)
        self.clipped += int((out[1] != adversary_action).any(dim=-1).sum())
        self.actions += adversary_action.shape[0]
        return out


def main(preset: str = "cartpole-balance", iterations: int = 3) -> None:
    torch.set_num_threads(1)
    component = build_registry().get("environment", preset)
    decl = EnvironmentDecl.model_validate({**component.defaults, "id": preset})
    horizon = 500

    def make_env():
        return component.build(decl, horizon)

    ctx = AgentContext(spec=make_env().spec, make_env=make_env, seeds=[0],
                       budget=Budget(iterations, 5, horizon))
    agent = Counting(ForceCurriculumParams(), ctx)
    for it in range(iterations):
        agent.clipped = agent.actions = 0
        row = agent.train_iteration(it)[0]
        print(f"{preset} iteration {it}: budget {row['force/budget']:.4f} of the bound, "
              f"{agent.clipped / agent.actions:.3f} of {agent.actions} adversary actions clipped")


if __name__ == "__main__":
    main(*(sys.argv[1:2] or ["cartpole-balance"]), *(int(a) for a in sys.argv[2:3]))
