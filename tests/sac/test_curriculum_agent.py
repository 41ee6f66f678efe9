"""CurriculumAgent: the suite's curricula or the class's fallback teacher, the curve row of the state
an iteration trained with, and the checkpoint keys QARL and Force-Curriculum wrote before it."""

from typing import Any

import numpy as np
import pytest

from qarl_bench.api import Curriculum
from qarl_bench.builtins.curricula.self_paced import SelfPacedGamma
from qarl_bench.builtins.force_curriculum import ForceCurriculumParams
from qarl_bench.builtins.force_curriculum.agent import ForceCurriculumAgent
from qarl_bench.builtins.qarl import QARLParams
from qarl_bench.builtins.qarl.agent import QARLAgent
from qarl_bench.sac import CurriculumAgent, SACParams
from qarl_bench.testing import toy_context

TINY = dict(hidden=(8,), batch_size=8, learning_starts=8, actor_starts=8)


class Mean(Curriculum):
    """Values at ``level`` plus a draw of the stream; observing moves the level to the values' mean."""

    def __init__(self) -> None:
        self.level, self.ended = 0.5, []

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return self.level + rng.uniform(0, 1e-3, n)

    def observe(self, values: np.ndarray, returns: np.ndarray) -> None:
        self.level = float(np.mean(values))

    def end_iteration(self, iteration: int) -> None:
        self.ended.append(iteration)

    def mean(self) -> float:
        return self.level

    def log_state(self) -> dict[str, float]:
        return {"mean": self.level}

    def state_dict(self) -> dict[str, Any]:
        return {"level": self.level}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.level = state["level"]


@pytest.mark.parametrize("agent_class, params", [(QARLAgent, QARLParams), (ForceCurriculumAgent,
                                                                           ForceCurriculumParams)])
def test_qarl_and_force_curriculum_keep_their_checkpoint_keys_and_fallback(agent_class, params):
    agent = agent_class(params(**TINY), toy_context(seeds=(0, 1)))
    assert isinstance(agent, CurriculumAgent)
    assert all(isinstance(c, SelfPacedGamma) for c in agent.curricula) and len(agent.curricula) == 2
    state = agent.extra_state()
    assert set(state) == {"curricula", "curriculum_rngs"} and len(state["curriculum_rngs"]) == 2


def test_the_suite_curriculum_draws_on_each_seeds_stream_and_is_taught_after_its_row():
    agent = QARLAgent(QARLParams(**TINY), toy_context(seeds=(0, 1), curriculum=Mean))
    drawn = agent.draw(3)
    assert drawn.shape == (2, 3) and not np.array_equal(drawn[0], drawn[1])
    alone = QARLAgent(QARLParams(**TINY), toy_context(seeds=(1,), curriculum=Mean))
    assert np.array_equal(alone.draw(3)[0], drawn[1])  # seed 1's stream, whatever its batch mates
    rows = agent.teach(4, [np.array([1.0, 3.0]), np.array([0.0])], [np.zeros(2), np.zeros(1)])
    assert rows == [{"curriculum/mean": 0.5}, {"curriculum/mean": 0.5}]  # before the teacher moved
    assert [c.level for c in agent.curricula] == [2.0, 0.0] and agent.curricula[0].ended == [4]
    assert agent.curriculum_mean().tolist() == [2.0, 0.0]
    saved = agent.extra_state()
    fresh = QARLAgent(QARLParams(**TINY), toy_context(seeds=(0, 1), curriculum=Mean))
    fresh.load_extra_state(saved)
    assert fresh.curriculum_mean().tolist() == [2.0, 0.0]
    assert np.array_equal(fresh.draw(3), agent.draw(3))


def test_an_agent_without_a_curriculum_or_a_fallback_is_refused():
    class Plain(CurriculumAgent):
        pass

    with pytest.raises(ValueError, match="Plain needs a curriculum"):
        Plain(SACParams(**TINY), toy_context(), with_adversary=True)
