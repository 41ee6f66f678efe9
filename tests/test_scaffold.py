"""`qarl-bench new-plugin` writes a package whose tests pass as generated, for every kind."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from qarl_bench.cli import main

ROOT = Path(__file__).parents[1]


@pytest.mark.parametrize("kind, name", [("algorithm", "my-sac"), ("curriculum", "exp-decay"),
                                        ("metric", "worst-tenth"), ("environment", "my-task")])
def test_the_generated_package_passes_its_tests(kind, name, tmp_path, capsys):
    folder = tmp_path / f"qarl-bench-{name}"
    assert main(["new-plugin", name, "--kind", kind, "--out", str(folder)]) == 0
    assert str(folder) in capsys.readouterr().out
    module = "qarl_bench_" + name.replace("-", "_")
    pyproject = (folder / "pyproject.toml").read_text()
    assert f'{name} = "{module}"' in pyproject
    assert 'test = ["pytest>=8"]' in pyproject  # `pip install -e .[test]` brings what runs its tests
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(folder), str(ROOT)]),
           "MUJOCO_GL": "disable"}
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"],
                          cwd=folder, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "passed" in done.stdout


def test_bad_names_and_full_folders_are_user_errors(tmp_path, capsys):
    assert main(["new-plugin", "My_SAC", "--out", str(tmp_path / "x")]) == 2
    assert "lower-case" in capsys.readouterr().err
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "file").write_text("")
    assert main(["new-plugin", "ok", "--out", str(tmp_path / "full")]) == 2
    assert "not empty" in capsys.readouterr().err
