"""The final evaluation of a trial group: nominal, against its adversary, robustness sweeps and grid,
and against a freshly trained best-response adversary.

Every evaluation point plays the same episode seeds for every seed of the group and for every
algorithm (they depend only on the evaluation seed, the kind and the point), so that comparisons
between algorithms are paired. Perturbed model values are always restored, even when a point fails.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from pydantic import Field, PositiveInt, field_validator

from qarl_bench.api import Agent, EnvFactory, EnvironmentDecl, Params, Policy, TwoPlayerEnv
from qarl_bench.errors import UserError
from qarl_bench.run.rollout import run_episodes

KINDS = ("nominal", "adversary", "sweep", "grid", "best_response")
"""Evaluation kinds, in the order they run and are reported."""

# "curve" is not an evaluation kind: it names the learning-curve episodes, seeded the same way.
_SEED_STREAMS = {name: i for i, name in enumerate((*KINDS, "curve"))}


class BestResponseConfig(Params):
    """A fresh adversary trained against the frozen protagonist: the worst case the protagonist meets."""

    steps: PositiveInt = Field(
        50_000, le=10**9, description="environment steps of the fresh adversary's training"
    )
    episodes_per_phase: PositiveInt = Field(
        5, le=10_000, description="episodes per training iteration of the fresh adversary"
    )
    seed: int = Field(
        2_000_000, ge=0, le=2**31 - 1,
        description="base of the fresh adversary's training seeds (offset by trial seed)",
    )


class EvaluationConfig(Params):
    """What the final evaluation of every trial measures (the suite's ``evaluation:`` block)."""

    episodes: PositiveInt = Field(20, le=10_000, description="episodes per evaluation point and seed")
    deterministic: bool = Field(
        True,
        description="evaluate the policies' mean actions; the released paper code evaluated "
        "stochastic policies (set false to match it)",
    )
    seed: int = Field(
        1_000_000, ge=0, le=2**31 - 1,
        description="base of the evaluation episode seeds: separate from training seeds and the "
        "same for every algorithm, so that comparisons are paired",
    )
    nominal: bool = Field(True, description="evaluate with no adversary and nominal physics")
    adversary: bool = Field(True, description="evaluate against the trial's own final adversary")
    sweeps: bool = Field(True, description="sweep each robustness parameter alone, no adversary")
    grid: bool | tuple[str, str] = Field(
        True,
        description="2-D grid over two robustness parameters, no adversary (the paper's heatmaps); "
        "true: the first two declared parameters; a pair names them",
    )
    best_response: BestResponseConfig | None = Field(
        None, description="train a fresh adversary against the final protagonist and evaluate vs it"
    )
    curve_episodes: PositiveInt = Field(
        2, le=1000, description="learning-curve episodes per iteration, each vs the adversary and nominal"
    )

    @field_validator("grid")
    @classmethod
    def _distinct(cls, grid: bool | tuple[str, str]) -> bool | tuple[str, str]:
        if isinstance(grid, tuple) and grid[0] == grid[1]:
            raise ValueError(f"the grid needs two different parameters, got {grid[0]!r} twice")
        return grid


@dataclass(frozen=True)
class EvalRow:
    """One evaluation point of one seed: the episode returns and where in parameter space they were."""

    kind: str
    point: int
    parameter_1: str | None
    value_1: float | None
    parameter_2: str | None
    value_2: float | None
    returns: tuple[float, ...]

    @property
    def episodes(self) -> int:
        return len(self.returns)

    @property
    def return_mean(self) -> float:
        return float(np.mean(self.returns))

    @property
    def return_std(self) -> float:
        """Population standard deviation over the episodes (0 for one episode)."""
        return float(np.std(self.returns))


@dataclass(frozen=True)
class Point:
    """A planned evaluation point: which kind, its index, and the physics it sets."""

    kind: str
    point: int
    perturbation: tuple[tuple[str, float], ...] = ()

    def row(self, returns: Sequence[float]) -> EvalRow:
        (p1, v1), (p2, v2) = (list(self.perturbation) + [(None, None)] * 2)[:2]
        return EvalRow(self.kind, self.point, p1, v1, p2, v2, tuple(float(r) for r in returns))


TrainBestResponse = Callable[[Agent, EnvFactory, BestResponseConfig], Policy]


def grid_parameters(decl: EnvironmentDecl, cfg: EvaluationConfig) -> tuple[str, str] | None:
    """The two parameters of the grid, or None when there is no grid for this environment."""
    if cfg.grid is False:
        return None
    if cfg.grid is True:
        names = list(decl.robustness)
        return (names[0], names[1]) if len(names) >= 2 else None
    unknown = [name for name in cfg.grid if name not in decl.robustness]
    if unknown:
        known = ", ".join(decl.robustness) or "none"
        raise UserError(
            f"evaluation.grid of {decl.id!r} names {', '.join(map(repr, unknown))}, "
            f"not a robustness parameter of it (declared: {known})"
        )
    return cfg.grid


def plan_points(
    decl: EnvironmentDecl, cfg: EvaluationConfig, has_adversary: bool | None = None
) -> list[Point]:
    """Every evaluation point of one trial, in the order ``evaluate`` runs them.

    ``has_adversary``: whether the trial has an adversary to evaluate against (default: whether the
    environment declares one). Sweep points enumerate the parameters in name order, each over its
    values; grid point ``i * n2 + j`` sets parameter 1 to its i-th and parameter 2 to its j-th value.
    """
    if has_adversary is None:
        has_adversary = decl.adversary is not None
    points = []
    if cfg.nominal:
        points.append(Point("nominal", 0))
    if cfg.adversary and has_adversary:
        points.append(Point("adversary", 0))
    if cfg.sweeps:
        pairs = [
            (name, float(v))
            for name in sorted(decl.robustness)
            for v in decl.robustness[name].values()
        ]
        points += [Point("sweep", i, (pair,)) for i, pair in enumerate(pairs)]
    grid = grid_parameters(decl, cfg)
    if grid is not None:
        v1, v2 = (decl.robustness[name].values() for name in grid)
        points += [
            Point("grid", i * len(v2) + j, ((grid[0], float(a)), (grid[1], float(b))))
            for i, a in enumerate(v1)
            for j, b in enumerate(v2)
        ]
    if cfg.best_response is not None:
        points.append(Point("best_response", 0))
    return points


def count_points(
    decl: EnvironmentDecl, cfg: EvaluationConfig, has_adversary: bool | None = None
) -> int:
    """Number of evaluation points per trial (each plays ``cfg.episodes`` episodes)."""
    return len(plan_points(decl, cfg, has_adversary))


def env_steps(
    decl: EnvironmentDecl, cfg: EvaluationConfig, horizon: int, has_adversary: bool | None = None
) -> int:
    """Upper bound of environment steps of one trial's evaluation (best-response training included)."""
    steps = count_points(decl, cfg, has_adversary) * cfg.episodes * horizon
    return steps + (cfg.best_response.steps if cfg.best_response is not None else 0)


def episode_seeds(cfg: EvaluationConfig, kind: str, point: int, n_episodes: int) -> np.ndarray:
    """The episode seeds of one evaluation point, shape (n_episodes,), int64 in [0, 2**31).

    Depends only on (cfg.seed, kind, point): the same for every seed of a group and every algorithm.
    ``kind`` may also be "curve" (``point`` = the iteration) for the learning-curve episodes.
    """
    if kind not in _SEED_STREAMS:
        raise ValueError(f"unknown evaluation kind {kind!r}")
    sequence = np.random.SeedSequence([cfg.seed, _SEED_STREAMS[kind], point])
    return (sequence.generate_state(n_episodes, np.uint32) >> 1).astype(np.int64)


def _play(
    envs: list[TwoPlayerEnv],
    protagonist: Policy,
    adversary: Policy | None,
    point: Point,
    cfg: EvaluationConfig,
) -> np.ndarray:
    """Returns (K, episodes) of one point; the perturbation is undone even when an episode fails."""
    seeds = np.tile(episode_seeds(cfg, point.kind, point.point, cfg.episodes), (len(envs), 1))
    perturbation = dict(point.perturbation)
    try:
        if perturbation:
            for env in envs:
                env.perturb(perturbation)
        return run_episodes(envs, protagonist, adversary, seeds, cfg.deterministic)
    finally:
        if perturbation:
            for env in envs:
                env.restore()


def evaluate(
    agent: Agent,
    make_env: EnvFactory,
    decl: EnvironmentDecl,
    cfg: EvaluationConfig,
    k: int,
    skip: frozenset[tuple[str, int]] | set[tuple[str, int]] = frozenset(),
    train_best_response: TrainBestResponse | None = None,
) -> Iterator[tuple[int, EvalRow]]:
    """Evaluate the K seeds of one trial group; yields (seed index, row) as each point finishes.

    Points whose (kind, point) is in ``skip`` are not played (they were stored before a resume). The
    best-response point runs only when ``cfg.best_response`` is set and ``train_best_response`` is
    given; its adversary is trained only when that point is not skipped.
    """
    adversary = agent.adversary()
    points = [
        p
        for p in plan_points(decl, cfg, has_adversary=adversary is not None)
        if (p.kind, p.point) not in skip
        and (p.kind != "best_response" or train_best_response is not None)
    ]
    if not points:
        return
    protagonist = agent.protagonist()
    envs = [make_env() for _ in range(k)]
    try:
        for point in points:
            opponent = None
            if point.kind == "adversary":
                opponent = adversary
            elif point.kind == "best_response":
                assert train_best_response is not None and cfg.best_response is not None
                opponent = train_best_response(agent, make_env, cfg.best_response)
            returns = _play(envs, protagonist, opponent, point, cfg)
            for i in range(k):
                yield i, point.row(returns[i])
    finally:
        for env in envs:
            env.close()
