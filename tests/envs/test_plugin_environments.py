"""Environment plugins: a preset on the host's dm_control backend (build left out) and a component
with a build of its own whose defaults name dm_control (that build is the one the host calls);
``check_environment`` passes real ones and names what is wrong with broken ones; ``Setup``,
``make_context`` and ``check_algorithm`` work on a plugin's task."""

from __future__ import annotations

import dataclasses
import textwrap
import types

import numpy as np
import pytest

from qarl_bench import EnvironmentComponent, SuiteError, UserError, hookimpl, resolve_file
from qarl_bench.envs import all_components
from qarl_bench.registry import Registry
from qarl_bench.testing import Setup, check_algorithm, check_environment, make_context, registry_of

FINGER = {
    "component": "dm_control", "task": "finger/spin",
    "adversary": {"bodies": {"spinner": ["ty"]}, "bound": 0.5},
    "robustness": {"spinner_mass": {"kind": "mass", "body": "spinner", "range": [1.0, 4.0]}},
}
PRESET = EnvironmentComponent("finger-spin", "a preset on the dm_control backend", FINGER)


class Wrapped:
    """A TwoPlayerEnv of its own around the host's dm_control environment, with optional faults."""

    def __init__(self, decl, horizon, fault=None):
        from qarl_bench.envs.components import build_dm_control

        self.inner = build_dm_control(decl.model_copy(update={"component": "dm_control"}), horizon)
        self.spec, self.fault = self.inner.spec, fault

    def reset(self, seed):
        return self.inner.reset(0 if self.fault == "ignores-seed" else seed)

    def step(self, action, adversary):
        return self.inner.step(action, adversary)

    def perturb(self, values):
        self.inner.perturb(values)

    def restore(self):
        if self.fault != "no-restore":
            self.inner.restore()

    def close(self):
        self.inner.close()


def own_build(name, fault=None, validate=None):
    return EnvironmentComponent(name, "its own build", {**FINGER, "id": name},
                                build=lambda decl, horizon: Wrapped(decl, horizon, fault),
                                validate=validate)


def plugin(*components):
    @hookimpl
    def register_environments(registry):
        for component in components:
            registry.add_environment(component)

    return types.SimpleNamespace(register_environments=register_environments)


def test_built_in_presets_and_a_backend_preset_conform():
    check_environment(all_components()["cartpole-swingup"])
    check_environment(PRESET)


@pytest.mark.parametrize(("fault", "message"), [
    ("ignores-seed", "reset(seed) ignores its seed"),
    ("no-restore", "restore() after perturbing 'spinner_mass' did not give back"),
])
def test_check_environment_names_the_fault(fault, message):
    with pytest.raises(AssertionError, match=message.replace("(", r"\(").replace(")", r"\)")):
        check_environment(own_build("faulty", fault))


def test_a_perturbation_the_task_resets_is_caught():
    """dm_control's finger/spin sets the hinge's damping at every reset, so a robustness parameter
    on it would evaluate the nominal model at every point: the check says so."""
    damped = {**FINGER, "robustness": {"hinge_damping": {
        "kind": "field", "field": "dof_damping", "body": "hinge", "range": [0.1, 2.0]}}}
    with pytest.raises(AssertionError, match="'hinge_damping': 0.1 and 2 give the same episodes"):
        check_environment(dataclasses.replace(PRESET, defaults=damped))


def test_unlocated_validate_errors_are_caught():
    from qarl_bench.envs.components import validate_dm_control

    def unlocated(decl):  # the right messages, but at the entry instead of the key
        return [((), m) for _, m in validate_dm_control(decl)]

    with pytest.raises(AssertionError, match="not at its own line 5"):
        check_environment(own_build("unlocated", validate=unlocated))


def test_the_host_builds_with_the_plugins_own_build(tmp_path):
    from qarl_bench.run.worker import build_agent

    mine = plugin(own_build("finger-mine"), PRESET)
    suite = tmp_path / "s.yaml"
    suite.write_text(textwrap.dedent("""\
        name: s
        seeds: 1
        budget: {iterations: 1, episodes_per_phase: 1, horizon: 10}
        environments: [finger-mine, finger-spin]
        algorithms: [random]
    """))
    plan = resolve_file(suite, registry=registry_of(mine, builtins=True))
    decls = {t.environment.id: t.environment for t in plan.trials}
    assert decls["finger-mine"].component == "finger-mine"  # its build, not dm_control's
    assert decls["finger-spin"].component == "dm_control"  # a preset: the backend builds it
    for trial in plan.trials:
        _, make_env, spec = build_agent([trial], registry=registry_of(mine, builtins=True))
        env = make_env()
        assert isinstance(env, Wrapped) == (trial.environment.id == "finger-mine")
        assert spec.adversary_axes == ("spinner:ty",)
        env.close()


def test_a_preset_without_build_needs_a_backend(tmp_path):
    with pytest.raises(UserError, match="has no build: give it one, or name the backend"):
        Registry().registrar("tests").add_environment(
            EnvironmentComponent("x", "no backend", {"task": "finger/spin"}))
    orphan = plugin(EnvironmentComponent("orphan", "a preset of nothing", {"component": "mujoco-x",
                                                                          "task": "t"}))
    suite = tmp_path / "s.yaml"
    suite.write_text("name: s\nenvironments: [orphan]\nalgorithms: [random]\n")
    with pytest.raises(SuiteError, match=r"s\.yaml:2:\d+: environment 'orphan' is a preset of "
                                         r"'mujoco-x', which is not registered"):
        resolve_file(suite, registry=registry_of(orphan, builtins=True))


def test_the_kit_works_on_a_plugin_task():
    setup = Setup(task="finger-spin", registry=registry_of(plugin(PRESET)))
    ctx = make_context(setup)
    assert ctx.environment.component == "dm_control" and list(ctx.robustness) == ["spinner_mass"]
    assert ctx.spec.adversary_action_dim == 1
    obs = ctx.make_env().reset(0)
    assert obs.shape == (ctx.spec.obs_dim,) and np.isfinite(obs).all()
    check_algorithm(registry_of(builtins=True).get("algorithm", "random"), setup=setup)
    with pytest.raises(UserError, match="unknown environment 'finger-spinn'.*registry=registry_of"):
        make_context(Setup(task="finger-spinn"))


def test_an_environment_without_validate_is_refused():
    with pytest.raises(AssertionError, match="validate is None: an unknown adversary body"):
        check_environment(own_build("unchecked"))


def test_load_builds_a_local_plugins_task(tmp_path, monkeypatch):
    from qarl_bench import envs

    folder = tmp_path / "plugins"
    folder.mkdir()
    (folder / "finger.py").write_text(textwrap.dedent(f"""\
        from qarl_bench import EnvironmentComponent, hookimpl

        @hookimpl
        def register_environments(registry):
            registry.add_environment(EnvironmentComponent("finger-local", "finger", {FINGER!r}))
    """))
    monkeypatch.setenv("QARL_BENCH_PLUGINS", str(folder))
    env = envs.load("finger-local", horizon=20)
    assert env.spec.adversary_axes == ("spinner:ty",) and env.spec.horizon == 20
    env.close()
    with pytest.raises(UserError, match="unknown environment 'finger-locall'.*did you mean"):
        envs.load("finger-locall")
