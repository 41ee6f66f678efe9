"""The environment half of ``qarl_bench.testing``: finding a task by name (a preset, a plugin's, or
"dm_control:domain/task") as a suite resolves it, and ``check_environment``, the conformance check of
an environment component. Import them from ``qarl_bench.testing``."""

from __future__ import annotations

import inspect
import types
from collections.abc import Callable, Mapping, Sequence
from functools import cache, partial
from typing import Any

import numpy as np

from qarl_bench.api import EnvironmentComponent, EnvironmentDecl, EnvSpec, TwoPlayerEnv
from qarl_bench.errors import UserError, did_you_mean
from qarl_bench.registry import HOOK_ORDER, EnvironmentTarget, Registry, build_registry, environment_target


def registry_of(*plugins: Any, builtins: bool = False) -> Registry:
    """A registry holding only the components of ``plugins`` (modules, objects with hookimpls, or
    ``@hookimpl`` functions themselves);
    ``builtins=True`` adds the built-ins first (what ``resolve_file(..., registry=)`` needs to find
    environments). Installed and local plugins are never loaded, so a test sees only its own."""
    import importlib

    import pluggy

    from qarl_bench import hookspecs
    from qarl_bench.registry import BUILTINS

    pm = pluggy.PluginManager("qarl_bench")
    pm.add_hookspecs(hookspecs)
    if builtins:
        for name in BUILTINS:
            pm.register(importlib.import_module(name), name=name)
    for plugin in plugins:
        if inspect.isfunction(plugin):  # a hook function itself, e.g. registry_of(register_environments)
            plugin = types.SimpleNamespace(**{plugin.__name__: plugin})
        pm.register(plugin)
    pm.check_pending()
    registry = Registry()
    for hook in HOOK_ORDER:
        for impl in getattr(pm.hook, hook).get_hookimpls():
            impl.function(registry=registry.registrar(getattr(impl.plugin, "__name__", impl.plugin_name)))
    return registry


@cache
def installed_registry() -> Registry:
    """Every source's components (``build_registry``: the built-ins, installed and local plugins),
    loaded once per test process: where a check looks up what the registry it was given lacks."""
    return build_registry()


@cache
def _builtin_environments() -> Registry:
    import importlib

    return registry_of(importlib.import_module("qarl_bench.builtins.environments"))


def _environments(*registries: Registry | None) -> Registry:
    """One registry of the environments of ``registries`` (first wins), then the built-ins'."""
    view = Registry()
    for source in (*registries, _builtin_environments()):
        if source is not None:
            for name, entry in source._entries["environment"].items():
                view._entries["environment"].setdefault(name, entry)
    return view


def _target(name: str, view: Registry) -> tuple[EnvironmentComponent, EnvironmentTarget]:
    """The component named ``name`` and who builds it; installed and local plugins are loaded only
    when ``view`` lacks what is needed."""
    component = view.find("environment", name)
    if component is None:
        component = installed_registry().find("environment", name)
    if component is None:
        known = view.names("environment")
        raise UserError(f"unknown environment {name!r}{did_you_mean(name, known)}: a plugin's "
                        "environment needs registry=registry_of(plugin) (or Setup(registry=...)), "
                        "or its package installed; known: " + ", ".join(known))
    try:
        return component, environment_target(view, component)
    except UserError:  # its backend comes from an installed or local plugin
        return component, environment_target(view, component, fallback=installed_registry())


def _resolve(task: str, registry: Registry | None,
             overrides: dict[str, Any]) -> tuple[EnvironmentDecl, EnvironmentTarget]:
    view = _environments(registry)
    if ":" in task:
        backend, name = task.split(":", 1)
        defaults: dict[str, Any] = {"component": backend, "task": name}
        _, target = _target(backend, view)
    else:
        component, target = _target(task, view)
        defaults = dict(component.defaults)
    decl = EnvironmentDecl.model_validate({"id": task, **defaults, **overrides,
                                           "component": target.component})
    return decl, target


