"""``dr-sac``: soft actor-critic with domain randomization (Tobin et al., 2017; Peng et al., 2018).

Before every training episode, each randomized robustness parameter of the environment (a mass, a
friction, ... as the suite declares it under ``robustness:``) is drawn uniformly from its range, and
the physics is restored to nominal before the next draw. The learner is qarl-bench's own SAC
(``qarl_bench.sac``), one phase of ``episodes_per_phase`` episodes per iteration, so a comparison with
the built-in ``sac`` is a comparison of the method alone. Evaluation plays the nominal physics (the
host's evaluation environments are not randomized; the robustness sweeps perturb them as for every
algorithm). The curve logs ``physics/<name>``: the mean drawn value of the iteration.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from pydantic import Field

from qarl_bench import AgentContext, AlgorithmComponent, Capabilities, EnvironmentDecl, TwoPlayerEnv, hookimpl
from qarl_bench.sac import SACFamilyAgent, SACParams, load_numpy_states, numpy_states, numpy_streams


class DomainRandomizationParams(SACParams):
    """The SAC settings, plus which physical parameters are randomized and over which ranges."""

    parameters: tuple[str, ...] | None = Field(
        None, description="robustness parameters to randomize (None: every one the environment declares)"
    )
    ranges: dict[str, tuple[float, float]] = Field(
        default_factory=dict, description="[low, high] of a parameter's draws (default: its robustness range)"
    )


def ranges_of(params: DomainRandomizationParams,
              robustness: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
    """name -> (low, high) of every randomized parameter."""
    names = params.parameters if params.parameters is not None else tuple(robustness)
    return {name: tuple(params.ranges.get(name, robustness[name].range)) for name in names}


def check(params: DomainRandomizationParams, environment: EnvironmentDecl) -> list[tuple[tuple, str]]:
    """Names that the environment does not declare, located under params: (called by validate)."""
    declared = list(environment.robustness)
    known = f"declared: {', '.join(declared) or 'none'}"
    problems: list[tuple[tuple, str]] = []
    for i, name in enumerate(params.parameters or ()):
        if name not in declared:
            problems.append((("parameters", i), f"no robustness parameter {name!r} ({known})"))
    for name, (low, high) in params.ranges.items():
        if name not in declared:
            problems.append((("ranges", name), f"no robustness parameter {name!r} ({known})"))
        elif low > high:
            problems.append((("ranges", name), f"low {low} is above high {high}"))
    if not declared:
        problems.append(((), "declares no robustness parameters to randomize (robustness:)"))
    return problems


class RandomizedPhysics(TwoPlayerEnv):
    """An environment whose physics is redrawn, from its own stream, at every reset."""

    def __init__(self, env: TwoPlayerEnv, ranges: dict[str, tuple[float, float]], rng: np.random.Generator):
        self.env, self.spec, self.ranges, self.rng = env, env.spec, ranges, rng
        self.drawn: list[dict[str, float]] = []

    def reset(self, seed: int) -> np.ndarray:
        self.env.restore()
        values = {name: float(self.rng.uniform(low, high)) for name, (low, high) in self.ranges.items()}
        self.env.perturb(values)
        self.drawn.append(values)
        return self.env.reset(seed)

    def step(self, protagonist_action, adversary_action):
        return self.env.step(protagonist_action, adversary_action)

    def perturb(self, values: Mapping[str, float]) -> None:
        self.env.perturb(values)

    def restore(self) -> None:
        self.env.restore()

    def close(self) -> None:
        self.env.close()


class DomainRandomizationAgent(SACFamilyAgent):
    def __init__(self, params: DomainRandomizationParams, ctx: AgentContext):
        super().__init__(params, ctx, with_adversary=False)
        self.ranges = ranges_of(params, ctx.robustness)
        self.physics_rngs = numpy_streams(self.seeds, "physics")  # per seed, never per batch slot
        self.envs = [RandomizedPhysics(env, self.ranges, rng)
                     for env, rng in zip(self.envs, self.physics_rngs, strict=True)]

    def train_iteration(self, iteration: int) -> list[dict[str, float]]:
        for env in self.envs:
            env.drawn = []
        result = self.phase("protagonist", adversary=False)
        self.iterations_done += 1
        rows = []
        for s, logs in enumerate(self.player_logs()):
            drawn = self.envs[s].drawn
            physics = {f"physics/{n}": float(np.mean([d[n] for d in drawn])) for n in self.ranges}
            rows.append({"train/return": result.mean_return(s), **logs, **physics})
        return rows

    # The physics streams are the only state beyond SAC's (checkpoints fall at iteration
    # boundaries, where the next phase's first reset draws afresh).
    def extra_state(self) -> dict[str, Any]:
        return {"physics_rngs": numpy_states(self.physics_rngs)}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        load_numpy_states(self.physics_rngs, state["physics_rngs"])


@hookimpl
def register_algorithms(registry):
    registry.add_algorithm(AlgorithmComponent(
        name="dr-sac",
        description="SAC with domain randomization: the physical parameters drawn anew each episode",
        params=DomainRandomizationParams,
        build=DomainRandomizationAgent,
        capabilities=Capabilities(seed_batching=True, phases_per_iteration=1,
                                  updates_per_env_step=DomainRandomizationParams().update_rate()),
        update_rate=lambda params: params.update_rate(),
        validate=check,
    ))
