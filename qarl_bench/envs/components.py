"""The environment components: the two generic backends and every preset, with build and validate.

``validate(decl)`` loads the model (once per task, cached) and reports every unknown task, option,
body, geom or field as (path inside the environment entry, message listing the valid names).
"""

from __future__ import annotations

import json
from functools import cache

import mujoco
import numpy as np

from qarl_bench.api import EnvironmentComponent, EnvironmentDecl, ThreatContext, TwoPlayerEnv
from qarl_bench.envs import dm_control_env, gymnasium_env
from qarl_bench.envs.dm_control_env import DmControlEnv
from qarl_bench.envs.gymnasium_env import GymnasiumEnv
from qarl_bench.envs.navigation import REWARD_SCALE, NavigationEnv
from qarl_bench.envs.perturbation import body_names, perturbation_problems
from qarl_bench.envs.presets import dm_control_presets, gymnasium_presets
from qarl_bench.envs.threats import kind_component
from qarl_bench.errors import did_you_mean

Problems = list[tuple[tuple[str | int, ...], str]]


def _dm_class(task: str) -> type[DmControlEnv]:
    return NavigationEnv if task == "quadruped/reach_goal" else DmControlEnv


@cache
def _dm_model(task: str) -> tuple[mujoco.MjModel, int]:
    """The task's model and its flat observation's size."""
    env = dm_control_env.load_suite_env(task)
    size = sum(int(np.prod(v.shape)) for v in env.observation_spec().values())
    return env.physics.model.ptr, size


@cache
def _gym_model(env_id: str, options_json: str) -> tuple[mujoco.MjModel, int]:
    env = gymnasium_env.make_unwrapped(env_id, json.loads(options_json))
    model, size = env.model, int(np.prod(env.observation_space.shape))
    env.close()
    return model, size


def _model_problems(decl: EnvironmentDecl, model: mujoco.MjModel, obs_dim: int,
                    options: tuple[str, ...]) -> Problems:
    problems: Problems = []
    if decl.adversary is not None:
        component = kind_component(decl.adversary.kind)
        if component.validate is not None:
            ctx = ThreatContext(model=model, data=None, body_names=tuple(body_names(model)),
                                obs_dim=obs_dim, protagonist_action_dim=int(model.nu),
                                measure_observation_std=lambda: np.ones(obs_dim))
            params = decl.adversary
            if not isinstance(params, component.params):
                params = component.params.model_validate(params.model_dump(mode="json"))
            problems += [(("adversary", *path), message)
                         for path, message in component.validate(params, ctx)]
    return problems + perturbation_problems(model, decl.robustness, options)


def validate_dm_control(decl: EnvironmentDecl) -> Problems:
    problem = dm_control_env.task_problem(decl.task)
    if problem:
        return [(("task",), problem)]
    cls = _dm_class(decl.task)
    problems: Problems = [
        (("options", key), f"unknown option {key!r}{did_you_mean(key, cls.OPTIONS)}; options of "
         f"{decl.task}: " + ", ".join(f"{k} ({v})" for k, v in cls.OPTIONS.items()))
        for key in decl.options if key not in cls.OPTIONS
    ]
    start = decl.options.get("start", "suite")
    if start not in DmControlEnv.STARTS:
        problems.append((("options", "start"), f"start must be one of {', '.join(DmControlEnv.STARTS)}"
                         f"{did_you_mean(str(start), DmControlEnv.STARTS)}, got {start!r}"))
    elif start != "suite" and not decl.task.startswith("quadruped/"):
        problems.append((("options", "start"), "start is for quadruped tasks"))
    if cls is NavigationEnv and decl.options.get("wind") and decl.adversary is None:
        problems.append((("options", "wind"), "the wind needs an adversary: the bodies and axes it "
                         "pushes (e.g. every body: [y])"))
    winds = [n for n, p in decl.robustness.items() if p.kind == "option" and p.field == "wind"]
    if winds and not decl.options.get("wind"):
        problems += [(("robustness", n, "field"), "the wind option needs options.wind: true")
                     for n in winds]
    if cls is NavigationEnv and decl.options.get("wind") and decl.adversary is not None \
            and decl.adversary.kind != "force":
        problems.append((("adversary", "kind"), "the wind is a force adversary: kind: force"))
    return problems + _model_problems(decl, *_dm_model(decl.task), cls.options)


def validate_gymnasium(decl: EnvironmentDecl) -> Problems:
    problem = gymnasium_env.id_problem(decl.task)
    if problem:
        return [(("task",), problem)]
    try:
        model, obs_dim = _gym_model(decl.task, json.dumps(decl.options, sort_keys=True))
    except Exception as exc:  # gymnasium rejects bad options with assorted exception types
        return [(("options",), f"gymnasium {decl.task} rejects options {decl.options}: {exc}")]
    return _model_problems(decl, model, obs_dim, GymnasiumEnv.options)


def dm_control_max_reward(decl: EnvironmentDecl) -> float | None:
    """dm_control's suite rewards lie in [0, 1] (so do our pendulum's); the navigation task pays up to
    5 per step."""
    return REWARD_SCALE if decl.task == "quadruped/reach_goal" else 1.0


def build_dm_control(decl: EnvironmentDecl, horizon: int) -> TwoPlayerEnv:
    return _dm_class(decl.task)(decl, horizon)


def build_gymnasium(decl: EnvironmentDecl, horizon: int) -> TwoPlayerEnv:
    return GymnasiumEnv(decl, horizon)


def environment_components() -> list[EnvironmentComponent]:
    """The backends first, then every preset (dm_control, then gymnasium)."""
    components = [
        EnvironmentComponent(
            name="dm_control",
            description="any dm_control suite task ('domain/task') with a declared force adversary",
            defaults={"component": "dm_control"},
            build=build_dm_control, validate=validate_dm_control, tags=("dm_control", "backend"),
            max_reward_per_step=dm_control_max_reward,
        ),
        EnvironmentComponent(
            name="gymnasium",
            description="any gymnasium MuJoCo environment (its id) with a declared force adversary",
            defaults={"component": "gymnasium"},
            build=build_gymnasium, validate=validate_gymnasium, tags=("gymnasium", "backend"),
        ),
    ]
    for name, (defaults, description) in dm_control_presets().items():
        components.append(EnvironmentComponent(
            name=name, description=description, defaults=defaults, build=build_dm_control,
            validate=validate_dm_control, tags=("dm_control", "paper"),
            max_reward_per_step=dm_control_max_reward,
        ))
    for name, (defaults, description) in gymnasium_presets().items():
        components.append(EnvironmentComponent(
            name=name, description=description, defaults=defaults, build=build_gymnasium,
            validate=validate_gymnasium, tags=("gymnasium", "rarl"),
        ))
    return components