def environment_decl(task: str = "cartpole-swingup", registry: Registry | None = None,
                     **overrides: Any) -> EnvironmentDecl:
    """The resolved declaration of a preset, a plugin's environment (found in ``registry``, then the
    built-ins and installed plugins) or "dm_control:domain/task", overridden key by key, with the
    ``component`` that builds it, as a suite resolves it."""
    return _resolve(task, registry, overrides)[0]


def env_factory(task: str = "cartpole-swingup", horizon: int = 30, registry: Registry | None = None,
                **overrides: Any) -> Callable[[], TwoPlayerEnv]:
    """A ``make_env`` as the host hands it: each call builds a fresh environment of the task (after
    its component's ``validate``, as ``qarl-bench validate`` runs it: problems raise ``UserError``)."""
    decl, target = _resolve(task, registry, overrides)
    problems = target.validate(decl) if target.validate else []
    if problems:
        raise UserError(f"{task}: " + "; ".join(f"{'.'.join(map(str, p))}: {m}" for p, m in problems))
    return partial(target.builder.build, decl, horizon)


# --------------------------------------------------------------------------------------------------
# Environments
# --------------------------------------------------------------------------------------------------


def _episode(env: TwoPlayerEnv, seed: int, steps: int, adversary: float | None = None) -> tuple:
    """One episode of at most ``steps`` steps with the protagonist's actions drawn from a stream of
    ``seed``, the adversary None or every axis at ``adversary``: (observations, rewards, flags)."""
    spec = env.spec
    rng = np.random.default_rng([seed, 77])
    obs = [np.asarray(env.reset(seed))]
    rewards, flags = [], []
    for _ in range(steps):
        push = None if adversary is None else np.full(spec.adversary_action_dim, float(adversary))
        o, r, terminated, truncated = env.step(rng.uniform(-1, 1, spec.protagonist_action_dim), push)
        obs.append(np.asarray(o))
        rewards.append(float(r))
        flags.append((bool(terminated), bool(truncated)))
        if terminated or truncated:
            break
    return np.stack(obs), np.asarray(rewards), flags


def _same(a: tuple, b: tuple) -> bool:
    return len(a[2]) == len(b[2]) and a[2] == b[2] and np.array_equal(a[0], b[0]) \
        and np.array_equal(a[1], b[1])


def _suite_problems(component: EnvironmentComponent, view: Registry, entry: str) -> list[Any]:
    """The located problems of a one-environment suite whose entry is ``entry`` (YAML lines)."""
    import tempfile
    from pathlib import Path

    from qarl_bench.errors import SuiteError
    from qarl_bench.suite.resolve import resolve_file

    registry = registry_of(builtins=True)
    if registry.find("environment", component.name) is None:
        registry.add("environment", component, "<check_environment>")
    for name, entry_ in view._entries["environment"].items():  # a backend from another plugin
        registry._entries["environment"].setdefault(name, entry_)
    text = f"name: check\nseeds: 1\nenvironments:\n{entry}algorithms: [random]\n"
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "suite.yaml"
        path.write_text(text)
        try:
            resolve_file(path, registry=registry)
        except SuiteError as exc:
            return list(exc.problems)
    return []


