"""Faults injected into live runs: late events, dying and hanging workers, plugins that crash, a killed
driver. Each fault costs its own group at most; the rest of the run finishes, and a rerun repairs it."""

from __future__ import annotations

import os
import signal
import sqlite3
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


@pytest.fixture
def plugins(monkeypatch):
    """The test plugins for this process's driver and its spawned workers; their registry."""
    from qarl_bench.registry import build_registry

    monkeypatch.setenv("QARL_BENCH_PLUGINS", str(PLUGINS))
    return build_registry()


def run_here(suite: Path, out: Path, registry, **options):
    """``run`` with the driver in this process (no interpreter start) and spawned workers, as in a run."""
    from qarl_bench.run import driver
    from qarl_bench.suite.resolve import resolve_file

    plan = resolve_file(suite, registry=registry)
    return driver.run_plan(plan, out, live=False, registry=registry, **options)


class Driver:
    """``qarl-bench run`` in a fork of this process (modules imported): its workers are spawned."""

    def __init__(self, argv: list[str], log: Path):
        from qarl_bench import cli

        self.pid = os.fork()
        if self.pid == 0:  # pragma: no cover - the child
            try:
                fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
                os.dup2(fd, 1)
                os.dup2(fd, 2)
                code = cli.main(argv)
            except BaseException:
                code = 99
            os._exit(code)

    def kill(self) -> None:
        os.kill(self.pid, signal.SIGKILL)
        os.waitpid(self.pid, 0)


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


def test_events_that_arrive_after_their_result_are_all_stored(tmp_path, plugins):
    # `late` sends its evaluation rows and its last curve rows 3 s after its result: the driver must
    # wait for every event the worker announced before it marks the trial done.
    s = write_suite(tmp_path, "[late]", iterations=2,
                    evaluation="{episodes: 1, sweeps: true, grid: false, curve_episodes: 1}")
    run, expected = tmp_path / "run", tmp_path / "inline"
    assert run_here(s, run, plugins, executor="local", jobs=1).exit_code == 0
    assert run_here(s, expected, plugins, executor="inline").exit_code == 0
    query = "SELECT kind, point, return_mean FROM evaluations ORDER BY kind, point"
    assert len(rows(run, query)) > 1 and rows(run, query) == rows(expected, query)
    assert rows(run, "SELECT DISTINCT iteration FROM curves ORDER BY 1") == [(0,), (1,)]
    assert rows(run, "SELECT status FROM trials") == [("done",)]


def test_each_fault_fails_only_its_group_and_rerun_failed_retries_it(tmp_path, plugins, monkeypatch,
                                                                       capfd):
    # One run of six groups on two workers: a plugin that raises, returns a nan loss, hangs past the
    # timeout, exits once (its worker is replaced and the group resumes from its checkpoint) and
    # segfaults every time (retried once, then failed).
    faults = "{1: raise, 2: nan, 3: hang, 4: exit-once, 5: segfault}"
    s = write_suite(tmp_path, "[{name: faulty, params: {at: 1, faults: " + faults + "}}]", seeds=6)
    run = tmp_path / "run"
    monkeypatch.setenv("QARL_BENCH_TEST_FAULTS", str(tmp_path))
    summary = run_here(s, run, plugins, executor="local", jobs=2, max_retries=1, timeout=20)
    err = capfd.readouterr().err
    assert summary.exit_code == 1 and summary.failed == 4, err
    assert "Traceback" not in err
    assert "exited with code 4; retrying from the last checkpoint (1 of 1)" in err
    status = {seed: (st, err) for seed, st, err in rows(run, "SELECT seed, status, error FROM trials")}
    assert status[0] == status[4] == ("done", None)
    reasons = {1: "boom at iteration 1", 2: "non-finite loss at iteration 1 of seed 2: loss/test=nan",
               3: "ran past its timeout of 20 s", 5: "was killed by SIGSEGV (2 time(s), 1 retries allowed)"}
    for seed, reason in reasons.items():
        assert status[seed][0] == "failed" and reason in status[seed][1], (seed, status[seed])
    assert rows(run, "SELECT COUNT(*) FROM curves WHERE metric='loss/test' AND value IS NULL") == [(0,)]
    exited = next(p for p in (run / "trials").iterdir() if '"seed": 4' in (p / "config.json").read_text())
    assert "resumed from checkpoint after iteration 0" in (exited / "log.txt").read_text()
    monkeypatch.delenv("QARL_BENCH_TEST_FAULTS")
    retry = run_here(s, run, plugins, executor="local", jobs=2, rerun_failed=True)
    assert retry.exit_code == 0 and (retry.executed, retry.done) == (4, 4), \
        rows(run, "SELECT seed, error FROM trials WHERE status='failed'")
    assert rows(run, "SELECT COUNT(DISTINCT trial_id || '/' || iteration) FROM curves") == [(12,)]
    assert rows(run, "SELECT COUNT(*) FROM evaluations WHERE kind='nominal'") == [(6,)]


