"""The ablation curricula of QARL that need no optimisation: a linear schedule and a point teacher."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field, PositiveFloat, PositiveInt

from qarl_bench.api import Curriculum, CurriculumContext, Params


class LinearParams(Params):
    start: PositiveFloat = Field(0.05, description="value at the first iteration")
    end: PositiveFloat = Field(0.001, description="value from the end of the ramp on")
    fraction: float = Field(
        2 / 3, gt=0, le=1, description="share of the iterations over which the value ramps"
    )


class LinearSchedule(Curriculum):
    """start -> end linearly over the first ``fraction`` of the iterations, then constant; every
    episode of an iteration gets the same value and returns are ignored."""

    def __init__(self, params: LinearParams, ctx: CurriculumContext):
        self.params = params
        self.ramp = max(params.fraction * ctx.iterations, 1e-12)
        self.iteration = 0  # the iteration about to be trained

    def value(self) -> float:
        p = self.params
        return p.start + (p.end - p.start) * min(1.0, self.iteration / self.ramp)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return np.full(n, self.value())

    def observe(self, values: np.ndarray, returns: np.ndarray) -> None:
        pass

    def end_iteration(self, iteration: int) -> None:
        self.iteration = iteration + 1

    def mean(self) -> float:
        return self.value()

    def log_state(self) -> dict[str, float]:
        return {"mean": self.value()}

    def state_dict(self) -> dict[str, Any]:
        return {"iteration": self.iteration}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.iteration = state["iteration"]


class PointParams(Params):
    initial: PositiveFloat = Field(0.05, description="the starting value")
    step: PositiveFloat = Field(0.001, description="decrease after an update that reaches xi")
    floor: PositiveFloat = Field(1e-8, description="the value never goes below this")
    xi: float = Field(10.0, description="performance threshold on the mean discounted return")
    buffer_size: PositiveInt = Field(30, description="(value, return) pairs per update")


class PointTeacher(Curriculum):
    """One value for every episode; after each M pairs, lowered by ``step`` when their mean
    discounted return exceeds xi."""

    def __init__(self, params: PointParams, ctx: CurriculumContext | None = None):
        self.params = params
        self.current = params.initial
        self.accepted = 0
        self.rejected = 0  # updates whose mean return did not exceed xi
        self._returns: list[float] = []

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return np.full(n, self.current)

    def observe(self, values: np.ndarray, returns: np.ndarray) -> None:
        self._returns += [float(r) for r in np.ravel(returns)]
        if len(self._returns) >= self.params.buffer_size:
            if float(np.mean(self._returns)) > self.params.xi:
                self.current = max(self.current - self.params.step, self.params.floor)
                self.accepted += 1
            else:
                self.rejected += 1
            self._returns = []

    def mean(self) -> float:
        return self.current

    def log_state(self) -> dict[str, float]:
        return {"mean": self.current, "accepted": float(self.accepted), "rejected": float(self.rejected)}

    def state_dict(self) -> dict[str, Any]:
        return {"current": self.current, "accepted": self.accepted, "rejected": self.rejected,
                "returns": list(self._returns)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.current, self.accepted = state["current"], state["accepted"]
        self.rejected = state.get("rejected", 0)  # checkpoints written before it was counted
        self._returns = list(state["returns"])
