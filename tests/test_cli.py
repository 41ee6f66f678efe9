"""The command line as a new user meets it: --help that explains itself, a confirmation before a
run of days, one folder for one study, report overrides checked where they are given, and progress
lines that say when and what."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from qarl_bench.cli import main

COMMANDS = ("validate", "plan", "run", "report", "plugins", "render")


def qarl(cwd: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """The console script's entry point (pyproject: qarl-bench = qarl_bench.cli:main), off a terminal."""
    code = "import sys; from qarl_bench.cli import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL,
                          env={**os.environ, "MUJOCO_GL": "disable"})


def _help(capsys, *args: str) -> str:
    with pytest.raises(SystemExit) as stop:
        main([*args, "--help"])
    assert stop.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_explains_itself(capsys, command):
    text = _help(capsys, command)
    assert "``" not in text and ":func:" not in text
    assert re.search(r"^exit codes: 0 ", text, re.M), text
    examples = text[text.index("examples:"):].splitlines()[1:]
    assert len([e for e in examples if e.startswith("  qarl-bench ")]) == 2 or \
        len([e for e in examples if "qarl-bench " in e]) == 2
    if command in ("validate", "plan", "run"):
        assert "SUITE is a suite file" in text
        assert 'the base suite as written, named "default"' in " ".join(text.split())
    if command in ("report", "render"):
        assert "RUN_DIR is a run folder" in text


def test_top_level_help_has_no_markup():
    result = qarl(Path.cwd(), "--help")
    assert result.returncode == 0
    assert "``" not in result.stdout
    assert result.stdout.splitlines()[2].startswith("validate, plan, run and report")
    assert "exit codes:" in result.stdout and "COMMAND --help" in result.stdout


def _suite(tmp_path: Path, iterations: int = 2, algorithm: str = "random", horizon: int = 30) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(f"""
        name: s
        seeds: 1
        budget: {{iterations: {iterations}, episodes_per_phase: 1, horizon: {horizon}, checkpoint_every: 1}}
        environments: [cartpole-swingup]
        algorithms: [{algorithm}]
        evaluation: {{episodes: 1, sweeps: false, grid: false, curve_episodes: 1}}
        profiles:
          same: {{}}
    """))
    return path


def test_a_run_of_days_without_a_profile_needs_yes_off_a_terminal(tmp_path):
    big = _suite(tmp_path, iterations=10**6, algorithm="sac", horizon=100)
    result = qarl(tmp_path, "run", str(big))
    assert result.returncode == 2
    assert "without --profile is the base suite" in result.stderr
    assert ("CPU-days" in result.stderr or "CPU-hours" in result.stderr) and "pass --yes" in result.stderr
    assert not (tmp_path / "runs").exists()


def test_the_question_on_a_terminal(monkeypatch, tmp_path):
    import argparse

    from qarl_bench.cli import _confirm
    from qarl_bench.errors import UserError
    from qarl_bench.registry import build_registry
    from qarl_bench.suite.resolve import resolve_file

    registry = build_registry()
    plan = resolve_file(_suite(tmp_path, iterations=10**6, algorithm="sac", horizon=100), None, registry)
    args = argparse.Namespace(yes=False, profile=None, suite="s.yaml")
    monkeypatch.setattr(sys.stdin, "isatty", lambda: True, raising=False)
    monkeypatch.setattr("builtins.input", lambda prompt: "n")
    with pytest.raises(UserError, match="not started"):
        _confirm(plan, args, None, registry)
    monkeypatch.setattr("builtins.input", lambda prompt: "y")
    _confirm(plan, args, None, registry)  # confirmed: no error
    _confirm(plan, argparse.Namespace(yes=True, profile=None, suite="s.yaml"), None, registry)
    small = resolve_file(_suite(tmp_path), None, registry)
    monkeypatch.setattr("builtins.input", lambda prompt: pytest.fail("asked for a small plan"))
    _confirm(small, args, None, registry)


def test_one_folder_for_one_study_and_progress_lines(tmp_path):
    suite = _suite(tmp_path)
    first = qarl(tmp_path, "run", str(suite), "--plain", "--jobs", "1")
    assert first.returncode == 0, first.stderr
    stamp = r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d"
    assert re.search(rf"^{stamp} cartpole-swingup random seeds 0: evaluate point (\d+)/\1",
                     first.stderr, re.M), first.stderr
    assert re.search(rf"^{stamp} cartpole-swingup random seeds 0: done: 1 trial", first.stderr,
                     re.M), first.stderr
    # `paper: {}`-like: the profile changes nothing, so it is the same study: the same folder
    again = qarl(tmp_path, "run", str(suite), "--profile", "same", "--plain")
    assert again.returncode == 0, again.stderr
    assert "runs/s-default already holds this study" in again.stderr
    assert "runs/s-default: 1 already complete, nothing to do" in again.stdout
    assert not (tmp_path / "runs" / "s-same").exists()


def test_report_overrides_are_checked_and_applied(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location(  # the report tests' hand-written store
        "report_store", Path(__file__).parent / "report" / "conftest.py")
    store = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = store  # its dataclasses look their module up there
    spec.loader.exec_module(store)
    write_store = store.write_store
    run = tmp_path / "mujoco-quick"
    run.mkdir()
    write_store(run / "results.sqlite")
    bad = qarl(tmp_path, "report", str(run), "--metric", "iqr", "--reference", "sca")
    assert bad.returncode == 2
    assert "report --metric: report metric 'iqr' is not a registered metric (did you mean 'iqm'?)" \
        in bad.stderr
    assert "report --reference: report reference 'sca' is not an algorithm" in bad.stderr
    assert "did you mean 'sac'?" in bad.stderr
    good = qarl(tmp_path, "report", str(run), "--out", "r", "--metric", "mean", "--formats",
                "markdown,csv", "--reference", "qarl")
    assert good.returncode == 0, good.stderr
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["index.md", "results.csv"]
    assert "index.html" not in good.stdout, good.stdout  # it names only what it wrote
    assert good.stdout.rstrip().endswith(f"open {Path('r') / 'index.md'}"), good.stdout
    csv_only = qarl(tmp_path, "report", str(run), "--out", "c", "--formats", "csv")
    assert csv_only.returncode == 0 and "open" not in csv_only.stdout, csv_only.stdout
    md = (tmp_path / "r" / "index.md").read_text()
    assert "Statistic over seeds: mean" in md and "Exact rank tests against qarl" in md  # 3 seeds


def test_report_settings_of_a_suite_are_checked_at_validate(tmp_path):
    suite = _suite(tmp_path)
    suite.write_text(suite.read_text().replace("profiles:", "report: {metric: iqr, formats: "
                                                           "[markdown, htm]}\nprofiles:"))
    result = qarl(tmp_path, "validate", str(suite))
    assert result.returncode == 2
    lines = result.stderr.splitlines()
    assert any(re.match(r".*s\.yaml:\d+:\d+: report\.metric: .*'iqr'.*'iqm'", x) for x in lines), lines
    assert any(re.match(r".*s\.yaml:\d+:\d+: report\.formats: .*'htm'.*'html'", x) for x in lines), \
        lines
