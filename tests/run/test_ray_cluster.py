"""The ray executor on a real Ray cluster: a head and one more node on loopback, one CPU each.

The tests start the cluster with ``ray start`` (its temp dir short, under /tmp: Ray's unix sockets
allow ~107 characters) and end only the processes of that cluster. Each test drives the command line
as a user would: ``qarl-bench run ... --executor ray --address ...``.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import pytest

pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[2]
RAY = Path(sys.executable).with_name("ray")


def wait_until(condition, what: str, timeout: float = 180.0, every: float = 0.05):
    deadline = time.monotonic() + timeout
    while True:
        try:
            value = condition()
        except (OSError, sqlite3.OperationalError):
            value = None
        if value:
            return value
        assert time.monotonic() < deadline, f"timed out after {timeout:.0f} s waiting for {what}"
        time.sleep(every)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cluster_pids(temp_dir: str, port: int) -> set[int]:
    """The processes of the test's cluster: those that name its temp dir or its port on their command
    line (the client server), and their children (the agents rename themselves)."""
    parents: dict[int, int] = {}
    found = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmdline = (proc / "cmdline").read_bytes()
            parents[int(proc.name)] = int((proc / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        if temp_dir.encode() in cmdline or (b"ray" in cmdline and f":{port}".encode() in cmdline):
            found.add(int(proc.name))
    grew = True
    while grew:
        children = {pid for pid, parent in parents.items() if parent in found} - found
        found |= children
        grew = bool(children)
    return found


def _alive(pid: int) -> bool:
    try:
        return "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()
    except OSError:
        return False


@pytest.fixture(scope="module")
def cluster():
    temp_dir = tempfile.mkdtemp(prefix="qb-ray-", dir="/tmp")
    env = {**os.environ, "MUJOCO_GL": "disable", "RAY_USAGE_STATS_ENABLED": "0",
           "RAY_AUTH_MODE": "disabled",  # a loopback test cluster; ray start would pick up ~/.ray's token
           "PYTHONPATH": os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    env.pop("RAY_ADDRESS", None)
    port = _free_port()
    address = f"127.0.0.1:{port}"
    common = ["--num-cpus", "1", "--disable-usage-stats", "--node-ip-address", "127.0.0.1"]
    try:  # every fixed default port of its own, so that other Rays on the machine do not collide
        subprocess.run([str(RAY), "start", "--head", "--port", str(port), "--temp-dir", temp_dir,
                        "--include-dashboard", "false", "--dashboard-port", str(_free_port()),
                        "--ray-client-server-port", str(_free_port()),
                        "--dashboard-agent-listen-port", str(_free_port()), *common],
                       env=env, check=True, capture_output=True, timeout=180)
        subprocess.run([str(RAY), "start", "--address", address,
                        "--dashboard-agent-listen-port", str(_free_port()), *common],
                       env=env, check=True, capture_output=True, timeout=180)
        yield address, env
    finally:
        # what `ray stop` does, for this cluster only (`ray stop` ends every Ray on the machine)
        pids = _cluster_pids(temp_dir, port)
        _signal(pids, signal.SIGTERM)
        with contextlib.suppress(AssertionError):
            wait_until(lambda: not any(_alive(p) for p in pids), "the test cluster to stop", 10, 0.2)
        _signal(pids | _cluster_pids(temp_dir, port), signal.SIGKILL)
        shutil.rmtree(temp_dir, ignore_errors=True)


def _signal(pids: set[int], signum: int) -> None:
    for pid in pids:
        if _alive(pid):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signum)


def qarl(args: list[str], env: dict, cwd: Path, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "qarl_bench.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300, **kw)


def start(args: list[str], env: dict, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "qarl_bench.cli", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def content(run: Path) -> dict:
    """What a run computed: every stored number except wall-clock times."""
    db = sqlite3.connect(run / "results.sqlite")
    try:
        return {
            "trials": db.execute("SELECT id, status, error, env_steps, updates FROM trials "
                                 "ORDER BY id").fetchall(),
            "curves": db.execute("SELECT trial_id, iteration, env_steps, updates, metric, value "
                                 "FROM curves ORDER BY trial_id, iteration, metric").fetchall(),
            "evaluations": db.execute("SELECT * FROM evaluations ORDER BY trial_id, kind, point"
                                      ).fetchall(),
        }
    finally:
        db.close()


def suite(folder: Path, iterations: int = 10, seeds: int = 1) -> Path:
    """Tiny SAC long enough to kill mid-training; a checkpoint every 2 iterations."""
    path = folder / "k.yaml"
    path.write_text(textwrap.dedent(f"""
        name: k
        seeds: {seeds}
        seed_batch: 1
        budget: {{iterations: {iterations}, episodes_per_phase: 1, horizon: 60, checkpoint_every: 2}}
        environments: [cartpole-swingup]
        algorithms:
          - {{name: sac, params: {{hidden: [16, 16], batch_size: 16, learning_starts: 20,
                                  actor_starts: 20}}}}
        evaluation: {{episodes: 1, sweeps: false, grid: false, curve_episodes: 1}}
    """))
    return path


def trained(log: Path) -> list[int]:
    """The iterations a group's log says were trained (and checkpointed if due), in order."""
    return [int(m) for m in re.findall(r"iteration (\d+)/\d+:", log.read_text())]


