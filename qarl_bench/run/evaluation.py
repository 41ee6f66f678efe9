"""The final evaluation of a trial group: nominal, against its adversary, robustness sweeps and grid,
and against a freshly trained best-response adversary.

Every evaluation point plays the same episode seeds for every seed of the group and for every
algorithm (they depend only on the evaluation seed, the kind and the point), so that comparisons
between algorithms are paired. Perturbed model values are always restored, even when a point fails.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence

import numpy as np

from qarl_bench.api import Agent, EnvFactory, EnvironmentDecl, Policy, TwoPlayerEnv
from qarl_bench.run.rollout import batched, run_episodes, run_episodes_batched
from qarl_bench.store import EvalRow
from qarl_bench.suite.points import Point, plan_points, threat_best_response
from qarl_bench.suite.schema import BestResponseConfig, EvaluationConfig
from qarl_bench.suite.threats import threat_label

# The block's model (qarl_bench.suite.schema) and its points (qarl_bench.suite.points) live in the
# suite package: validate needs them.
__all__ = [
    "KINDS", "SEED_STREAMS", "THREAT_KINDS", "UniformAdversaryEnv", "EvalRow", "episode_seeds",
    "evaluate",
]

KINDS = ("nominal", "adversary", "sweep", "grid", "best_response", "threat_random",
         "threat_best_response")
"""Evaluation kinds, in the order they run and are reported."""

SEED_STREAMS = {
    "nominal": 0, "adversary": 1, "sweep": 2, "grid": 3, "best_response": 4,
    "curve": 5,  # not an evaluation kind: the learning-curve episodes, seeded the same way
    "threat_random": 16, "threat_best_response": 17,
}
"""Each kind's episode-seed stream: fixed numbers, never positions in a list (0-5 are the positions
the first kinds had in KINDS, so stored episodes keep their seeds); a new kind takes a new number."""


def _row(point: Point, returns: Sequence[float], cfg: EvaluationConfig | None = None) -> EvalRow:
    (p1, v1), (p2, v2) = (list(point.perturbation) + [(None, None)] * 2)[:2]
    if point.kind in THREAT_KINDS and cfg is not None:  # which threat: its label and index
        p1, v1 = threat_label(cfg.threats[point.point]), float(point.point)
    return EvalRow(point.kind, point.point, p1, v1, p2, v2, tuple(float(r) for r in returns))


THREAT_KINDS = ("threat_random", "threat_best_response")


class UniformAdversaryEnv(TwoPlayerEnv):
    """An environment whose adversary acts uniformly at random in [-1, 1] each step (whatever it is
    handed): the "random adversary at the bound" of ``evaluation.threats``. Its draws come from a
    stream seeded by each episode's seed, so they do not depend on the batch or on other episodes."""

    STREAM = 0x524E44  # "RND"

    def __init__(self, env: TwoPlayerEnv):
        self.env, self.spec = env, env.spec
        self._rng = np.random.default_rng(0)

    def reset(self, seed: int) -> np.ndarray:
        self._rng = np.random.default_rng([int(seed), self.STREAM])
        return self.env.reset(seed)

    def step(self, protagonist_action, adversary_action):
        draw = self._rng.uniform(-1.0, 1.0, self.spec.adversary_action_dim)
        return self.env.step(protagonist_action, draw)

    def perturb(self, values) -> None:
        self.env.perturb(values)

    def restore(self) -> None:
        self.env.restore()

    def body_names(self) -> list[str]:
        return self.env.body_names()

    def close(self) -> None:
        self.env.close()


TrainBestResponse = Callable[[Agent, EnvFactory, BestResponseConfig], Policy]


def episode_seeds(cfg: EvaluationConfig, kind: str, point: int, n_episodes: int) -> np.ndarray:
    """The episode seeds of one evaluation point, shape (n_episodes,), int64 in [0, 2**31).

    Depends only on (cfg.seed, kind, point): the same for every seed of a group and every algorithm.
    ``kind`` may also be "curve" (``point`` = the iteration) for the learning-curve episodes.
    """
    if kind not in SEED_STREAMS:
        raise ValueError(f"unknown evaluation kind {kind!r}")
    sequence = np.random.SeedSequence([cfg.seed, SEED_STREAMS[kind], point])
    return (sequence.generate_state(n_episodes, np.uint32) >> 1).astype(np.int64)


