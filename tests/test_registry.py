"""The registry: every source, every hook, duplicate names and unknown hooks are loud errors."""

import inspect
import textwrap
from pathlib import Path

import pytest

from qarl_bench import hookspecs
from qarl_bench.cli import main
from qarl_bench.errors import UserError
from qarl_bench.registry import build_registry

ROOT = Path(__file__).parents[1]
HOOKS = [name for name, fn in inspect.getmembers(hookspecs, inspect.isfunction)
         if name.startswith("register_")]

EVERY_HOOK = textwrap.dedent('''
    import numpy as np
    from qarl_bench import api
    from qarl_bench.hookspecs import hookimpl
    from qarl_bench.builtins.random_agent import RandomAgent, RandomParams


    @hookimpl
    def register_algorithms(registry):
        registry.add_algorithm(api.AlgorithmComponent("t-algo", "test", RandomParams, RandomAgent))


    @hookimpl
    def register_environments(registry):
        registry.add_environment(api.EnvironmentComponent(
            "t-env", "test", {"component": "dm_control", "task": "cartpole/swingup"},
            build=lambda decl, horizon: None))


    @hookimpl
    def register_curricula(registry):
        registry.add_curriculum(api.CurriculumComponent("t-curriculum", "test", api.NoParams,
                                                        build=lambda params, ctx: None))


    @hookimpl
    def register_metrics(registry):
        registry.add_metric(api.MetricComponent("t-metric", "test", fn=lambda x: float(np.max(x))))


    @hookimpl
    def register_reporters(registry):
        registry.add_reporter(api.ReporterComponent("t-reporter", "test", write=lambda *a: [],
                                                    default=False))


    @hookimpl
    def register_executors(registry):
        registry.add_executor(api.ExecutorComponent("t-executor", "test", make=lambda jobs: None))
''')


def local_plugins(tmp_path, monkeypatch, **files):
    folder = tmp_path / "plugins-here"
    folder.mkdir()
    for name, text in files.items():
        (folder / f"{name}.py").write_text(text)
    monkeypatch.setenv("QARL_BENCH_PLUGINS", str(folder))
    monkeypatch.chdir(tmp_path)
    return folder


def test_every_hook_registers_from_a_local_plugin(tmp_path, monkeypatch):
    folder = local_plugins(tmp_path, monkeypatch, every=EVERY_HOOK)
    registry = build_registry()
    kinds = {"algorithm": "t-algo", "environment": "t-env", "curriculum": "t-curriculum",
             "metric": "t-metric", "reporter": "t-reporter", "executor": "t-executor"}
    sources = {e.name: e.source for e in registry.entries()}
    for kind, name in kinds.items():
        assert registry.find(kind, name) is not None
        assert sources[name] == str((folder / "every.py").resolve())
    assert len(kinds) == len(HOOKS)


def test_every_hook_is_documented():
    text = (ROOT / "docs" / "plugins.md").read_text()
    for hook in HOOKS:
        assert f"`{hook}(registry)`" in text, hook
        assert hook in EVERY_HOOK


def test_duplicate_name_names_both_sources(tmp_path, monkeypatch):
    dup = EVERY_HOOK.replace('"t-algo"', '"random"')
    folder = local_plugins(tmp_path, monkeypatch, dup=dup)
    with pytest.raises(UserError) as err:
        build_registry()
    assert "qarl_bench.builtins.random_agent" in str(err.value)
    assert str(folder / "dup.py") in str(err.value) or "dup.py" in str(err.value)


def test_unknown_hook_is_refused(tmp_path, monkeypatch):
    local_plugins(tmp_path, monkeypatch, typo=textwrap.dedent('''
        from qarl_bench.hookspecs import hookimpl

        @hookimpl
        def register_algorithmz(registry):
            pass
    '''))
    with pytest.raises(UserError, match="unknown hook"):
        build_registry()


def test_plugin_that_fails_to_import_is_named(tmp_path, monkeypatch):
    local_plugins(tmp_path, monkeypatch, broken="import not_a_module_anywhere\n")
    with pytest.raises(UserError, match="broken.py: plugin failed to import"):
        build_registry()


def test_plugins_command_lists_kind_name_source(capsys):
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    for text in ("algorithm", "random", "qarl_bench.builtins.random_agent", "executor", "local"):
        assert text in out


def test_worked_example_plugin(monkeypatch):
    monkeypatch.chdir(ROOT)
    registry = build_registry()
    component = registry.get("curriculum", "fixed")
    curriculum = component.build(component.params(value=0.02), None)
    assert curriculum.sample(3, None).tolist() == [0.02] * 3


def test_suite_reference_is_current(monkeypatch):
    from qarl_bench.suite.reference import render

    monkeypatch.chdir(ROOT)
    committed = (ROOT / "docs" / "suite-reference.md").read_text()
    assert committed == render(build_registry()), (
        "run: python -m qarl_bench.suite.reference > docs/suite-reference.md")
