"""``qarl``: quantal adversarial RL (Reddi et al., ICLR 2024). RARL whose adversary does not learn
its temperature: a curriculum draws one per episode, from near-random play toward a fully rational
adversary, and the temperature is appended to both players' observations.

Each iteration draws N = episodes_per_phase temperatures per seed; episode i of the adversary phase
and episode i of the protagonist phase both use temperature i, and all their (temperature,
discounted protagonist return) pairs go to the seed's curriculum. At evaluation the protagonist sees
temperature 0; the adversary plays at its curriculum's current mean temperature on the learning curve
and, by default, in the final evaluation (``final_adversary_temperature: zero`` gives it 0 there, as
the authors' code does).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field

from qarl_bench.api import (
    AgentContext,
    AlgorithmComponent,
    Capabilities,
    CurriculumContext,
    added_option,
)
from qarl_bench.builtins.curricula import SelfPacedGamma, SelfPacedGammaParams
from qarl_bench.builtins.rarl import RARLParams
from qarl_bench.hookspecs import hookimpl
from qarl_bench.sac.agent import EpisodePlan, SACPolicy, TwoPhaseAgent
from qarl_bench.sac.engine import PhaseResult
from qarl_bench.sac.seeding import load_numpy_states, numpy_states, numpy_streams


class QARLParams(RARLParams):
    """RARL's settings, plus which players the curriculum's temperature governs."""

    homogeneous: bool = Field(
        False, description="the protagonist also plays at the curriculum's temperature instead of "
        "learning its own (the paper's homogeneous QRE ablation)"
    )
    final_adversary_temperature: Literal["curriculum-mean", "zero"] = added_option(
        "curriculum-mean", "the temperature the adversary sees in the final evaluation (the learning "
        "curve always uses the curriculum's mean): the mean its curriculum reached, the level it was "
        "trained at; or 0, the fully rational adversary the authors' code evaluates against"
    )


class QARLAgent(TwoPhaseAgent):
    def __init__(self, params: QARLParams, ctx: AgentContext):
        super().__init__(params, ctx, with_adversary=True, obs_extra=1,
                         protagonist_learns_temperature=not params.homogeneous,
                         adversary_learns_temperature=False)
        if ctx.curriculum is not None:
            self.curricula = [ctx.curriculum() for _ in self.seeds]
        else:
            cctx = CurriculumContext(ctx.budget.iterations, ctx.budget.episodes_per_phase,
                                     ctx.spec.gamma, ctx.spec.horizon)
            self.curricula = [SelfPacedGamma(SelfPacedGammaParams(), cctx) for _ in self.seeds]
        self.curriculum_rngs = numpy_streams(self.seeds, "curriculum")

    def plan(self, iteration: int) -> EpisodePlan:
        n = self.ctx.budget.episodes_per_phase
        temperatures = np.stack(
            [c.sample(n, rng) for c, rng in zip(self.curricula, self.curriculum_rngs, strict=True)]
        )
        return EpisodePlan(
            values=temperatures,
            adversary_temperatures=temperatures,
            protagonist_temperatures=temperatures if self.params.homogeneous else None,
            adversary_scale=self.params.train_force_scale,
        )

    def finish(
        self, iteration: int, adversary_phase: PhaseResult, protagonist_phase: PhaseResult
    ) -> list[dict[str, float]]:
        out = []
        for s, curriculum in enumerate(self.curricula):
            v_a, j_a = adversary_phase.pairs(s)
            v_p, j_p = protagonist_phase.pairs(s)
            curriculum.observe(np.concatenate([v_a, v_p]), np.concatenate([j_a, j_p]))
            curriculum.end_iteration(iteration)
            out.append({f"curriculum/{k}": float(v) for k, v in curriculum.log_state().items()})
        return out

    def protagonist_extra(self) -> np.ndarray:
        return np.zeros(self.k)

    def adversary_extra(self) -> np.ndarray:
        if self.params.final_adversary_temperature == "zero":
            return np.zeros(self.k)
        return self.curriculum_mean()

    def curriculum_mean(self) -> np.ndarray:
        return np.array([c.mean() for c in self.curricula])

    def curve_adversary(self) -> SACPolicy | None:
        if self.adversary_player is None:
            return None
        return SACPolicy(self.adversary_player, self.evaluation_rngs["adversary"],
                         self.curriculum_mean)

    def extra_state(self) -> dict[str, Any]:
        return {
            "curricula": [c.state_dict() for c in self.curricula],
            "curriculum_rngs": numpy_states(self.curriculum_rngs),
        }

    def load_extra_state(self, state: dict[str, Any]) -> None:
        for c, s in zip(self.curricula, state["curricula"], strict=True):
            c.load_state_dict(s)
        load_numpy_states(self.curriculum_rngs, state["curriculum_rngs"])


@hookimpl
def register_algorithms(registry):
    registry.add_algorithm(AlgorithmComponent(
        name="qarl",
        description="QARL: RARL with a curriculum over the adversary's entropy temperature",
        params=QARLParams,
        build=QARLAgent,
        capabilities=Capabilities(needs_adversary=True, uses_curriculum=True,
                                  default_curriculum="self-paced-gamma", seed_batching=True,
                                  phases_per_iteration=2,
                                  updates_per_env_step=QARLParams().update_rate()),
        update_rate=lambda params: params.update_rate(),
    ))
