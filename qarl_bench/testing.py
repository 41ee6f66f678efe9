"""Conformance checks and pytest fixtures for plugin authors (and for the built-ins, which pass them).

Enable the fixtures in one line, in a test module or a ``conftest.py``::

    pytest_plugins = ["qarl_bench.testing"]

then check a component the way the host will drive it::

    from qarl_bench.testing import check_algorithm

    def test_conforms(qarl_registry):
        registry = qarl_registry(my_plugin)          # only your plugin's components
        check_algorithm(registry.get("algorithm", "my-sac"))

``check_algorithm`` trains a tiny budget on a real task (cartpole-swingup, horizon 30, 3 iterations),
as the worker does, and asserts: params and capabilities are declared (every field described, the
defaults valid); it trains (finite curve scalars, counters with ``env_steps`` as the budget says and
``updates`` > 0 when it declares an update rate, the trained policy differs from the untrained one);
a checkpoint written after iteration 1 and loaded into a fresh agent ends exactly as an
uninterrupted run (curves, counters, state and actions); the same seeds give the same results; a
seed's results do not depend on its batch mates (``seed_batching``); the evaluation policies return
actions of the right shape in [-1, 1], deterministic ones reproducibly. ``check_environment`` checks
an environment component (spec, seeding, truncation, the adversary's effect, exact restore of
perturbed physics, located validate errors); ``check_curriculum`` and ``check_metric`` do the same
for the other kinds. Every check raises ``AssertionError`` with what differed.

``PointMass`` (a tiny two-player task with a known answer), ``toy_context`` (an AgentContext over
it) and ``same_state`` (where two state dicts differ, bit for bit) serve unit tests of SAC-family
agents that need no MuJoCo.

A plugin's environment is found through ``Setup(task=..., registry=registry_of(my_env_plugin))``
(or the ``registry`` argument of ``make_context``, ``environment_decl``, ``env_factory`` and
``check_algorithm``); the built-ins and installed plugins are searched after it.
"""

from __future__ import annotations

import dataclasses
import io
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
import pytest

from qarl_bench.api import (
    AgentContext,
    AlgorithmComponent,
    Budget,
    Capabilities,
    CurriculumComponent,
    CurriculumContext,
    EnvSpec,
    MetricComponent,
    Params,
    TwoPlayerEnv,
)
from qarl_bench.conformance import (  # noqa: F401 - check_environment is part of this kit
    _environments,
    check_environment,
    env_factory,
    environment_decl,
    installed_registry,
    registry_of,
)
from qarl_bench.registry import Registry

TINY_SAC = dict(hidden=(16,), batch_size=16, learning_starts=16, actor_starts=16)
"""Small networks and early learning, for every params model that has these SAC fields."""


@dataclass(frozen=True)
class Setup:
    """The tiny trial every check runs: a real task, a short horizon, a few iterations.

    ``task``: a registered environment (a preset, a plugin's, or "dm_control:domain/task");
    ``registry``: where a plugin's environment is found (e.g. ``registry_of(my_env_plugin)``); the
    built-ins, then installed and local plugins, are searched after it."""

    task: str = "cartpole-swingup"
    horizon: int = 30
    iterations: int = 3
    episodes_per_phase: int = 1
    seeds: tuple[int, ...] = (0, 1)
    registry: Registry | None = None


# --------------------------------------------------------------------------------------------------
# Building blocks (also the fixtures' bodies)
# --------------------------------------------------------------------------------------------------


def make_context(setup: Setup = Setup(), *, seeds: Sequence[int] | None = None,
                 curriculum: Callable[[], Any] | None = None, registry: Registry | None = None,
                 **overrides: Any) -> AgentContext:
    """An AgentContext for ``setup``'s task as the worker builds it (robustness and declaration
    included); ``registry``: where the task is found before ``setup.registry`` and the built-ins;
    keyword arguments replace fields (e.g. ``device="cuda"``)."""
    view = _environments(registry, setup.registry)
    decl = environment_decl(setup.task, view)
    make_env = env_factory(setup.task, setup.horizon, view)
    probe = make_env()
    spec = probe.spec
    probe.close()
    ctx = AgentContext(
        spec=spec, make_env=make_env, seeds=list(setup.seeds if seeds is None else seeds),
        budget=Budget(setup.iterations, setup.episodes_per_phase, setup.horizon),
        curriculum=curriculum, robustness=dict(decl.robustness), environment=decl,
    )
    return dataclasses.replace(ctx, **overrides) if overrides else ctx


