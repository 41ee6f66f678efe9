"""The ray executor on a real Ray cluster: a head and one more node on loopback, one CPU each.

Part of the test suite (CI runs it); ``tox -e cluster`` runs this file alone.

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
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[2]
# About a minute and a half on 2 idle cores, three minutes with a second copy of the suite beside it;
# QARL_BENCH_CLUSTER_TESTS=0 leaves the cluster out (the unit tests below still run).
SKIP_CLUSTER = pytest.mark.skipif(os.environ.get("QARL_BENCH_CLUSTER_TESTS") == "0",
                                  reason="QARL_BENCH_CLUSTER_TESTS=0: the two-node Ray cluster is left out")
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
        _ray_start(["--head", "--port", str(port), "--temp-dir", temp_dir, "--include-dashboard", "false",
                    "--dashboard-port", str(_free_port()), "--ray-client-server-port", str(_free_port()),
                    "--dashboard-agent-listen-port", str(_free_port()), *common], env, temp_dir,
                   cleanup=lambda: _stop(temp_dir, port))
        _ray_start(["--address", address, "--dashboard-agent-listen-port", str(_free_port()), *common],
                   env, temp_dir)
        yield address, env
    finally:
        _stop(temp_dir, port)
        shutil.rmtree(temp_dir, ignore_errors=True)


AGENTS = ("dashboard/agent.py", "runtime_env/agent/main.py")


def _ray_start(args: list[str], env: dict, temp_dir: str, cleanup=None, tries: int = 3) -> None:
    """``ray start``; its raylet gives up on a node agent that has not started within a fixed 15 s
    (ray-project/ray#65983), so on a loaded machine the agents get a higher priority while they start
    (when this process may give it), and a start that failed that way is tried again."""
    for attempt in range(1, tries + 1):
        start = subprocess.Popen([str(RAY), "start", *args], env=env, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
        boosted: set[int] = set()
        while start.poll() is None:
            boosted |= _boost_agents(temp_dir, boosted)
            time.sleep(0.05)
        _, err = start.communicate(timeout=300)
        if start.returncode == 0:
            return
        crashes = [line for log in Path(temp_dir).glob("session_latest/logs/raylet*.out")
                   for line in log.read_text(errors="replace").splitlines() if "Check failed" in line]
        reason = crashes[-1] if crashes else (err.strip().splitlines() or ["?"])[-1]
        if "Timed out waiting for file" not in reason or attempt == tries:
            raise AssertionError(f"ray start {' '.join(args[:2])} failed (try {attempt}): {reason}")
        if cleanup is not None:
            cleanup()


def _boost_agents(temp_dir: str, done: set[int]) -> set[int]:
    """Raise the priority of this cluster's starting agents, and of nothing else: a raylet's children,
    the workers that train, would inherit it (root only; the agents idle once started)."""
    if os.geteuid() != 0:
        return set()
    found = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) in done:
            continue
        try:
            cmdline = (proc / "cmdline").read_bytes()
            script = cmdline.split(b"\0")[:3]  # python3 -u AGENT ...: never the raylet that names it
            if temp_dir.encode() in cmdline and any(arg.endswith(a.encode()) for arg in script
                                                    for a in AGENTS):
                os.setpriority(os.PRIO_PROCESS, int(proc.name), -10)
                found.add(int(proc.name))
        except OSError:
            continue
    return found


def _stop(temp_dir: str, port: int) -> None:
    """What `ray stop` does, for this cluster only (`ray stop` ends every Ray on the machine)."""
    pids = _cluster_pids(temp_dir, port)
    _signal(pids, signal.SIGTERM)
    with contextlib.suppress(AssertionError):
        wait_until(lambda: not any(_alive(p) for p in pids), "the test cluster to stop", 10, 0.2)
    pids |= _cluster_pids(temp_dir, port)
    _signal(pids, signal.SIGKILL)
    wait_until(lambda: not any(_alive(p) for p in pids), "the test cluster to be killed", 30, 0.2)


def _signal(pids: set[int], signum: int) -> None:
    for pid in pids:
        if _alive(pid):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signum)


def qarl(args: list[str], env: dict, cwd: Path, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "qarl_bench.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300, **kw)


def rows(run: Path, trial_id: str) -> dict:
    """What a run computed for one trial: every stored number except wall-clock times."""
    db = sqlite3.connect(run / "results.sqlite")
    try:
        return {
            "trial": db.execute("SELECT id, status, error, env_steps, updates FROM trials WHERE id=?",
                                (trial_id,)).fetchall(),
            "curves": db.execute("SELECT iteration, env_steps, updates, metric, value FROM curves "
                                 "WHERE trial_id=? ORDER BY iteration, metric", (trial_id,)).fetchall(),
            "evaluations": db.execute("SELECT * FROM evaluations WHERE trial_id=? ORDER BY kind, point",
                                      (trial_id,)).fetchall(),
        }
    finally:
        db.close()


ITERATIONS, EVERY = 16, 2


def suite(folder: Path, seeds: int) -> Path:
    """Tiny SAC, long enough to kill mid-training; a checkpoint every EVERY iterations."""
    path = folder / f"k{seeds}.yaml"
    path.write_text(textwrap.dedent(f"""
        name: k
        seeds: {seeds}
        seed_batch: 1
        budget: {{iterations: {ITERATIONS}, episodes_per_phase: 1, horizon: 60, checkpoint_every: {EVERY}}}
        environments: [cartpole-swingup]
        algorithms:
          - {{name: sac, params: {{hidden: [16, 16], batch_size: 16, learning_starts: 20,
                                  actor_starts: 20}}}}
        evaluation: {{episodes: 1, sweeps: false, grid: false, curve_episodes: 1}}
    """))
    return path


WORKER = re.compile(r"^.*ray worker on \S+, pid (\d+)$", re.M)


def attempts(log: Path) -> list[dict]:
    """A group's log cut at each Ray task that ran it: its pid, where it resumed, what it trained."""
    parts = WORKER.split(log.read_text() if log.exists() else "")
    found = []
    for pid, text in zip(parts[1::2], parts[2::2], strict=True):
        resumed = re.findall(r"resumed from checkpoint after iteration (\d+)", text)
        found.append({"pid": int(pid), "resumed": int(resumed[0]) if resumed else None,
                      "trained": [int(m) for m in re.findall(r"iteration (\d+)/\d+:", text)]})
    return found


def trained(log: Path, attempt: int) -> list[int]:
    """The iterations that the group's attempt number ``attempt`` (from 1) trained so far."""
    found = attempts(log)
    return found[attempt - 1]["trained"] if len(found) >= attempt else []


def running(log: Path, attempt: int) -> int | None:
    """The pid of the group's attempt number ``attempt`` once it has trained an iteration."""
    return attempts(log)[attempt - 1]["pid"] if trained(log, attempt) else None


def assert_each_retry_resumed_from_the_last_checkpoint(log: Path, count: int, complete: bool) -> None:
    """``count`` attempts; each later one starts right after the last checkpoint that the earlier ones
    wrote (the log counts iterations from 1, a checkpoint names the iteration's index), so none
    trains an iteration a checkpoint already holds; if ``complete``, together they trained all."""
    found = attempts(log)
    assert len(found) == count, found
    assert found[0]["resumed"] is None and found[0]["trained"][:1] == [1], found
    for i, attempt in enumerate(found[1:], 1):
        last = max((it for a in found[:i] for it in a["trained"] if it % EVERY == 0), default=0)
        if attempt["resumed"] is None:
            assert last == 0, found
            start = 1
        else:
            start = attempt["resumed"] + 2
            assert start - 1 >= last and (start - 1) % EVERY == 0, found
        assert attempt["trained"] == list(range(start, start + len(attempt["trained"]))), found
    if complete:
        assert set().union(*(a["trained"] for a in found)) == set(range(1, ITERATIONS + 1)), found


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Seed 0 of the kill test's suite, run without interruption by the inline executor."""
    from qarl_bench.run.driver import run_plan
    from qarl_bench.suite.resolve import resolve_file

    folder = tmp_path_factory.mktemp("reference")
    plan = resolve_file(suite(folder, seeds=1))
    assert run_plan(plan, folder / "run", executor="inline", live=False).exit_code == 0
    return plan.trials[0].id, rows(folder / "run", plan.trials[0].id)


class Killer(threading.Thread):
    """Kills, from a thread, the Ray task running a group once its attempt has trained an iteration."""

    def __init__(self, targets: list[tuple[Path, int]]):
        super().__init__(daemon=True)
        self.targets, self.killed, self.error = list(targets), [], None

    def run(self) -> None:
        deadline = time.monotonic() + 400
        try:
            while self.targets:
                assert time.monotonic() < deadline, f"never saw {self.targets} running"
                for target in list(self.targets):
                    pid = running(*target)
                    if pid is not None:
                        os.kill(pid, signal.SIGKILL)
                        self.killed.append(pid)
                        self.targets.remove(target)
                time.sleep(0.05)
        except BaseException as exc:  # noqa: BLE001 - the test thread raises it
            self.error = exc


@pytest.mark.slow
@SKIP_CLUSTER
@pytest.mark.timeout(900)
def test_the_smoke_profile_on_the_cluster_stores_what_the_local_executor_stores(cluster, tmp_path):
    """Same trial ids, same numbers (CPU), whichever executor ran them (the next test runs a command
    a second time and checks that it executes nothing)."""
    from qarl_bench.suite.resolve import resolve_file

    address, env = cluster
    mujoco = ROOT / "suites" / "mujoco.yaml"
    runs = {"local": tmp_path / "local", "ray": tmp_path / "ray"}
    local = qarl(["run", str(mujoco), "--profile", "smoke", "--out", str(runs["local"]), "--plain",
                  "--executor", "local", "--jobs", "2"], env, tmp_path)
    assert local.returncode == 0, local.stderr
    ray = qarl(["run", str(mujoco), "--profile", "smoke", "--out", str(runs["ray"]), "--plain",
                "--executor", "ray", "--address", address], env, tmp_path)
    assert ray.returncode == 0, ray.stderr
    trials = resolve_file(mujoco, profile="smoke").trials
    assert len(trials) == 4
    for trial in trials:
        stored = {name: rows(run, trial.id) for name, run in runs.items()}
        assert stored["ray"]["trial"][0][1] == "done", stored["ray"]["trial"]
        assert stored["ray"]["curves"] and stored["ray"]["evaluations"]
        assert stored["ray"] == stored["local"], trial.id


@pytest.mark.slow
@SKIP_CLUSTER
@pytest.mark.timeout(1800)  # its waits end it sooner; a loaded machine may take minutes per process
def test_killed_driver_and_killed_workers_on_a_two_node_cluster(cluster, reference, tmp_path, capsys,
                                                                monkeypatch):
    """Two groups side by side, one per node. The driver is killed mid-training and the same command
    run again; in that run one group's task is killed once (retried from its checkpoint: the result
    equals an uninterrupted inline run) and the other's twice (--max-retries 1 spent: stored failed,
    the rest finishes); a third run executes nothing."""
    from qarl_bench.cli import main
    from qarl_bench.run.worker import GroupJob
    from qarl_bench.suite.resolve import resolve_file

    address, env = cluster
    path, run = suite(tmp_path, seeds=2), tmp_path / "run"
    trials = sorted(resolve_file(path).trials, key=lambda t: t.seed)
    trial_id, expected = reference
    assert trials[0].id == trial_id  # seed 0 is the same trial whatever the number of seeds
    a, b = (run / "groups" / GroupJob([t], run).id / "log.txt" for t in trials)
    command = ["run", str(path), "--out", str(run), "--executor", "ray", "--address", address,
               "--max-retries", "1", "--plain"]

    driver = subprocess.Popen([sys.executable, "-m", "qarl_bench.cli", *command], cwd=tmp_path, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: 3 in trained(a, 1) and 3 in trained(b, 1),
                   "both groups to train iteration 3", timeout=400)
    finally:
        driver.kill()  # SIGKILL: the driver has no chance to clean up
        _, err = driver.communicate(timeout=60)
    assert driver.returncode == -signal.SIGKILL, err
    # the dead driver's tasks die with its Ray job: they cannot go on writing the groups' checkpoints
    first = [attempts(log)[0]["pid"] for log in (a, b)]
    wait_until(lambda: not any(_alive(pid) for pid in first), "the dead driver's tasks to end", 120)

    for key in ("RAY_USAGE_STATS_ENABLED", "RAY_AUTH_MODE"):
        monkeypatch.setenv(key, env[key])
    killer = Killer([(a, 2), (b, 2), (b, 3)])
    killer.start()
    capsys.readouterr()
    code = main(command)  # the same command again, in this process
    killer.join(timeout=10)
    out = capsys.readouterr().out
    assert killer.error is None, killer.error
    assert len(killer.killed) == 3
    assert code == 1, out
    assert "2 trial(s) executed, 1 done, 1 failed" in out
    assert_each_retry_resumed_from_the_last_checkpoint(a, 3, complete=True)
    assert_each_retry_resumed_from_the_last_checkpoint(b, 3, complete=False)
    assert rows(run, trial_id) == expected
    failed = rows(run, trials[1].id)["trial"][0]
    assert failed[1] == "failed" and "the Ray worker running this group died 2 time(s)" in failed[2]
    assert "max_retries 1" in failed[2]
    attempts_a, attempts_b = attempts(a), attempts(b)

    assert main(command) == 1  # the failed trial stays failed until --rerun-failed
    again = capsys.readouterr().out
    assert "1 already complete, nothing to do; 1 failed before (retry with --rerun-failed)" in again
    assert attempts(a) == attempts_a and attempts(b) == attempts_b  # nothing ran: no task started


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

    from qarl_bench.registry import build_registry
    from qarl_bench.run.ray_executor import RayOptions, group_memory, group_resources, replay_bytes
    from qarl_bench.run.worker import GroupJob
    from qarl_bench.suite.resolve import resolve_file

    paper = tmp_path / "paper.yaml"  # the paper profile's budget, one of its groups
    paper.write_text(textwrap.dedent("""
        name: paper
        seeds: 5
        budget: {iterations: 200, episodes_per_phase: 5, horizon: 500, checkpoint_every: 5}
        environments: [cheetah-run]
        algorithms: [qarl]
    """))
    registry = build_registry()
    pick = resolve_file(paper, registry=registry).trials
    job = GroupJob(pick, tmp_path, registry=registry)  # as the driver makes it
    # cheetah-run: 17 observations (+1 curriculum value), 6 protagonist and 6 adversary actions;
    # 500,000 transitions per player and seed at the paper's budget
    assert replay_bytes(job) == 5 * 500_000 * 4 * ((2 * 18 + 6 + 3) + (2 * 18 + 6 + 3))
    res = group_resources(job, RayOptions())
    assert res["num_cpus"] == 1 and res["num_gpus"] == 0 and res["max_retries"] == 2
    assert res["memory"] == group_memory(job) > 2 * replay_bytes(job)
    cuda = GroupJob([dataclasses.replace(t, device="cuda") for t in pick], tmp_path, threads=4,
                    registry=registry)
    assert group_resources(cuda, RayOptions())["num_gpus"] == 1
    assert group_resources(cuda, RayOptions())["num_cpus"] == 4
    cuda.max_retries = 5  # the run's --max-retries
    forced = group_resources(cuda, RayOptions(cpus=2, gpus=0.5, memory=2**30))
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
