"""The dm_control backend: a suite task (or one of ours) driven as a two-player environment.

One control step is the suite's own step (``before_step``, ``n_sub_steps`` physics steps,
``after_step``, reward, observation) without its TimeStep bookkeeping, and with the physics stepped
by the same MuJoCo calls as ``Physics.step`` (legacy step: mj_step2, mj_step, mj_step1) minus its
context-manager overhead; a new MuJoCo warning raises PhysicsError as there. The suite's time limit
is replaced by the horizon. The observation is the task's observation dict flattened in the task's key
order. ``reset(seed)`` reseeds the task's RandomState, which is all the randomness a suite task has.
"""

from __future__ import annotations

import types
from functools import cache

import mujoco
import numpy as np
from dm_control import suite
from dm_control.rl import control
from dm_control.suite.base import Task

from qarl_bench.api import EnvironmentDecl
from qarl_bench.envs.base import MujocoTwoPlayerEnv
from qarl_bench.envs.dm_tasks import EXTRA_TASKS, initial_start, upright_start
from qarl_bench.errors import UserError, did_you_mean

# Tasks ended early: quadruped episodes stop once the torso is no longer upright (PAPER.md).
UPRIGHT_TERMINATION = ("quadruped",)


@cache
def known_tasks() -> tuple[str, ...]:
    return tuple(sorted({f"{d}/{t}" for d, t in suite.ALL_TASKS} | set(EXTRA_TASKS)))


def task_problem(task: str) -> str | None:
    """None when ``task`` names a dm_control task, else a message listing the valid ones."""
    if task in known_tasks():
        return None
    domain = task.split("/", 1)[0]
    domains = sorted({t.split("/")[0] for t in known_tasks()})
    if domain in domains:
        valid = [t for t in known_tasks() if t.startswith(domain + "/")]
        return (f"unknown dm_control task {task!r}{did_you_mean(task, valid)}; tasks of {domain}: "
                + ", ".join(valid))
    return (f"unknown dm_control task {task!r}{did_you_mean(task, known_tasks())} (give "
            "'domain/task'); valid tasks: " + ", ".join(known_tasks()))


def load_suite_env(task: str, seed: int = 0) -> control.Environment:
    """The suite's Environment for 'domain/task' without a time limit."""
    problem = task_problem(task)
    if problem:
        raise UserError(problem)
    if task in EXTRA_TASKS:
        return EXTRA_TASKS[task](random=seed)
    domain, name = task.split("/")
    return suite.load(domain, name, task_kwargs={"random": seed, "time_limit": float("inf")})


def flatten(observation) -> np.ndarray:
    return np.concatenate([np.ravel(v) for v in observation.values()], dtype=np.float64)


def _flattener(observation):
    """The cheapest flattening that gives ``flatten``'s result for this task's observations."""
    values = list(observation.values())
    if all(isinstance(v, np.ndarray) and v.ndim == 1 and v.dtype == np.float64 for v in values):
        return lambda obs: np.concatenate([*obs.values()])
    return flatten


class DmControlEnv(MujocoTwoPlayerEnv):
    OPTIONS = {
        "upright_termination": "end the episode once the torso's upright <= this value "
                               "(quadruped default 0.0; null: never)",
        "start": "quadruped: how an episode starts: 'initial' (the model's initial pose: upright at "
                 "the origin, facing +x, as the QARL code starts it; the presets' choice), 'upright' "
                 "(upright at the origin, random heading) or 'suite' (the task's own start; walk/run: a "
                 "random 3-D orientation, so with upright termination about half the episodes end at "
                 "the first step; the default of a plain dm_control entry)",
    }
    STARTS = ("suite", "upright", "initial")

    def __init__(self, decl: EnvironmentDecl, horizon: int):
        unknown = sorted(set(decl.options) - set(self.OPTIONS))
        if unknown:
            raise UserError(f"unknown dm_control option(s) {unknown}; valid: {sorted(self.OPTIONS)}")
        self._env = load_suite_env(decl.task)
        self.physics = self._env.physics
        self.task: Task = self._env.task
        self._n_sub_steps = self._env._n_sub_steps
        # Only tasks that override it can end an episode; skipping the call saves a step's overhead.
        self._termination = type(self.task).get_termination is not Task.get_termination
        domain = decl.task.split("/")[0]
        start = decl.options.get("start", "suite")
        if start not in self.STARTS:
            raise UserError(f"options.start must be one of {', '.join(self.STARTS)}, got {start!r}")
        if start != "suite":
            if domain != "quadruped":
                raise UserError("options.start is for quadruped tasks")
            begin = upright_start if start == "upright" else initial_start
            self.task.initialize_episode = types.MethodType(begin, self.task)
        default = 0.0 if domain in UPRIGHT_TERMINATION else None
        self._upright_below = decl.options.get("upright_termination", default)
        spec = self._env.action_spec()
        first = self.task.get_observation(self.physics)
        self._flatten = _flattener(first)
        obs = flatten(first)
        self._legacy_step = self.physics.legacy_step
        self._warnings = self.physics.data.ptr.warning.number
        self._setup(
            decl, horizon, self.physics.model.ptr, self.physics.data.ptr, obs.size,
            spec.minimum, spec.maximum,
            terminates_early=self._termination or self._upright_below is not None,
            adversary_axes=self._adversary_axes(),
        )

    def _adversary_axes(self) -> tuple[str, ...] | None:
        return None  # the declared force adversary's

    def _reset_sim(self, seed: int) -> np.ndarray:
        self.task.random.seed(seed)
        obs = flatten(self._env.reset().observation)
        self._warnings_seen = self._warnings.tobytes()
        return obs

    def _physics_step(self) -> None:
        model, data, n = self.model, self.data, self._n_sub_steps
        if not self._legacy_step:
            mujoco.mj_step(model, data, n)
        elif model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4:
            mujoco.mj_step2(model, data)
            if n > 1:
                mujoco.mj_step(model, data, n - 1)
            mujoco.mj_step1(model, data)
        else:
            mujoco.mj_step(model, data, n)
            mujoco.mj_step1(model, data)
        if self._warnings.tobytes() != self._warnings_seen:
            self._warnings_seen = self._warnings.tobytes()
            raise control.PhysicsError(f"{self.decl.id}: MuJoCo warning(s) "
                                       f"{self._warnings.tolist()} (unstable simulation)")

    def _step_sim(self, action: np.ndarray) -> tuple[np.ndarray, float, bool]:
        task, physics = self.task, self.physics
        task.before_step(action, physics)
        self._physics_step()
        task.after_step(physics)
        reward = float(task.get_reward(physics))
        obs = self._flatten(task.get_observation(physics))
        terminated = self._termination and task.get_termination(physics) is not None
        if self._upright_below is not None:
            terminated = terminated or physics.torso_upright() <= self._upright_below
        return obs, reward, bool(terminated)

    def close(self) -> None:
        self._env.close()
