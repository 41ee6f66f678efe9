"""Checks of an algorithm's params against one environment (the component's ``validate``), for
``resolve``: problems that only a pair (environment, algorithm) can show, e.g. a robustness parameter
the environment does not declare."""

from __future__ import annotations

from typing import Any

from qarl_bench.api import AlgorithmComponent, EnvironmentDecl

Loc = tuple[str | int, ...]


def algorithm_problems(component: AlgorithmComponent, params: dict[str, Any],
                       env: EnvironmentDecl) -> list[tuple[Loc, str]]:
    """(path inside ``params:``, message) pairs; each message names the environment."""
    if component.validate is None:
        return []
    try:
        found = component.validate(component.params.model_validate(params), env)
    except Exception as exc:  # a broken validator is the plugin's fault: say whose
        return [((), f"algorithm {component.name!r} could not be checked on environment {env.id!r}: "
                     f"{type(exc).__name__}: {exc}")]
    return [(tuple(path), f"environment {env.id!r}: {message}") for path, message in found or []]