def tiny_params(component: AlgorithmComponent | CurriculumComponent, **overrides: Any) -> Params:
    """The component's params with TINY_SAC where it has those fields, then ``overrides``."""
    fields = component.params.model_fields
    return component.params(**{**{k: v for k, v in TINY_SAC.items() if k in fields}, **overrides})


def curriculum_factory(component: AlgorithmComponent, setup: Setup, spec: Any,
                       registry: Registry | None = None) -> Callable[[], Any] | None:
    """The default curriculum of an algorithm that uses one (as resolve picks it), or None."""
    caps = component.capabilities
    if not (caps.uses_curriculum and caps.default_curriculum):
        return None
    name = caps.default_curriculum
    teacher = (registry.find("curriculum", name) if registry else None) \
        or installed_registry().get("curriculum", name)
    cctx = CurriculumContext(setup.iterations, setup.episodes_per_phase, spec.gamma, setup.horizon)
    return partial(teacher.build, teacher.params(), cctx)


# --------------------------------------------------------------------------------------------------
# Algorithms
# --------------------------------------------------------------------------------------------------


def assert_same(a: Any, b: Any, where: str = "state") -> None:
    """Exact equality of nested checkpoint contents (tensors, arrays, RNG states, numbers)."""
    import torch

    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and torch.equal(a, b), where
    elif isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    else:
        np.testing.assert_equal(a, b, err_msg=where)


def check_declared(component: AlgorithmComponent) -> None:
    """Name, description, a Params model that forbids unknown keys with every field described and
    valid defaults, Capabilities, and an update rate the plan can use."""
    assert component.name and component.description, "name and description are required"
    assert isinstance(component.params, type) and issubclass(component.params, Params), \
        "params must be a subclass of qarl_bench.Params"
    assert component.params.model_config.get("extra") == "forbid", "params must forbid unknown keys"
    undocumented = [n for n, f in component.params.model_fields.items() if not f.description]
    assert not undocumented, f"params fields without a description: {undocumented}"
    defaults = component.params()
    caps = component.capabilities
    assert isinstance(caps, Capabilities), "capabilities must be a qarl_bench.Capabilities"
    assert caps.phases_per_iteration >= 1 and caps.updates_per_env_step >= 0
    if component.update_rate is not None:
        rate = component.update_rate(defaults)
        assert np.isfinite(rate) and rate >= 0, f"update_rate(defaults) = {rate}"
    if caps.curriculum_required or caps.default_curriculum:
        assert caps.uses_curriculum, "a (default or required) curriculum needs uses_curriculum=True"
    assert callable(component.build)


def _curve(agent, envs, iteration: int) -> np.ndarray:
    from qarl_bench.run.rollout import run_episodes

    k = len(agent.counters())
    seeds = np.full((k, 1), 1000 + iteration)
    protagonist = agent.curve_protagonist()
    nominal = run_episodes(envs[:k], protagonist, None, seeds, deterministic=False)
    adversary = agent.curve_adversary()
    if adversary is None:
        return nominal
    return np.concatenate([nominal, run_episodes(envs[:k], protagonist, adversary, seeds,
                                                 deterministic=False)], axis=1)


def _train(agent, envs, iterations) -> list[Any]:
    """What the worker records per iteration: the curve scalars, curve episodes and counters."""
    out = []
    for it in iterations:
        records = agent.train_iteration(it)
        out.append((records, _curve(agent, envs, it), agent.counters()))
    return out


def _actions(agent, obs_dim: int, deterministic: bool) -> list[np.ndarray]:
    k = len(agent.counters())
    obs = np.tile(np.linspace(-0.5, 0.5, obs_dim), (k, 1))
    return [p.act(obs, deterministic) for p in (agent.protagonist(), agent.adversary())
            if p is not None]


def _checkpoint_roundtrip(state: dict[str, Any]) -> dict[str, Any]:
    """The worker's serialisation: torch.save, then torch.load(map_location="cpu", weights_only=True)
    (a checkpoint holding anything but tensors, numbers, strings and containers is refused)."""
    import torch

    buffer = io.BytesIO()
    torch.save({"agent": state}, buffer)
    buffer.seek(0)
    return torch.load(buffer, map_location="cpu", weights_only=True)["agent"]


