"""``random``: a protagonist that plays uniform actions; the zero-skill baseline of every table."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from qarl_bench.api import Agent, AgentContext, AlgorithmComponent, Capabilities, Params
from qarl_bench.hookspecs import hookimpl


class RandomParams(Params):
    low: float = Field(-1.0, ge=-1.0, le=1.0, description="lower end of the uniform actions")
    high: float = Field(1.0, ge=-1.0, le=1.0, description="upper end of the uniform actions")


class UniformPolicy:
    def __init__(self, rngs: list[np.random.Generator], dim: int, low: float, high: float):
        self.rngs, self.dim, self.low, self.high = rngs, dim, low, high

    def act(self, obs: np.ndarray, deterministic: bool) -> np.ndarray:
        if deterministic:
            return np.full((len(obs), self.dim), (self.low + self.high) / 2)
        return np.stack([rng.uniform(self.low, self.high, self.dim) for rng in self.rngs])


class RandomAgent(Agent):
    def __init__(self, params: RandomParams, ctx: AgentContext):
        self.ctx = ctx
        self.envs = [ctx.make_env() for _ in ctx.seeds]
        self.rngs = [np.random.default_rng([seed, 1]) for seed in ctx.seeds]
        self.policy = UniformPolicy(self.rngs, ctx.spec.protagonist_action_dim, params.low, params.high)
        self.steps = [0] * len(ctx.seeds)

    def train_iteration(self, iteration: int) -> list[dict[str, float]]:
        returns = [0.0] * len(self.envs)
        for i, env in enumerate(self.envs):
            for _ in range(self.ctx.budget.episodes_per_phase):
                env.reset(int(self.rngs[i].integers(2**31)))
                done = False
                while not done:
                    action = self.policy.rngs[i].uniform(self.policy.low, self.policy.high,
                                                         self.policy.dim)
                    _, r, terminated, truncated = env.step(action, None)
                    returns[i] += r
                    self.steps[i] += 1
                    done = terminated or truncated
        n = self.ctx.budget.episodes_per_phase
        return [{"train/return": ret / n} for ret in returns]

    def counters(self) -> list[dict[str, int]]:
        return [{"env_steps": s, "updates": 0} for s in self.steps]

    def protagonist(self) -> UniformPolicy:
        return self.policy

    def state_dict(self) -> dict[str, Any]:
        return {"rngs": [rng.bit_generator.state for rng in self.rngs], "steps": list(self.steps)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for rng, s in zip(self.rngs, state["rngs"], strict=True):
            rng.bit_generator.state = s
        self.steps = list(state["steps"])


@hookimpl
def register_algorithms(registry):
    registry.add_algorithm(
        AlgorithmComponent(
            name="random",
            description="uniform random protagonist actions, no learning (zero-skill baseline)",
            params=RandomParams,
            build=RandomAgent,
            capabilities=Capabilities(seed_batching=True, updates_per_env_step=0.0),
        )
    )
