"""What manifest.json says about the code and the machine: a checkout whose only changes are the
tool's outputs (reports/, runs/) is clean, and the CPU's instruction set is recorded."""

from __future__ import annotations

import subprocess

import pytest

from qarl_bench.run.manifest import changed_code, git_commit, instruction_set


def _git(cwd, *args):
    subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True)


@pytest.fixture
def checkout(tmp_path):
    if subprocess.run(["git", "--version"], capture_output=True).returncode != 0:
        pytest.skip("no git")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "config", "user.email", "t@example.com")
    _git(tmp_path, "config", "user.name", "t")
    for name in ("qarl_bench/cli.py", "reports/mujoco-quick/index.md", "runs/x/manifest.json"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("1\n")
    _git(tmp_path, "add", "-A")
    _git(tmp_path, "commit", "-qm", "init")
    return tmp_path


def test_the_tools_outputs_do_not_make_the_checkout_dirty(checkout):
    (checkout / "reports/mujoco-quick/index.md").write_text("regenerated\n")
    (checkout / "runs/x/manifest.json").write_text("rewritten\n")
    where = checkout / "qarl_bench"  # the manifest asks from the package's folder
    assert changed_code(where) == []
    assert not git_commit(where).endswith("-dirty")
    (checkout / "qarl_bench/cli.py").write_text("2\n")
    assert changed_code(where) == [" M qarl_bench/cli.py"]
    assert git_commit(where).endswith("-dirty")


def test_the_instruction_set_is_recorded():
    found = instruction_set()
    if not found:
        pytest.skip("no /proc/cpuinfo")
    assert found["vector"] in {"avx512", "avx2", "avx", "sse4.2", "other"}
    assert isinstance(found["amx"], bool)
