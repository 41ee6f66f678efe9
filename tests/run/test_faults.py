"""Faults injected into live runs: late events, dying and hanging workers, plugins that crash, a killed
driver. Each fault costs its own group at most; the rest of the run finishes, and a rerun repairs it."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

PLUGINS = Path(__file__).parent / "plugins"


def wait_until(condition, what: str, timeout: float = 240.0, every: float = 0.05) -> None:
    deadline = time.monotonic() + timeout
    while True:
        try:
            if condition():
                return
        except (sqlite3.OperationalError, OSError):  # a writer holds a lock; a process just exited
            pass
        assert time.monotonic() < deadline, f"timed out after {timeout:.0f} s waiting for {what}"
        time.sleep(every)


def rows(run: Path, sql: str):
    db = sqlite3.connect(run / "results.sqlite")
    try:
        return db.execute(sql).fetchall()
    finally:
        db.close()


def write_suite(folder: Path, algorithms: str, seeds: int = 1, iterations: int = 2, horizon: int = 30,
                extra: str = "", evaluation: str = "{episodes: 1, sweeps: false, grid: false, "
                                                    "curve_episodes: 1}") -> Path:
    path = folder / "s.yaml"
    path.write_text(textwrap.dedent(f"""
        name: s
        seeds: {seeds}
        budget: {{iterations: {iterations}, episodes_per_phase: 1, horizon: {horizon},
                  checkpoint_every: 1{extra}}}
        environments: [cartpole-swingup]
        algorithms: {algorithms}
        evaluation: {evaluation}
    """))
    return path


def environ(**extra: str) -> dict:
    return {**os.environ, "QARL_BENCH_PLUGINS": str(PLUGINS), "MUJOCO_GL": "disable", **extra}


def qarl(folder: Path, *args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "qarl_bench.cli", *args], cwd=folder,
                          env=env or environ(), capture_output=True, text=True, timeout=600)


def popen(folder: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "qarl_bench.cli", *args], cwd=folder, env=environ(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def children(pid: int) -> dict[int, str]:
    """The live child processes of ``pid`` and their command lines."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            status = (entry / "status").read_text()
            ppid = int(next(line for line in status.splitlines() if line.startswith("PPid:")).split()[1])
            if ppid == pid and "zombie" not in status:
                out[int(entry.name)] = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, StopIteration, ValueError):
            continue
    return out


def alive(pids) -> list[int]:
    live = []
    for p in pids:
        try:
            if "zombie" not in Path(f"/proc/{p}/status").read_text():
                live.append(p)
        except OSError:
            pass
    return live


def in_process_store(suite: Path, out: Path) -> Path:
    """The same suite run inline in this process: what the store must hold."""
    from qarl_bench.registry import build_registry
    from qarl_bench.run import driver
    from qarl_bench.suite.resolve import resolve_file

    os.environ["QARL_BENCH_PLUGINS"] = str(PLUGINS)
    try:
        registry = build_registry()
        plan = resolve_file(suite, registry=registry)
        assert driver.run_plan(plan, out, executor="inline", live=False, registry=registry).exit_code == 0
    finally:
        del os.environ["QARL_BENCH_PLUGINS"]
    return out


def test_events_that_arrive_after_their_result_are_all_stored(tmp_path):
    # `late` sends its evaluation rows and its last curve rows 3 s after its result: the driver must
    # wait for every event the worker announced before it marks the trial done.
    s = write_suite(tmp_path, "[late]", iterations=2,
                    evaluation="{episodes: 1, sweeps: true, grid: false, curve_episodes: 1}")
    result = qarl(tmp_path, "run", str(s), "--jobs", "1", "--plain")
    assert result.returncode == 0, result.stderr
    run = tmp_path / "runs" / "s-default"
    expected = in_process_store(s, tmp_path / "inline")
    query = "SELECT kind, point, return_mean FROM evaluations ORDER BY kind, point"
    assert len(rows(run, query)) > 1 and rows(run, query) == rows(expected, query)
    assert rows(run, "SELECT DISTINCT iteration FROM curves ORDER BY 1") == [(0,), (1,)]
    assert rows(run, "SELECT status FROM trials") == [("done",)]