@pytest.mark.parametrize("moment", ["starting", "training"])
def test_a_killed_driver_leaves_no_process_behind(tmp_path, plugins, moment):
    # Killed while its workers still start (they have not yet learnt who their parent is), or while
    # they train: every worker and the resource tracker exit within seconds.
    s = write_suite(tmp_path, "[random]", seeds=2, iterations=200, horizon=100)
    s.write_text(s.read_text().replace("seeds: 2", "seeds: 2\nseed_batch: 1"))
    run = tmp_path / "run"
    driver = Driver(["run", str(s), "--out", str(run), "--jobs", "2", "--plain"], tmp_path / "log")
    try:
        if moment == "starting":
            wait_until(lambda: sum("spawn_main" in c for c in children(driver.pid).values()) == 2,
                       "two worker processes", every=0.01)
        else:
            wait_until(lambda: rows(run, "SELECT COUNT(DISTINCT trial_id) FROM curves")[0][0] == 2,
                       "curve rows of both workers")
        left = list(children(driver.pid))
        assert len(left) >= 2
    finally:
        driver.kill()
    wait_until(lambda: not alive(left), f"the processes {left} of the killed driver to exit", timeout=30)


def test_a_worker_hanging_while_it_loads_the_plugins_honours_the_timeout(tmp_path, plugins,
                                                                         monkeypatch):
    # The worker's import of a plugin never returns: no first event ever comes. The group fails
    # after its timeout, counted from when it was sent, instead of the run waiting for ever.
    monkeypatch.setenv("QARL_BENCH_PLUGINS", f"{PLUGINS}{os.pathsep}{PLUGINS.parent / 'plugins_hang'}")
    monkeypatch.setenv("QARL_BENCH_TEST_HANG", "1")
    s = write_suite(tmp_path, "[random]")
    run = tmp_path / "run"
    start = time.monotonic()
    summary = run_here(s, run, plugins, executor="local", jobs=1, timeout=8)
    assert summary.exit_code == 1 and summary.failed == 1
    (status, error), = rows(run, "SELECT status, error FROM trials")
    assert status == "failed" and "did not start the group within its timeout of 8 s" in error
    assert time.monotonic() - start < 120


def test_an_inline_plugin_calling_os_exit_fails_its_group_with_a_message(tmp_path, plugins,
                                                                         monkeypatch):
    s = write_suite(tmp_path, "[{name: faulty, params: {at: 1, faults: {0: exit}}}]", seeds=2)
    run = tmp_path / "run"
    monkeypatch.setenv("QARL_BENCH_TEST_FAULTS", str(tmp_path))
    summary = run_here(s, run, plugins, executor="inline")
    assert summary.exit_code == 1 and (summary.done, summary.failed) == (1, 1)
    status = dict(rows(run, "SELECT seed, status || ': ' || COALESCE(error, '') FROM trials"))
    assert status[1] == "done: "
    assert status[0].startswith("failed: the group called os._exit(3) (under --executor inline")


def test_an_inline_segfault_says_what_died_and_the_rerun_resumes(tmp_path):
    import subprocess
    import sys

    s = write_suite(tmp_path, "[{name: faulty, params: {at: 1, faults: {0: segfault}}}]")
    run = tmp_path / "run"
    argv = [sys.executable, "-m", "qarl_bench.cli", "run", str(s), "--out", str(run),
            "--executor", "inline", "--plain"]
    crashed = subprocess.run(argv, env=environ(QARL_BENCH_TEST_FAULTS=str(tmp_path)),
                             capture_output=True, text=True)
    assert crashed.returncode == -signal.SIGSEGV
    assert "Segmentation fault" in crashed.stderr and "faults.py" in crashed.stderr, crashed.stderr
    again = subprocess.run(argv, env=environ(), capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert rows(run, "SELECT status FROM trials") == [("done",)]


def test_the_worker_watches_its_driver_before_it_imports_the_package():
    # What a spawned worker imports before its parent watch starts: the standard library only (the
    # package's imports take seconds on a loaded host, and a driver killed meanwhile left workers).
    import subprocess
    import sys

    code = ("import sys; import qarl_bench.run.worker_entry as e; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('numpy', 'torch', 'pydantic', 'mujoco', 'pluggy', 'yaml') or m in "
            "('qarl_bench.registry', 'qarl_bench.run.executor', 'qarl_bench.api')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_the_summary_does_not_count_a_failed_trial_as_complete(tmp_path, plugins, monkeypatch):
    from qarl_bench.cli import _summary_words

    s = write_suite(tmp_path, "[{name: faulty, params: {at: 1, faults: {1: raise}}}]", seeds=3)
    run = tmp_path / "run"
    monkeypatch.setenv("QARL_BENCH_TEST_FAULTS", str(tmp_path))
    assert run_here(s, run, plugins, executor="inline").failed == 1
    again = run_here(s, run, plugins, executor="inline")
    assert (again.executed, again.skipped, again.failed) == (0, 2, 1)
    assert _summary_words(again) == ("2 already complete, nothing to do; 1 failed before (retry "
                                     "with --rerun-failed)")
