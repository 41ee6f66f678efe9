"""The final evaluation's points of one trial, planned from its environment and the suite's
``evaluation:`` block: what ``resolve`` counts and checks at validate, and what ``run.evaluation``
plays. Pure functions of the declaration and the block (no physics, no torch).
"""

from __future__ import annotations

from dataclasses import dataclass

from qarl_bench.api import EnvironmentDecl
from qarl_bench.errors import UserError
from qarl_bench.suite.schema import BestResponseConfig, EvaluationConfig


@dataclass(frozen=True)
class Point:
    """A planned evaluation point: which kind, its index, and the physics it sets."""

    kind: str
    point: int
    perturbation: tuple[tuple[str, float], ...] = ()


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
    for i in range(len(cfg.threats)):
        points.append(Point("threat_random", i))
    for i in range(len(cfg.threats)):
        points.append(Point("threat_best_response", i))
    return points


def threat_best_response(cfg: EvaluationConfig) -> BestResponseConfig:
    """The best-response settings of ``evaluation.threats`` (the block's, else its defaults)."""
    return cfg.best_response if cfg.best_response is not None else BestResponseConfig()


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
    steps += len(cfg.threats) * threat_best_response(cfg).steps
    return steps + (cfg.best_response.steps if cfg.best_response is not None else 0)
