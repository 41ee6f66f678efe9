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

from qarl_bench.api import Agent, EnvFactory, EnvironmentDecl, Policy, TwoPlayerEnv
from qarl_bench.run.rollout import run_episodes
from qarl_bench.suite.points import Point, count_points, env_steps, grid_parameters, plan_points
from qarl_bench.suite.schema import BestResponseConfig, EvaluationConfig

# The block's model and its points live in qarl_bench.suite (validate needs them); still importable here.
__all__ = [
    "KINDS", "BestResponseConfig", "EvalRow", "EvaluationConfig", "Point", "count_points", "env_steps",
    "episode_seeds", "evaluate", "grid_parameters", "plan_points",
]

KINDS = ("nominal", "adversary", "sweep", "grid", "best_response")
"""Evaluation kinds, in the order they run and are reported."""

# "curve" is not an evaluation kind: it names the learning-curve episodes, seeded the same way.
_SEED_STREAMS = {name: i for i, name in enumerate((*KINDS, "curve"))}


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


def _row(point: Point, returns: Sequence[float]) -> EvalRow:
    (p1, v1), (p2, v2) = (list(point.perturbation) + [(None, None)] * 2)[:2]
    return EvalRow(point.kind, point.point, p1, v1, p2, v2, tuple(float(r) for r in returns))


TrainBestResponse = Callable[[Agent, EnvFactory, BestResponseConfig], Policy]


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
    on_points: Callable[[int], None] | None = None,
) -> Iterator[tuple[int, EvalRow]]:
    """Evaluate the K seeds of one trial group; yields (seed index, row) as each point finishes.

    Points whose (kind, point) is in ``skip`` are not played (they were stored before a resume). The
    best-response point runs only when ``cfg.best_response`` is set and ``train_best_response`` is
    given; its adversary is trained only when that point is not skipped. ``on_points(n)`` is told
    how many points will be played, before the first (for progress).
    """
    adversary = agent.adversary()
    # Without a trained adversary, the agent may still name the pair its adversary point plays.
    pair = agent.adversary_point() if adversary is None else None
    points = [
        p
        for p in plan_points(decl, cfg, has_adversary=adversary is not None or pair is not None)
        if (p.kind, p.point) not in skip
        and (p.kind != "best_response" or train_best_response is not None)
    ]
    if on_points is not None:
        on_points(len(points))
    if not points:
        return
    protagonist = agent.protagonist()
    envs = [make_env() for _ in range(k)]
    try:
        for point in points:
            player, opponent = protagonist, None
            if point.kind == "adversary":
                player, opponent = (protagonist, adversary) if pair is None else pair
            elif point.kind == "best_response":
                assert train_best_response is not None and cfg.best_response is not None
                opponent = train_best_response(agent, make_env, cfg.best_response)
            returns = _play(envs, player, opponent, point, cfg)
            for i in range(k):
                yield i, _row(point, returns[i])
    finally:
        for env in envs:
            env.close()