def check_environment(component: EnvironmentComponent, registry: Registry | None = None, *,
                      horizon: int = 30, seeds: Sequence[int] = (0, 1), random_starts: bool = True,
                      **overrides: Any) -> None:
    """Every conformance check of an environment component, on its defaults (``overrides`` replace
    keys of the declaration, as a suite entry does), with episodes of ``horizon`` steps:

    - declared: name, description, defaults a partial declaration that validates, tags; its own
      ``validate`` (or its backend's) finds no problem in its defaults;
    - spec: an ``EnvSpec`` whose dimensions match what ``reset`` and ``step`` return (float64
      observations, finite rewards, at most ``max_reward_per_step``), the horizon and gamma of the
      declaration, one axis name (and one bound, if any) per adversary dimension (none without an
      adversary);
    - seeding: ``reset(seed)`` with the same actions repeats an episode exactly, in the same and in a
      fresh environment; different ``seeds`` start differently (``random_starts=False``: not asked);
    - truncation: ``truncated`` first at step ``horizon``, ``terminated`` only if
      ``spec.terminates_early``;
    - the adversary: a zero adversary is exactly no adversary, a full one changes the episode, and
      ``reset`` clears its force;
    - robustness: each parameter's two ends give different episodes (without the adversary or
      against the full one), perturbing twice to the same value equals once (values are set, not
      compounded), and ``restore()`` gives back exactly the nominal episodes (each parameter alone
      and all at once);
    - located validate errors: in a suite, an unknown adversary body and an unknown robustness body
      are each reported at their own line (FILE:LINE:COL), not at the entry.

    ``registry``: where the component's backend is found (then the built-ins, installed plugins)."""
    assert component.name and component.description, "name and description are required"
    assert isinstance(component.defaults, Mapping), "defaults must be a mapping (a partial declaration)"
    assert isinstance(component.tags, tuple) and all(isinstance(t, str) for t in component.tags), \
        "tags must be a tuple of strings"
    assert component.build is not None or "component" in component.defaults, \
        "build=None needs defaults['component'] naming the backend that builds it"
    view = _environments(registry)
    view._entries["environment"].pop(component.name, None)
    view.add("environment", component, "<check_environment>")
    decl, target = _resolve(component.name, view, overrides)
    assert callable(target.builder.build), f"{target.component!r} has no build"
    problems = target.validate(decl) if target.validate else []
    assert not problems, f"validate() of its own defaults: {problems}"
    expected_horizon = decl.horizon or horizon
    bound = target.max_reward_per_step(decl) if target.max_reward_per_step else None

    def make() -> TwoPlayerEnv:
        return target.builder.build(decl, horizon)

    env, other = make(), make()
    try:
        spec = env.spec
        assert isinstance(spec, EnvSpec), f"spec must be a qarl_bench.EnvSpec, got {type(spec)}"
        assert spec.obs_dim > 0 and spec.protagonist_action_dim > 0, f"empty dimensions: {spec}"
        assert spec.horizon == expected_horizon, f"spec.horizon {spec.horizon} != {expected_horizon}"
        assert spec.gamma == decl.gamma, f"spec.gamma {spec.gamma} != the declaration's {decl.gamma}"
        if decl.adversary is None:
            assert spec.adversary_action_dim == 0, "no adversary declared, but adversary_action_dim > 0"
        else:
            assert spec.adversary_action_dim > 0, "an adversary is declared, but adversary_action_dim = 0"
            assert len(spec.adversary_axes) == spec.adversary_action_dim, \
                f"adversary_axes {spec.adversary_axes}: one 'body:axis' per adversary dimension"
            assert len(spec.adversary_bounds) in (0, spec.adversary_action_dim), \
                f"adversary_bounds {spec.adversary_bounds}: one bound per adversary dimension (or none)"
        nominal = _episode(env, seeds[0], expected_horizon + 1)
        obs, rewards, flags = nominal
        assert obs.shape[1:] == (spec.obs_dim,) and obs.dtype == np.float64, \
            f"observations {obs.dtype} {obs.shape[1:]}, expected float64 ({spec.obs_dim},)"
        assert np.isfinite(obs).all() and np.isfinite(rewards).all(), "non-finite observation or reward"
        if bound is not None:
            assert rewards.max() <= bound + 1e-9, f"reward {rewards.max()} > max_reward_per_step {bound}"

        # truncation at the horizon
        ends = [i for i, (term, trunc) in enumerate(flags) if term or trunc]
        assert ends, f"no episode end within {expected_horizon + 1} steps"
        terminated, truncated = flags[ends[0]]
        if terminated:
            assert spec.terminates_early, "terminated before the horizon, but spec.terminates_early is False"
        else:
            assert ends[0] + 1 == expected_horizon, \
                f"truncated after {ends[0] + 1} steps, the horizon is {expected_horizon}"

        # seeding
        assert _same(_episode(env, seeds[0], expected_horizon), nominal), \
            "reset(seed) with the same actions did not repeat the episode"
        assert _same(_episode(other, seeds[0], expected_horizon), nominal), \
            "a fresh environment gave another episode for the same seed and actions"
        if random_starts and len(seeds) > 1:
            starts = [_episode(env, s, 1)[0][0] for s in seeds]
            assert not any(np.array_equal(starts[0], x) for x in starts[1:]), \
                f"seeds {list(seeds)} start identically: reset(seed) ignores its seed"

        # the adversary
        if spec.adversary_action_dim:
            assert _same(_episode(env, seeds[0], expected_horizon, adversary=0.0), nominal), \
                "a zero adversary action changed the episode (it must be exactly no adversary)"
            pushed = _episode(env, seeds[0], expected_horizon, adversary=1.0)
            assert not _same(pushed, nominal), "the full adversary (every axis at 1) changed nothing"
            assert _same(_episode(env, seeds[0], expected_horizon), nominal), \
                "after an episode with the adversary, reset did not clear its force"

        # robustness: set (not compounded), effective, restored exactly
        pushes = (None, 1.0) if spec.adversary_action_dim else (None,)

        def episodes() -> list[tuple]:  # without the adversary and against the full one
            return [_episode(env, seeds[0], expected_horizon, adversary=a) for a in pushes]

        reference = episodes()
        for name, p in decl.robustness.items():
            low, high = p.range
            env.perturb({name: high})
            at_high = episodes()
            env.perturb({name: high})
            assert all(map(_same, episodes(), at_high)), \
                f"perturb({{{name!r}: {high:g}}}) twice differs from once: values must be set, not compounded"
            env.perturb({name: low})
            at_low = episodes()
            if low != high:
                assert not all(map(_same, at_low, at_high)), \
                    f"robustness {name!r}: {low:g} and {high:g} give the same episodes (with and " \
                    f"without the adversary, {expected_horizon} steps)"
            env.restore()
            assert all(map(_same, episodes(), reference)), \
                f"restore() after perturbing {name!r} did not give back the nominal episodes exactly"
        if decl.robustness:
            env.perturb({n: p.range[1] for n, p in decl.robustness.items()})
            env.restore()
            assert all(map(_same, episodes(), reference)), \
                "restore() after perturbing every parameter did not give back the nominal episodes"
    finally:
        env.close()
        other.close()

    # located validate errors (through a suite, as `qarl-bench validate` reports them)
    if target.validate is None:
        assert decl.adversary is None and not decl.robustness, \
            "validate is None: an unknown adversary body or robustness parameter in a suite would " \
            "fail only in the worker (give validate, or leave build out to use the backend's)"
        return
    lines = f"  - preset: {component.name}\n"
    checks = []
    if decl.adversary is not None:
        checks.append((lines + "    adversary: {bodies: {no_such_body: [x]}}\n", "adversary body"))
    bodied = [n for n, p in decl.robustness.items() if p.body is not None]
    if bodied:
        checks.append((lines + f"    robustness: {{{bodied[0]}: {{body: no_such_body}}}}\n",
                       f"body of robustness parameter {bodied[0]!r}"))
    for entry, what in checks:
        found = _suite_problems(component, view, entry)
        assert found, f"an unknown {what} (no_such_body) passed validate"
        assert any(p.line == 5 for p in found), \
            f"an unknown {what} is reported at {[(p.line, p.col, p.message) for p in found]}, " \
            "not at its own line 5: return its path inside the entry from validate"
