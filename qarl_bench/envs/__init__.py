"""Two-player MuJoCo environments: a protagonist on the actuators, an adversary pushing bodies.

Backends: ``dm_control`` (suite tasks, "domain/task", plus ``pendulum/swingup_paper`` and
``quadruped/reach_goal``) and ``gymnasium`` (MuJoCo ids such as ``HalfCheetah-v5``); presets for the
paper's tasks and RARL's (``qarl_bench.envs.presets``). ``load(name)`` builds one for tests and scripts.

Observation order (fixed): dm_control: the task's observation dict in the task's own key order, each
entry flattened (C order) and concatenated, float64 (e.g. cheetah-run: position (8), velocity (9));
gymnasium: the environment's own observation vector.

Forces: the adversary's action has one entry per declared (body, axis), in the declaration's order
(``EnvSpec.adversary_axes`` names them "body:axis"); each entry in [-1, 1] is scaled to the body's
bound and written to ``data.xfrc_applied[body]``, which MuJoCo applies in the world frame at the
body's centre of mass: columns x, y, z are forces (N), tx, ty, tz torques (N m). Every declared entry
is rewritten each control step (zeros for ``adversary_action=None``), every other entry stays zero,
and reset clears all. A zero adversary is exactly the plain environment.

Episodes: ``truncated`` is True at the horizon (``decl.horizon`` or the one given to build), which
replaces dm_control's time limit and gymnasium's TimeLimit; ``terminated`` is the task's own end
(quadruped: upright <= 0; gymnasium: unhealthy). Rewards are the simulator's own; the adversary's is
the negative. ``reset(seed)`` determines the episode bit for bit.
"""

from __future__ import annotations

from typing import Any

from qarl_bench.api import EnvironmentDecl, TwoPlayerEnv
from qarl_bench.errors import UserError, did_you_mean

__all__ = ["load", "all_components"]


def all_components() -> dict[str, Any]:
    """Every environment component by name (without loading the other plugins)."""
    from qarl_bench.envs.components import environment_components

    return {c.name: c for c in environment_components()}


def load(name: str, horizon: int = 500, **overrides: Any) -> TwoPlayerEnv:
    """Build an environment by preset name ("cheetah-run"), an installed or local plugin's
    environment ("finger-spin"), "dm_control:cartpole/swingup", or "gymnasium:HalfCheetah-v5";
    keyword arguments override the preset's declaration key by key (e.g.
    ``adversary={"bodies": {"torso": ["x"]}, "bound": 2.0}``, ``robustness={}``)."""
    table = all_components()
    if ":" in name:
        backend, task = name.split(":", 1)
        if backend not in ("dm_control", "gymnasium"):
            raise UserError(f"unknown backend {backend!r}; use dm_control:domain/task or "
                            "gymnasium:Id-v5")
        defaults: dict[str, Any] = {"component": backend, "task": task}
    elif name in table:
        defaults = dict(table[name].defaults)
    else:
        return _load_plugin(name, horizon, overrides, table)
    decl = EnvironmentDecl.model_validate({"id": name, **defaults, **overrides})
    component = table[decl.component]
    problems = component.validate(decl) if component.validate else []
    if problems:
        raise UserError("; ".join(f"{'.'.join(map(str, p))}: {m}" for p, m in problems))
    return component.build(decl, horizon)


def _load_plugin(name: str, horizon: int, overrides: dict[str, Any], table: dict[str, Any]) -> TwoPlayerEnv:
    """An installed or local plugin's environment, built as a suite entry naming it would be (every
    plugin source loaded for this call: the host never calls ``load``)."""
    from qarl_bench.registry import build_registry, environment_target

    registry = build_registry()
    component = registry.find("environment", name)
    if component is None:
        known = registry.names("environment")
        raise UserError(f"unknown environment {name!r}{did_you_mean(name, known)}; known: "
                        + ", ".join(known))
    target = environment_target(registry, component)
    decl = EnvironmentDecl.model_validate({"id": name, **dict(component.defaults), **overrides,
                                           "component": target.component})
    problems = target.validate(decl) if target.validate else []
    if problems:
        raise UserError("; ".join(f"{'.'.join(map(str, p))}: {m}" for p, m in problems))
    return target.builder.build(decl, horizon)