def check_algorithm(component: AlgorithmComponent, params: Params | None = None,
                    setup: Setup = Setup(), registry: Registry | None = None,
                    batch_rtol: float = 0.0) -> None:
    """Every conformance check of an algorithm (see the module's docstring).

    ``params``: default ``tiny_params(component)``. ``registry``: where a default curriculum and the
    setup's task are found (then ``setup.registry``, the built-ins, installed plugins).
    ``batch_rtol``: a seed trained alone must give the numbers it gives in a batch; the kit's kernels
    are exact whatever K is (0, the default); a plugin with batched kernels of its own that round
    differently for another K may allow this relative tolerance. Every other
    comparison is exact."""
    check_declared(component)
    caps = component.capabilities
    params = params if params is not None else tiny_params(component)
    seeds = list(setup.seeds) if caps.seed_batching else list(setup.seeds[:1])
    base = make_context(setup, seeds=seeds, registry=registry)
    curriculum = curriculum_factory(component, setup, base.spec, registry)
    spec = base.spec

    def build(with_seeds: Sequence[int] = seeds):
        return component.build(params, dataclasses.replace(base, seeds=list(with_seeds),
                                                           curriculum=curriculum))

    envs = [base.make_env() for _ in seeds]
    try:
        straight_agent = build()
        untrained = _actions(straight_agent, spec.obs_dim, deterministic=True)
        straight = _train(straight_agent, envs, range(setup.iterations))

        # trains: finite curve scalars and the counters the budget says
        steps = caps.phases_per_iteration * setup.episodes_per_phase * setup.horizon * setup.iterations
        counters = straight_agent.counters()
        assert len(counters) == len(seeds), "counters(): one dict per seed"
        for c in counters:
            assert {"env_steps", "updates"} <= set(c), f"counters() keys: {sorted(c)}"
            assert c["env_steps"] == steps, (f"env_steps {c['env_steps']} != phases_per_iteration x "
                                             f"episodes_per_phase x horizon x iterations = {steps}")
        rate = component.update_rate(params) if component.update_rate else caps.updates_per_env_step
        if rate > 0:
            assert all(c["updates"] > 0 for c in counters), "declares updates but made none"
            trained = _actions(straight_agent, spec.obs_dim, deterministic=True)
            assert not all(np.array_equal(a, b) for a, b in zip(untrained, trained, strict=True)), \
                "the trained policy acts exactly as the untrained one"
        for records, returns, _ in straight:
            assert len(records) == len(seeds), "train_iteration: one dict of scalars per seed"
            assert np.isfinite(returns).all(), "evaluation returns are not finite"
            for row in records:
                bad = {k: v for k, v in row.items() if not np.isfinite(float(v))}
                assert not bad, f"curve scalars that are not finite: {bad}"

        # deterministic by seed, and a checkpoint at an iteration boundary resumes bit for bit
        first = build()
        before = _train(first, envs, range(setup.iterations - 1))
        np.testing.assert_equal(before, straight[:-1], err_msg="the same seeds gave other results")
        state = _checkpoint_roundtrip(first.state_dict())
        del first
        resumed = build()
        resumed.load_state_dict(state)
        after = _train(resumed, envs, [setup.iterations - 1])
        np.testing.assert_equal(after, straight[-1:],
                                err_msg="a resumed run ended differently from an uninterrupted one")
        assert_same(resumed.state_dict(), straight_agent.state_dict())
        for deterministic in (True, False):
            np.testing.assert_equal(_actions(resumed, spec.obs_dim, deterministic),
                                    _actions(straight_agent, spec.obs_dim, deterministic),
                                    err_msg="resumed policies act differently")

        # independent of batch mates: the last seed trained alone ends as it did in the batch
        if caps.seed_batching and len(seeds) > 1:
            alone_agent = build(seeds[-1:])
            alone = _train(alone_agent, envs[-1:], range(setup.iterations))
            for it, ((rec_b, ret_b, _), (rec_a, ret_a, _)) in enumerate(zip(straight, alone, strict=True)):
                where = f"iteration {it}: seed {seeds[-1]} alone differs from it in a batch"
                assert rec_a[0].keys() == rec_b[-1].keys(), where
                for key in rec_a[0]:
                    np.testing.assert_allclose(rec_a[0][key], rec_b[-1][key], rtol=batch_rtol,
                                               atol=batch_rtol, err_msg=f"{where} ({key})")
                np.testing.assert_allclose(ret_a[0], ret_b[-1], rtol=batch_rtol, atol=batch_rtol,
                                           err_msg=where)
        # last: stochastic actions draw from the evaluation streams
        check_policies(straight_agent, spec, caps)
    finally:
        for env in envs:
            env.close()


