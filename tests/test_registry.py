"""The registry: every source, every hook, duplicate names and unknown hooks are loud errors."""

import inspect
import textwrap
from pathlib import Path

from qarl_bench import hookspecs
from qarl_bench.cli import main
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


    class TKind(api.Params):
        kind: str = "t-kind"


    @hookimpl
    def register_adversary_kinds(registry):
        registry.add_adversary_kind(api.AdversaryKindComponent("t-kind", "test", TKind,
                                                               build=lambda params, ctx: None))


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
    kinds = {"algorithm": "t-algo", "environment": "t-env", "adversary": "t-kind",
             "curriculum": "t-curriculum",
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


def test_duplicate_name_names_both_sources_and_skips_the_second(tmp_path, monkeypatch):
    dup = EVERY_HOOK.replace('"t-algo"', '"random"')
    folder = local_plugins(tmp_path, monkeypatch, dup=dup)
    registry = build_registry()
    (broken,) = registry.broken
    assert "qarl_bench.builtins.random_agent" in broken.message and "dup.py" in broken.source
    assert broken.error == "UserError"
    # the plugin is skipped whole: what it registered before the clash is gone too
    assert registry.find("environment", "t-env") is None
    assert registry.find("curriculum", "t-curriculum") is None
    assert registry.find("algorithm", "random") is not None  # the built-in stays
    assert str(folder / "dup.py") in str(broken) or "dup.py" in str(broken)


def test_unknown_hook_is_refused_with_a_did_you_mean(tmp_path, monkeypatch):
    local_plugins(tmp_path, monkeypatch, typo=textwrap.dedent('''
        from qarl_bench.hookspecs import hookimpl

        @hookimpl
        def register_algorithmz(registry):
            pass
    '''))
    (broken,) = build_registry().broken
    assert "unknown hook 'register_algorithmz'" in broken.message
    assert "did you mean 'register_algorithms'" in broken.message
    assert broken.location.endswith("typo.py:4")


def test_plugin_that_fails_to_import_is_skipped_with_its_type_and_location(tmp_path, monkeypatch):
    local_plugins(tmp_path, monkeypatch, broken="x = 1\nimport not_a_module_anywhere\n", every=EVERY_HOOK)
    registry = build_registry()
    (broken,) = registry.broken
    assert broken.error == "ModuleNotFoundError" and "not_a_module_anywhere" in broken.message
    assert broken.location.endswith("broken.py:2") and broken.source.endswith("broken.py")
    assert registry.find("algorithm", "t-algo") is not None  # the other plugin still loads


def test_a_hook_that_raises_is_skipped_and_its_components_removed(tmp_path, monkeypatch):
    executor = 'registry.add_executor(api.ExecutorComponent("t-executor", "test", make=lambda jobs: None))'
    text = EVERY_HOOK.replace(executor, 'raise RuntimeError("no executor today")')
    local_plugins(tmp_path, monkeypatch, half=text)
    registry = build_registry()
    (broken,) = registry.broken
    assert broken.error == "RuntimeError" and "half.py:" in broken.location
    assert "algorithm t-algo" in broken.names and registry.find("algorithm", "t-algo") is None


def test_broken_plugins_are_reported_by_every_command_and_block_only_their_users(tmp_path, monkeypatch,
                                                                                 capsys):
    import json

    local_plugins(tmp_path, monkeypatch, broken="raise ImportError('needs a missing library')\n")
    assert main(["plugins", "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    (broken,) = listing["broken"]
    assert broken["error"] == "ImportError" and broken["location"].endswith("broken.py:1")
    assert any(c["kind"] == "algorithm" and c["name"] == "sac" for c in listing["components"])
    assert main(["plugins"]) == 0
    assert "broken and skipped: ImportError: needs a missing library" in capsys.readouterr().err
    suite = tmp_path / "s.yaml"
    suite.write_text("name: s\nseeds: 1\nenvironments: [cartpole-swingup]\nalgorithms: [sac]\n")
    assert main(["validate", str(suite)]) == 0
    assert "warning: plugin" in capsys.readouterr().err
    suite.write_text("name: s\nseeds: 1\nenvironments: [cartpole-swingup]\n"
                     "algorithms: [dr-sac]\n")
    assert main(["validate", str(suite)]) == 2
    err = capsys.readouterr().err
    assert f"{suite}:4:14: unknown algorithm 'dr-sac'" in err
    assert "ImportError: needs a missing library" in err.splitlines()[-1]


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


LAZY = textwrap.dedent('''
    from qarl_bench import api
    from qarl_bench.builtins.random_agent import RandomParams
    from qarl_bench.hookspecs import hookimpl


    @hookimpl
    def register_algorithms(registry):
        registry.add_algorithm(api.AlgorithmComponent("t-lazy", "test", RandomParams, BUILD))
''')


def test_a_build_reference_is_checked_at_registration_and_imported_when_built(tmp_path, monkeypatch):
    import sys

    import pytest

    from qarl_bench.errors import UserError

    (tmp_path / "t_lazy_agent.py").write_text("def build(params, ctx):\n    return ('built', params, ctx)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    local_plugins(tmp_path, monkeypatch, lazy=LAZY.replace("BUILD", "'t_lazy_agent:build'"),
                  gone=LAZY.replace("BUILD", "'t_lazy_agent:missing'").replace("t-lazy", "t-gone"))
    registry = build_registry()
    assert registry.broken == [] and "t_lazy_agent" not in sys.modules  # found, not imported
    assert registry.get("algorithm", "t-lazy").build(1, 2) == ("built", 1, 2)
    assert "t_lazy_agent" in sys.modules
    with pytest.raises(UserError, match="algorithm 't-gone': build reference 't_lazy_agent:missing': "
                                        "module 't_lazy_agent' has no attribute 'missing'"):
        registry.get("algorithm", "t-gone").build(1, 2)
    monkeypatch.delitem(sys.modules, "t_lazy_agent")


def test_a_bad_build_reference_breaks_its_plugin_with_a_located_line(tmp_path, monkeypatch):
    local_plugins(tmp_path, monkeypatch,
                  nomodule=LAZY.replace("BUILD", "'t_no_such_module.agent:Agent'"),
                  malformed=LAZY.replace("BUILD", "'t_lazy_agent.Agent'").replace("t-lazy", "t-bad"))
    registry = build_registry()
    broken = {Path(b.source).name: b for b in registry.broken}
    assert set(broken) == {"nomodule.py", "malformed.py"}
    assert all(b.error == "UserError" and b.location.endswith(f"{name}:9")
               for name, b in broken.items())
    assert broken["nomodule.py"].message == (
        "algorithm 't-lazy': build reference 't_no_such_module.agent:Agent': module "
        "'t_no_such_module.agent' cannot be found (ModuleNotFoundError: No module named "
        "'t_no_such_module')")
    assert broken["malformed.py"].message == (
        "algorithm 't-bad': build reference 't_lazy_agent.Agent' is not 'module:attribute' "
        "(e.g. 'my_plugin.agent:MyAgent')")
    assert registry.find("algorithm", "t-lazy") is None and registry.find("algorithm", "t-bad") is None


def test_a_hook_receives_an_add_only_registrar(tmp_path, monkeypatch):
    """A hook adds; reading or removing is the host's: a hook that tries is skipped with why."""
    local_plugins(tmp_path, monkeypatch, reader=textwrap.dedent('''
        from qarl_bench.hookspecs import hookimpl

        @hookimpl
        def register_algorithms(registry):
            registry.get("algorithm", "sac")
    '''), typo=textwrap.dedent('''
        from qarl_bench.hookspecs import hookimpl

        @hookimpl
        def register_metrics(registry):
            registry.add_metrics(None)
    '''), every=EVERY_HOOK)
    registry = build_registry()
    broken = {Path(b.source).name: b for b in registry.broken}
    assert sorted(broken) == ["reader.py", "typo.py"]
    assert broken["reader.py"].error == "AttributeError"
    assert "only adds components" in broken["reader.py"].message
    assert "'get' is not one of them" in broken["reader.py"].message
    assert broken["reader.py"].location.endswith("reader.py:6")
    assert "did you mean 'add_metric'" in broken["typo.py"].message
    assert registry.find("algorithm", "t-algo") is not None  # the well-behaved plugin still loads


def test_the_registrar_has_exactly_the_add_methods_the_hooks_document():
    from qarl_bench.registry import ADD_METHODS, Registrar, Registry

    public = sorted(n for n in vars(Registrar) if not n.startswith("_"))
    assert public == sorted(ADD_METHODS)
    documented = sorted({m for fn in HOOKS for m in ADD_METHODS if m in getattr(hookspecs, fn).__doc__})
    assert documented == sorted(ADD_METHODS)
    registrar = Registry().registrar("tests")
    for name in ("get", "find", "names", "entries", "broken", "_entries"):
        try:
            getattr(registrar, name)
        except AttributeError as exc:
            assert "only adds components" in str(exc)
        else:
            raise AssertionError(f"the registrar gives away {name!r}")


TINY = """\
name: s
seeds: 1
budget: {iterations: 1, episodes_per_phase: 1, horizon: 10, checkpoint_every: 1}
environments: [cartpole-swingup]
algorithms: [random]
evaluation: {episodes: 1, sweeps: false, grid: false, curve_episodes: 1}
"""


def test_a_command_builds_one_registry_and_hands_it_down(tmp_path, monkeypatch, capsys):
    """validate, run (inline: the group trains in this process) and report: one Registry each, the
    one cli.main builds; nothing below it builds or keeps another."""
    from qarl_bench import registry as registry_module

    made = []
    real_init = registry_module.Registry.__init__

    def counted(self):
        made.append(self)
        real_init(self)

    monkeypatch.setattr(registry_module.Registry, "__init__", counted)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.yaml").write_text(TINY)
    for argv in (["validate", "s.yaml"],
                 ["run", "s.yaml", "--executor", "inline", "--plain", "--out", "run"],
                 ["report", "run", "--out", "report", "--formats", "csv,markdown"]):
        made.clear()
        assert main(argv) == 0, capsys.readouterr().err
        assert len(made) == 1, f"{argv[0]} built {len(made)} registries"
    assert (tmp_path / "report" / "results.csv").is_file()
