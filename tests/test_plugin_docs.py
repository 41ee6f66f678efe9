"""docs/plugins.md is true: its worked package installs as a distribution of its own, is listed with
it by ``plugins --json`` and passes its own tests (the conformance checks among them); every other
Python block runs; every ``qarl-bench`` command line it shows parses; its JSON sketch has the keys
``plugins --json`` gives."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
DOC = ROOT / "docs" / "plugins.md"
BLOCK = re.compile(r"(?:<!-- (?:file: (?P<file>\S+)|(?P<run>run)) -->\n)?"
                   r"```(?P<lang>\w*)\n(?P<body>.*?)^```$", re.S | re.M)
PACKAGE_MODULES = ("qarl_bench_ramp", "qarl_bench_ramp.extras")


def blocks() -> list[dict[str, str | None]]:
    return [m.groupdict() for m in BLOCK.finditer(DOC.read_text())]


def files() -> dict[str, str]:
    return {b["file"]: b["body"] for b in blocks() if b["file"]}


def run_blocks() -> list[str]:
    return [b["body"] for b in blocks() if b["run"]]


def test_every_python_block_is_a_file_of_the_package_or_runs():
    python = [b for b in blocks() if b["lang"] == "python"]
    assert python and all(b["file"] or b["run"] for b in python), \
        "mark each python block with <!-- file: PATH --> or <!-- run -->"
    assert {"pyproject.toml", "qarl_bench_ramp/__init__.py", "tests/test_ramp.py",
            "suite.yaml"} <= set(files())


@pytest.mark.parametrize("index", range(len(run_blocks())))
def test_block_runs(index):
    exec(compile(run_blocks()[index], f"{DOC}:run-block-{index}", "exec"), {"__name__": "doc_block"})


def test_every_command_line_parses():
    from qarl_bench.cli import _parser

    lines = [line.split("#")[0].strip() for b in blocks() if b["lang"] == "bash"
             for line in b["body"].splitlines()]
    commands = [shlex.split(line)[1:] for line in lines if line.startswith("qarl-bench ")]
    assert len(commands) >= 5
    for argv in commands:
        _parser().parse_args(argv)  # SystemExit (exit 2) on an unknown command or option


@pytest.fixture(scope="module")
def package(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("doc") / "qarl-bench-ramp"
    for rel, text in files().items():
        path = folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return folder


def test_the_json_sketch_has_the_keys_of_plugins_json(package, monkeypatch):
    import importlib

    from qarl_bench.registry import describe
    from qarl_bench.testing import registry_of

    monkeypatch.syspath_prepend(str(package))
    described = describe(registry_of(*(importlib.import_module(m) for m in PACKAGE_MODULES)))
    sketch = json.loads(next(b["body"] for b in blocks() if b["lang"] == "json"))
    algorithm = next(c for c in described["components"] if c["kind"] == "algorithm")
    assert set(sketch["components"][0]) == set(algorithm)
    assert set(sketch["broken"][0]) == {"source", "error", "message", "location", "names"}
    for module in PACKAGE_MODULES:
        sys.modules.pop(module, None)


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_the_worked_package_installs_and_passes_its_tests(package, tmp_path):
    site = tmp_path / "site"
    install = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-index",
                              "--no-build-isolation", "--target", str(site), str(package)],
                             capture_output=True, text=True, timeout=600)
    assert install.returncode == 0, install.stdout + install.stderr
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)]), "MUJOCO_GL": "disable"}
    listed = subprocess.run([sys.executable, "-m", "qarl_bench.cli", "plugins", "--json"], cwd=tmp_path,
                            env=env, capture_output=True, text=True, timeout=600)
    assert listed.returncode == 0, listed.stderr
    described = json.loads(listed.stdout)
    assert described["broken"] == []
    ours = {(c["kind"], c["name"]): c["source"] for c in described["components"]
            if c["source"].startswith("qarl-bench-ramp")}
    assert ours == {("algorithm", "rarl-ramp"): "qarl-bench-ramp 0.1.0",
                    ("curriculum", "exponential"): "qarl-bench-ramp 0.1.0",
                    ("metric", "worst-decile"): "qarl-bench-ramp 0.1.0"}
    tests = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"],
                           cwd=package, env=env, capture_output=True, text=True, timeout=1500)
    assert tests.returncode == 0, tests.stdout + tests.stderr
    assert "5 passed" in tests.stdout, tests.stdout


README = ROOT / "README.md"


def test_the_readme_python_blocks_run():
    """The README's Python (the PettingZoo adapter) runs as written."""
    bodies = [m["body"] for m in BLOCK.finditer(README.read_text()) if m["run"]]
    assert any("to_pettingzoo" in b for b in bodies)
    for i, body in enumerate(bodies):
        exec(compile(body, f"{README}:run-block-{i}", "exec"), {"__name__": "doc_block"})


def test_the_plan_and_trial_fields_are_listed():
    import dataclasses

    from qarl_bench.errors import Problem
    from qarl_bench.suite.plan import Plan, Trial

    text = DOC.read_text()
    names = {f.name for cls in (Plan, Trial, Problem) for f in dataclasses.fields(cls)}
    names |= {"id", "group_key", "env_id", "horizon", "problems"}
    missing = sorted(n for n in names if f"`{n}`" not in text)
    assert not missing, f"docs/plugins.md does not list {missing}"


def test_the_environment_example_installs_and_is_listed(tmp_path):
    """examples/qarl-bench-finger-spin is a distribution of its own whose entry point registers
    finger-spin (its tests and smoke suite run in tox -e plugin-example-environment)."""
    import shutil

    site = tmp_path / "site"
    example = ROOT / "examples" / "qarl-bench-finger-spin"
    source = tmp_path / "source"  # a copy: building writes build/ and *.egg-info beside the sources
    shutil.copytree(example, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    install = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-index",
                              "--no-build-isolation", "--target", str(site), str(source)],
                             capture_output=True, text=True, timeout=600)
    assert install.returncode == 0, install.stdout + install.stderr
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)]), "MUJOCO_GL": "disable"}
    listed = subprocess.run([sys.executable, "-m", "qarl_bench.cli", "plugins", "--json"], cwd=tmp_path,
                            env=env, capture_output=True, text=True, timeout=600)
    assert listed.returncode == 0, listed.stderr
    described = json.loads(listed.stdout)
    assert described["broken"] == []
    assert {(c["kind"], c["name"], c["source"]) for c in described["components"]
            if c["source"].startswith("qarl-bench-finger")} == {
        ("environment", "finger-spin", "qarl-bench-finger-spin 0.1.0")}
    checked = subprocess.run([sys.executable, "-m", "qarl_bench.cli", "validate",
                              str(example / "smoke.yaml")], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=600)
    assert checked.returncode == 0, checked.stdout + checked.stderr
