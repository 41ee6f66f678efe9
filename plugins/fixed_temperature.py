"""A worked local plugin: the ``fixed`` curriculum, one adversary temperature for the whole run.

Files in the repository's ``plugins/`` folder load like installed plugins (``qarl-bench plugins``
lists this one with its path as source). With it, ``{name: qarl, curriculum: {name: fixed,
value: 0.01}}`` trains QARL against an adversary of constant rationality: the ablation between RARL
(temperature -> 0) and a random adversary (temperature large).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field, PositiveFloat

from qarl_bench import Curriculum, CurriculumComponent, CurriculumContext, Params, hookimpl


class FixedParams(Params):
    value: PositiveFloat = Field(0.01, description="the adversary temperature of every episode")


class Fixed(Curriculum):
    def __init__(self, params: FixedParams, ctx: CurriculumContext):
        self.value = params.value

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return np.full(n, self.value)

    def observe(self, values: np.ndarray, returns: np.ndarray) -> None:
        pass  # a fixed teacher ignores performance

    def mean(self) -> float:
        return self.value

    def log_state(self) -> dict[str, float]:
        return {"mean": self.value}

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        pass


@hookimpl
def register_curricula(registry):
    registry.add_curriculum(CurriculumComponent(
        name="fixed",
        description="one constant value for every episode (example local plugin)",
        params=FixedParams,
        build=Fixed,
    ))