def check_policies(agent, spec, caps: Capabilities) -> None:
    """The evaluation policies: (K, action_dim) in [-1, 1]; deterministic ones reproducible."""
    k = len(agent.counters())
    obs = np.tile(np.linspace(-0.5, 0.5, spec.obs_dim), (k, 1))
    players = [("protagonist", agent.protagonist(), spec.protagonist_action_dim)]
    adversary = agent.adversary()
    if caps.needs_adversary:
        assert adversary is not None, "needs_adversary=True, but adversary() is None"
    if adversary is not None:
        players.append(("adversary", adversary, spec.adversary_action_dim))
    curve = agent.curve_adversary()
    if curve is not None:
        players.append(("curve_adversary", curve, spec.adversary_action_dim))
    for role, policy, dim in players:
        for deterministic in (True, False):
            a = np.asarray(policy.act(obs, deterministic))
            assert a.shape == (k, dim), f"{role}.act: shape {a.shape}, expected {(k, dim)}"
            assert np.isfinite(a).all() and np.all(np.abs(a) <= 1.0), f"{role}.act: outside [-1, 1]"
        np.testing.assert_equal(policy.act(obs, True), policy.act(obs, True),
                                err_msg=f"{role}: deterministic actions differ between calls")


# --------------------------------------------------------------------------------------------------
# Curricula and metrics
# --------------------------------------------------------------------------------------------------


TINY_CURRICULUM = CurriculumContext(iterations=5, episodes_per_phase=3, gamma=0.99, horizon=30)


def check_curriculum(component: CurriculumComponent, params: Params | None = None,
                     ctx: CurriculumContext = TINY_CURRICULUM) -> None:
    """A curriculum samples (n,) finite values, observes, moves with end_iteration (0-based), logs
    scalars, and its state_dict restores it exactly (the same samples from the same stream)."""
    assert component.name and component.description
    assert issubclass(component.params, Params)
    params = params if params is not None else component.params()
    a, b = component.build(params, ctx), component.build(params, ctx)
    rng = np.random.default_rng(0)
    for iteration in range(2):
        values = np.asarray(a.sample(ctx.episodes_per_phase, rng), dtype=float)
        assert values.shape == (ctx.episodes_per_phase,), f"sample(n): shape {values.shape}"
        assert np.isfinite(values).all()
        a.observe(np.concatenate([values, values]), np.linspace(0, 50, 2 * len(values)))
        a.end_iteration(iteration)
    state = a.log_state()
    assert isinstance(state, dict) and all(np.isfinite(float(v)) for v in state.values())
    assert np.isfinite(float(a.mean()))
    b.load_state_dict(_checkpoint_roundtrip(a.state_dict()))
    assert a.log_state() == b.log_state() and a.mean() == b.mean()
    ra, rb = np.random.default_rng(7), np.random.default_rng(7)
    np.testing.assert_equal(a.sample(4, ra), b.sample(4, rb))


def check_metric(component: MetricComponent) -> None:
    """A metric reduces the last axis to finite numbers: (n,) -> float and (reps, n) -> (reps,) over
    seeds; (n_seeds, episodes) -> float over returns."""
    assert component.name and component.description and callable(component.fn)
    assert component.over in ("seeds", "returns")
    x = np.array([1.0, 4.0, 2.0, 8.0, 5.0])
    if component.over == "seeds":
        value = float(component.fn(x))
        assert np.isfinite(value), f"fn(scores) = {value}"
        reps = np.asarray(component.fn(np.stack([x, x[::-1] * 2])))
        assert reps.shape == (2,), f"fn on (reps, n) must give (reps,), got {reps.shape}"
    else:
        value = float(component.fn(np.stack([x, x + 1])))
        assert np.isfinite(value), f"fn(returns) = {value}"