@pytest.mark.slow
def test_each_fault_fails_only_its_group_and_rerun_failed_retries_it(tmp_path):
    faults = "{1: raise, 2: nan, 3: hang, 4: exit, 5: segfault}"
    s = write_suite(tmp_path, "[{name: faulty, params: {at: 1, faults: " + faults + "}}]", seeds=6,
                    extra=", timeout: 20")
    result = qarl(tmp_path, "run", str(s), "--jobs", "2", "--max-retries", "1", "--plain",
                  env=environ(QARL_BENCH_TEST_FAULTS="1"))
    assert result.returncode == 1, result.stderr
    assert "Traceback" not in result.stderr
    run = tmp_path / "runs" / "s-default"
    status = {seed: (st, err) for seed, st, err in rows(run, "SELECT seed, status, error FROM trials")}
    assert status[0] == ("done", None)
    reasons = {1: "boom at iteration 1", 2: "non-finite loss at iteration 1 of seed 2: loss/test=nan",
               3: "ran past its timeout of 20 s", 4: "exited with code 3 (2 time(s), 1 retries allowed)",
               5: "was killed by SIGSEGV (2 time(s)"}
    for seed, reason in reasons.items():
        assert status[seed][0] == "failed" and reason in status[seed][1], (seed, status[seed])
    assert rows(run, "SELECT COUNT(*) FROM curves WHERE metric='loss/test' AND value IS NULL") == [(0,)]
    retry = qarl(tmp_path, "run", str(s), "--jobs", "2", "--rerun-failed", "--plain")
    assert retry.returncode == 0, rows(run, "SELECT seed, error FROM trials WHERE status='failed'")
    assert "5 trial(s) executed, 5 done" in retry.stdout
    assert rows(run, "SELECT COUNT(DISTINCT trial_id || '/' || iteration) FROM curves") == [(12,)]
    assert rows(run, "SELECT COUNT(*) FROM evaluations WHERE kind='nominal'") == [(6,)]


def test_a_killed_worker_is_replaced_and_its_group_resumes(tmp_path):
    s = write_suite(tmp_path, "[random]", seeds=1, iterations=30, horizon=100)
    proc = popen(tmp_path, "run", str(s), "--jobs", "1", "--plain")
    run = tmp_path / "runs" / "s-default"
    try:
        wait_until(lambda: rows(run, "SELECT COUNT(DISTINCT iteration) FROM curves")[0][0] >= 3,
                   "three iterations")
        workers = [p for p, cmd in children(proc.pid).items() if "spawn_main" in cmd]
        assert len(workers) == 1
        os.kill(workers[0], signal.SIGKILL)
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "was killed by SIGKILL; retrying from the last checkpoint (1 of 2)" in err
    assert rows(run, "SELECT status FROM trials") == [("done",)]
    assert rows(run, "SELECT COUNT(DISTINCT iteration) FROM curves") == [(30,)]
    log = next((run / "groups").iterdir()) / "log.txt"
    assert "resumed from checkpoint" in log.read_text()


@pytest.mark.parametrize("moment", ["starting", "training"])
def test_a_killed_driver_leaves_no_process_behind(tmp_path, moment):
    # Killed while its workers still start (they have not yet learnt who their parent is), or while
    # they train: every worker and the resource tracker exit within seconds.
    s = write_suite(tmp_path, "[random]", seeds=2, iterations=200, horizon=100, extra="")
    s.write_text(s.read_text().replace("seeds: 2", "seeds: 2\nseed_batch: 1"))
    proc = popen(tmp_path, "run", str(s), "--jobs", "2", "--plain")
    run = tmp_path / "runs" / "s-default"
    try:
        if moment == "starting":
            wait_until(lambda: sum("spawn_main" in c for c in children(proc.pid).values()) == 2,
                       "two worker processes", every=0.01)
        else:
            wait_until(lambda: rows(run, "SELECT COUNT(DISTINCT trial_id) FROM curves")[0][0] == 2,
                       "curve rows of both workers")
        left = list(children(proc.pid))
        assert len(left) >= 2
    finally:
        proc.kill()
        proc.communicate(timeout=30)
    wait_until(lambda: not alive(left), f"the processes {left} of the killed driver to exit", timeout=30)