def worker_pid(log: Path) -> int:
    return int(re.findall(r"ray worker on \S+, pid (\d+)", log.read_text())[-1])


def group_log(run: Path) -> Path:
    return wait_until(lambda: next((run / "groups").glob("*/log.txt"), None), "a group's log")


def assert_resumed_once(log: Path, iterations: int) -> None:
    """One resume; every iteration trained; none up to the checkpoint twice, past it at most twice."""
    text = log.read_text()
    resumed = [int(m) for m in re.findall(r"resumed from checkpoint after iteration (\d+)", text)]
    assert len(resumed) == 1, text
    checkpoint = resumed[0] + 1  # the checkpoint names the iteration's index, the log counts from 1
    done = trained(log)
    assert sorted(set(done)) == list(range(1, iterations + 1)), done
    assert checkpoint >= 2 and all(done.count(it) == 1 for it in range(1, checkpoint + 1)), done
    assert all(done.count(it) <= 2 for it in range(checkpoint + 1, iterations + 1)), done


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The kill tests' suite run without interruption by the inline executor."""
    from qarl_bench.run.driver import run_plan
    from qarl_bench.suite.resolve import resolve_file

    folder = tmp_path_factory.mktemp("reference")
    run = folder / "run"
    assert run_plan(resolve_file(suite(folder)), run, executor="inline", live=False).exit_code == 0
    return content(run)


@pytest.mark.slow
def test_smoke_profile_on_the_cluster_stores_what_the_local_executor_stores(cluster, tmp_path):
    address, env = cluster
    smoke = ["run", str(ROOT / "suites" / "mujoco.yaml"), "--profile", "smoke", "--jobs", "2", "--plain"]
    local = start([*smoke, "--out", str(tmp_path / "local")], env, tmp_path)  # side by side
    try:
        ray = qarl([*smoke, "--out", str(tmp_path / "ray"), "--executor", "ray", "--address", address],
                   env, tmp_path)
        _, local_err = local.communicate(timeout=300)
    finally:
        local.kill()
    assert local.returncode == 0, local_err
    assert ray.returncode == 0, ray.stderr
    assert "4 trial(s) executed, 4 done" in ray.stdout
    assert content(tmp_path / "ray") == content(tmp_path / "local")


@pytest.mark.slow
def test_killed_worker_is_retried_from_its_checkpoint(cluster, reference, tmp_path):
    address, env = cluster
    s = suite(tmp_path)
    run = tmp_path / "run"
    proc = start(["run", str(s), "--out", str(run), "--executor", "ray", "--address", address,
                  "--plain"], env, tmp_path)
    try:
        log = group_log(run)
        wait_until(lambda: 3 in trained(log), "iteration 3 of the group")
        pid = worker_pid(log)
        os.kill(pid, signal.SIGKILL)
        out, err = proc.communicate(timeout=240)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "1 trial(s) executed, 1 done" in out
    assert len(re.findall(r"ray worker on", log.read_text())) == 2  # the first attempt and one retry
    assert worker_pid(log) != pid
    assert_resumed_once(log, 10)
    assert content(run) == reference


@pytest.mark.slow
def test_killed_driver_then_the_same_command_completes(cluster, reference, tmp_path):
    address, env = cluster
    s = suite(tmp_path)
    run = tmp_path / "run"
    command = ["run", str(s), "--out", str(run), "--executor", "ray", "--address", address, "--plain"]
    proc = start(command, env, tmp_path)
    try:
        log = group_log(run)
        wait_until(lambda: 3 in trained(log), "iteration 3 of the group")
        pid = worker_pid(log)
    finally:
        proc.kill()  # SIGKILL: the driver has no chance to clean up
        proc.communicate(timeout=60)
    # the dead driver's task dies with its Ray job: it cannot go on writing the group's checkpoint
    wait_until(lambda: not _alive(pid), "the dead driver's task to end", timeout=120)
    again = qarl(command, env, tmp_path)
    assert again.returncode == 0, again.stderr
    assert "1 trial(s) executed, 1 done" in again.stdout
    assert_resumed_once(log, 10)
    assert content(run) == reference
    last = qarl(command, env, tmp_path)
    assert last.returncode == 0, last.stderr
    assert "0 trial(s) executed" in last.stdout and "1 already complete" in last.stdout