# --------------------------------------------------------------------------------------------------
# A tiny two-player environment with a known answer, for tests of SAC-family algorithms: a point on a
# line, x' = x + dt * (u + bound * f), protagonist action u, adversary force f, both in [-1, 1].
# Reward 1 - min(x^2, 1): the protagonist wants x = 0, the adversary wants it away. With ``escape``
# set, the episode terminates once |x| > escape (to exercise early termination).
# --------------------------------------------------------------------------------------------------


class PointMass(TwoPlayerEnv):
    def __init__(
        self, horizon: int = 20, bound: float = 0.5, dt: float = 0.2, escape: float | None = None,
        gamma: float = 0.99,
    ):
        self.spec = EnvSpec(
            obs_dim=1, protagonist_action_dim=1, adversary_action_dim=1, horizon=horizon,
            gamma=gamma, adversary_axes=("point:x",), adversary_bounds=(bound,),
            terminates_early=escape is not None,
        )
        self.bound, self.dt, self.escape = bound, dt, escape
        self.nominal_dt = dt
        self.x, self.t = 0.0, 0

    def reset(self, seed: int) -> np.ndarray:
        self.x = float(np.random.default_rng(seed).uniform(-1.0, 1.0))
        self.t = 0
        return np.array([self.x])

    def step(self, protagonist_action, adversary_action):
        u = float(np.clip(protagonist_action[0], -1, 1))
        f = 0.0 if adversary_action is None else float(np.clip(adversary_action[0], -1, 1))
        self.x += self.dt * (u + self.bound * f)
        self.t += 1
        reward = 1.0 - min(self.x**2, 1.0)
        terminated = self.escape is not None and abs(self.x) > self.escape
        truncated = not terminated and self.t >= self.spec.horizon
        return np.array([self.x]), reward, terminated, truncated

    def perturb(self, values: Mapping[str, float]) -> None:
        self.dt = float(values.get("dt", self.dt))

    def restore(self) -> None:
        self.dt = self.nominal_dt


def toy_context(
    seeds=(0,), iterations: int = 3, episodes: int = 2, horizon: int = 20, curriculum=None,
    **env_kw,
):
    """An AgentContext over PointMass environments (for tests of SAC-family agents)."""
    def make():
        return PointMass(horizon=horizon, **env_kw)

    return AgentContext(spec=make().spec, make_env=make, seeds=list(seeds),
                        budget=Budget(iterations, episodes, horizon), curriculum=curriculum)


def same_state(a, b, path: str = "") -> list[str]:
    """Where two (nested) state dicts differ: tensors bit for bit, everything else by ==."""
    import torch

    if isinstance(a, dict):
        if set(a) != set(b):
            return [f"{path}: keys {sorted(set(a) ^ set(b))}"]
        return [d for key in a for d in same_state(a[key], b[key], f"{path}/{key}")]
    if isinstance(a, list | tuple):
        if len(a) != len(b):
            return [f"{path}: lengths {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in same_state(x, y, f"{path}[{i}]")]
    if isinstance(a, torch.Tensor):
        return [] if a.shape == b.shape and torch.equal(a, b) else [path]
    if isinstance(a, np.ndarray):
        return [] if np.array_equal(a, b) else [path]
    return [] if a == b else [path]


# --------------------------------------------------------------------------------------------------
# pytest fixtures (``pytest_plugins = ["qarl_bench.testing"]``)
# --------------------------------------------------------------------------------------------------


@pytest.fixture
def qarl_setup() -> Setup:
    """The tiny trial of the checks; override this fixture to change task, horizon or seeds."""
    return Setup()


@pytest.fixture
def qarl_make_env(qarl_setup: Setup) -> Callable[[], TwoPlayerEnv]:
    """``make_env`` for the setup's task: each call builds a fresh two-player environment."""
    return env_factory(qarl_setup.task, qarl_setup.horizon, qarl_setup.registry)


@pytest.fixture
def qarl_env(qarl_make_env):
    """One environment of the setup's task, closed after the test."""
    env = qarl_make_env()
    yield env
    env.close()


@pytest.fixture
def qarl_context(qarl_setup: Setup) -> Callable[..., AgentContext]:
    """``qarl_context(seeds=..., curriculum=..., **fields)`` -> an AgentContext as the worker builds."""
    return partial(make_context, qarl_setup)


@pytest.fixture
def qarl_registry() -> Callable[..., Registry]:
    """``qarl_registry(*plugins)`` -> a registry holding only those plugins' components."""
    return registry_of
