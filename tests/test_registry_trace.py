"""QARL_BENCH_TRACE=1 prints every hook call (docs/plugins.md): a line before each implementation is
called and one after it naming what it added."""

import textwrap

from qarl_bench.registry import BUILTINS, build_registry

PLUGIN = textwrap.dedent('''
    import numpy as np
    from qarl_bench import api
    from qarl_bench.hookspecs import hookimpl


    @hookimpl
    def register_metrics(registry):
        registry.add_metric(api.MetricComponent("t-max", "test", fn=lambda x: float(np.max(x))))
        registry.add_metric(api.MetricComponent("t-min", "test", fn=lambda x: float(np.min(x))))


    @hookimpl
    def register_executors(registry):
        pass
''')


def test_trace_prints_every_hook_call(tmp_path, monkeypatch, capsys):
    folder = tmp_path / "plugins-here"
    folder.mkdir()
    (folder / "traced.py").write_text(PLUGIN)
    monkeypatch.setenv("QARL_BENCH_PLUGINS", str(folder))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("QARL_BENCH_TRACE", "1")
    build_registry()
    lines = capsys.readouterr().err.splitlines()
    source = str((folder / "traced.py").resolve())
    calls = [line for line in lines if line.startswith("qarl-bench trace: ") and " -> " in line]
    results = [line for line in lines if line.startswith("qarl-bench trace: ") and " <- " in line]
    assert f"qarl-bench trace: register_metrics(registry) -> {source}" in calls
    assert f"qarl-bench trace: register_metrics <- {source}: metric t-max, metric t-min" in results
    assert f"qarl-bench trace: register_executors <- {source}: nothing" in results
    assert "qarl-bench trace: register_algorithms <- qarl_bench.builtins.qarl: algorithm qarl" in results
    for module in BUILTINS:  # every built-in registers through a traced call
        assert any(line.endswith(f"-> {module}") for line in calls), module
    assert len(calls) == len(results)


def test_no_trace_by_default(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("QARL_BENCH_TRACE", raising=False)
    monkeypatch.chdir(tmp_path)
    build_registry()
    assert "qarl-bench trace" not in capsys.readouterr().err
