"""``CurriculumAgent``: a ``TwoPhaseAgent`` whose episodes take their values from a curriculum, one
curriculum per seed (QARL's temperatures, Force-Curriculum's latents).

The curricula are the suite's (``ctx.curriculum``, what the worker builds from the trial); an agent
built without one (directly, e.g. in a test) gets ``fallback_curriculum(CurriculumContext)``, the
class's default teacher. Each seed's curriculum draws from the seed's own ``curriculum`` stream. Both,
the curricula's states and their streams, are in the checkpoint, under ``extra_state``'s keys
``curricula`` and ``curriculum_rngs``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, ClassVar

import numpy as np

from qarl_bench.api import AgentContext, Curriculum, CurriculumContext
from qarl_bench.sac.agent import TwoPhaseAgent
from qarl_bench.sac.params import SACParams
from qarl_bench.sac.seeding import load_numpy_states, numpy_states, numpy_streams


class CurriculumAgent(TwoPhaseAgent):
    """A two-phase agent with one curriculum per seed: ``draw`` the values of an iteration's
    episodes, ``teach`` the curricula what those episodes returned."""

    #: The teacher of an agent whose context names no curriculum (None: such an agent is an error);
    #: a function of the CurriculumContext, read from the class (no ``self``).
    fallback_curriculum: ClassVar[Callable[[CurriculumContext], Curriculum] | None] = None

    def __init__(self, params: SACParams, ctx: AgentContext, **kwargs: Any):
        super().__init__(params, ctx, **kwargs)
        if ctx.curriculum is not None:
            self.curricula = [ctx.curriculum() for _ in self.seeds]
        elif self.fallback_curriculum is None:
            raise ValueError(f"{type(self).__name__} needs a curriculum (ctx.curriculum)")
        else:
            cctx = CurriculumContext(ctx.budget.iterations, ctx.budget.episodes_per_phase,
                                     ctx.spec.gamma, ctx.spec.horizon)
            self.curricula = [type(self).fallback_curriculum(cctx) for _ in self.seeds]
        self.curriculum_rngs = numpy_streams(self.seeds, "curriculum")

    def draw(self, n: int) -> np.ndarray:
        """(K, n): n values from each seed's curriculum, on the seed's curriculum stream."""
        return np.stack(
            [c.sample(n, rng) for c, rng in zip(self.curricula, self.curriculum_rngs, strict=True)]
        )

    def curriculum_mean(self) -> np.ndarray:
        """(K,): each seed's curriculum's mean value."""
        return np.array([c.mean() for c in self.curricula])

    def teach(self, iteration: int, values: Sequence[np.ndarray],
              returns: Sequence[np.ndarray]) -> list[dict[str, float]]:
        """Each seed's curriculum observes its (value, discounted return) pairs and ends the
        iteration; returns each seed's curve row: the state it trained with, before the teacher
        moved (``curriculum/<key>``)."""
        out = []
        for curriculum, v, j in zip(self.curricula, values, returns, strict=True):
            out.append({f"curriculum/{k}": float(x) for k, x in curriculum.log_state().items()})
            curriculum.observe(v, j)
            curriculum.end_iteration(iteration)
        return out

    def extra_state(self) -> dict[str, Any]:
        return {
            "curricula": [c.state_dict() for c in self.curricula],
            "curriculum_rngs": numpy_states(self.curriculum_rngs),
        }

    def load_extra_state(self, state: dict[str, Any]) -> None:
        for c, s in zip(self.curricula, state["curricula"], strict=True):
            c.load_state_dict(s)
        load_numpy_states(self.curriculum_rngs, state["curriculum_rngs"])