@pytest.mark.slow
def test_retries_spent_store_the_group_failed_and_the_rest_finishes(cluster, tmp_path):
    address, env = cluster
    s = suite(tmp_path, seeds=2)
    run = tmp_path / "run"
    proc = start(["run", str(s), "--out", str(run), "--executor", "ray", "--address", address,
                  "--max-retries", "0", "--plain"], env, tmp_path)
    try:
        log = group_log(run)
        wait_until(lambda: 3 in trained(log), "iteration 3 of a group")
        os.kill(worker_pid(log), signal.SIGKILL)
        out, err = proc.communicate(timeout=240)
    finally:
        proc.kill()
    assert proc.returncode == 1, err
    assert "2 trial(s) executed, 1 done, 1 failed" in out
    db = sqlite3.connect(run / "results.sqlite")
    statuses = dict(db.execute("SELECT status, error FROM trials").fetchall())
    db.close()
    assert set(statuses) == {"done", "failed"}
    assert "the Ray worker running this group died 1 time(s) (max_retries 0" in statuses["failed"]


def test_a_worker_that_cannot_see_the_run_folder_fails_at_once(tmp_path):
    from qarl_bench.run.ray_executor import TOKEN, _run_folder_problem

    problem = _run_folder_problem(tmp_path, "abc")
    assert problem is not None and "cannot see the run folder" in problem
    assert "shared by every node" in problem
    (tmp_path / TOKEN).write_text("abc pid 1 on here\n")
    assert _run_folder_problem(tmp_path, "abc") is None
    stale = _run_folder_problem(tmp_path, "old")
    assert stale is not None and "this task is stale" in stale


def test_each_group_asks_for_what_it_uses(tmp_path):
    import dataclasses

    from qarl_bench.run.ray_executor import RayOptions, group_memory, group_resources, replay_bytes
    from qarl_bench.run.worker import GroupJob
    from qarl_bench.suite.resolve import resolve_file

    plan = resolve_file(ROOT / "suites" / "mujoco.yaml", "paper")
    pick = [t for t in plan.trials if t.env_id == "cheetah-run" and t.algorithm_label == "qarl"]
    job = GroupJob(pick[:5], tmp_path)
    # cheetah-run: 17 observations (+1 curriculum value), 6 protagonist and 6 adversary actions;
    # 500,000 transitions per player and seed at the paper's budget
    assert replay_bytes(job) == 5 * 500_000 * 4 * ((2 * 18 + 6 + 3) + (2 * 18 + 6 + 3))
    res = group_resources(job, RayOptions())
    assert res["num_cpus"] == 1 and res["num_gpus"] == 0 and res["max_retries"] == 2
    assert res["memory"] == group_memory(job) > 2 * replay_bytes(job)
    cuda = GroupJob([dataclasses.replace(t, device="cuda") for t in pick[:5]], tmp_path, threads=4)
    assert group_resources(cuda, RayOptions())["num_gpus"] == 1
    assert group_resources(cuda, RayOptions())["num_cpus"] == 4
    forced = group_resources(cuda, RayOptions(cpus=2, gpus=0.5, memory=2**30, max_retries=5))
    assert (forced["num_cpus"], forced["num_gpus"], forced["memory"], forced["max_retries"]) == (
        2, 0.5, 2**30, 5)


def test_ray_flags_belong_to_the_ray_executor(tmp_path):
    env = {**os.environ, "MUJOCO_GL": "disable"}
    wrong = qarl(["run", str(ROOT / "suites" / "mujoco.yaml"), "--profile", "smoke",
                  "--address", "127.0.0.1:1"], env, tmp_path)
    assert wrong.returncode == 2 and "--address: for --executor ray only" in wrong.stderr
    bad = qarl(["run", str(ROOT / "suites" / "mujoco.yaml"), "--executor", "ray",
                "--ray-memory", "lots"], env, tmp_path)
    assert bad.returncode == 2 and "expected a memory size" in bad.stderr