def _play(
    envs: list[TwoPlayerEnv] | list[list[TwoPlayerEnv]],
    protagonist: Policy,
    adversary: Policy | None,
    point: Point,
    cfg: EvaluationConfig,
) -> np.ndarray:
    """Returns (K, episodes) of one point; the perturbation is undone even when an episode fails.

    ``envs``: K environments, or K rows of ``cfg.batch_width`` (at most ``cfg.episodes``) for the
    batched evaluation."""
    grid = isinstance(envs[0], list)
    seeds = np.tile(episode_seeds(cfg, point.kind, point.point, cfg.episodes), (len(envs), 1))
    flat = [env for row in envs for env in row] if grid else envs
    perturbation = dict(point.perturbation)
    try:
        if perturbation:
            for env in flat:
                env.perturb(perturbation)
        if grid:
            assert cfg.batch_width is not None
            return run_episodes_batched(envs, protagonist, adversary, seeds, cfg.batch_width,
                                        cfg.deterministic)
        return run_episodes(envs, protagonist, adversary, seeds, cfg.deterministic)
    finally:
        if perturbation:
            for env in flat:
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
    threat_envs: Sequence[EnvFactory] = (),
) -> Iterator[tuple[int, EvalRow]]:
    """Evaluate the K seeds of one trial group; yields (seed index, row) as each point finishes.

    Points whose (kind, point) is in ``skip`` are not played (they were stored before a resume). The
    best-response point runs only when ``cfg.best_response`` is set and ``train_best_response`` is
    given; its adversary is trained only when that point is not skipped. ``on_points(n)`` is told
    how many points will be played, before the first (for progress). ``threat_envs[i]`` makes the
    environment with ``cfg.threats[i]``'s adversary (the threat points run only when given).
    """
    adversary = agent.adversary()
    # Without a trained adversary, the agent may still name the pair its adversary point plays.
    pair = agent.adversary_point() if adversary is None else None
    points = [
        p
        for p in plan_points(decl, cfg, has_adversary=adversary is not None or pair is not None)
        if (p.kind, p.point) not in skip
        and (p.kind != "best_response" or train_best_response is not None)
        and (p.kind != "threat_random" or len(threat_envs) == len(cfg.threats))
        and (p.kind != "threat_best_response"
             or (train_best_response is not None and len(threat_envs) == len(cfg.threats)))
    ]
    if on_points is not None:
        on_points(len(points))
    if not points:
        return
    protagonist = agent.protagonist()
    envs = [make_env() for _ in range(k)]
    # The batched evaluation's K rows of environments (each row starts with its seed's own), made
    # when the first batched point comes; min(W, episodes) per row, since a slot beyond the episode
    # count would play nothing.
    slots = min(cfg.batch_width or 1, cfg.episodes)
    rows: list[list[TwoPlayerEnv]] = []

    def batch_rows(factory: EnvFactory, own: list[TwoPlayerEnv]) -> list[list[TwoPlayerEnv]]:
        return [[env] + [factory() for _ in range(slots - 1)] for env in own]

    try:
        for point in points:
            player, opponent = protagonist, None
            if point.kind == "adversary":
                player, opponent = (protagonist, adversary) if pair is None else pair
            elif point.kind == "best_response":
                assert train_best_response is not None and cfg.best_response is not None
                opponent = train_best_response(agent, make_env, cfg.best_response)
            batch = cfg.batch_width is not None and batched(player) and batched(opponent)
            if point.kind in THREAT_KINDS:
                factory = threat_envs[point.point]
                played_rows = [[factory()] for _ in range(k)]
                try:
                    if point.kind == "threat_best_response":
                        assert train_best_response is not None
                        opponent = train_best_response(agent, factory, threat_best_response(cfg))
                        batch = cfg.batch_width is not None and batched(player) and batched(opponent)
                    if batch:
                        played_rows = batch_rows(factory, [row[0] for row in played_rows])
                    if point.kind == "threat_random":
                        played_rows = [[UniformAdversaryEnv(env) for env in row] for row in played_rows]
                    returns = _play(played_rows if batch else [row[0] for row in played_rows],
                                    player, opponent, point, cfg)
                finally:
                    for row in played_rows:
                        for env in row:
                            env.close()
            elif batch:
                if not rows:
                    rows = batch_rows(make_env, envs)
                returns = _play(rows, player, opponent, point, cfg)
            else:
                returns = _play(envs, player, opponent, point, cfg)
            for i in range(k):
                yield i, _row(point, returns[i], cfg)
    finally:
        for env in envs + [env for row in rows for env in row[1:]]:
            env.close()
