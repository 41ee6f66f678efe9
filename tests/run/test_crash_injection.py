"""kill -9 at seeded random moments, of the driver, of a worker and of a worker in the middle of writing a
checkpoint, each followed by the same command: the store ends equal, row for row, to an uninterrupted
run's (every trial once, curves, every evaluation kind, counters), and SQLite finds it intact.

The driver runs in a fork of this process (``cli.main`` with the command's arguments) and forks its
workers, all from a process with every module imported and the registry built: that spares an
interpreter start per driver and per replaced worker (seconds each on a loaded machine). The spawned
workers of real runs are killed by tests/run/test_faults.py.
"""

from __future__ import annotations

import json
import math
import os
import random
import signal
import sqlite3
import sys
import textwrap
import time
from pathlib import Path

import pytest

from qarl_bench import cli
from qarl_bench.run import executor
from qarl_bench.run.worker import process_registry

PLUGINS = Path(__file__).parent / "plugins"
INJECTIONS = 21
SEED = 20261216
SUITE = """
    name: k
    seeds: 2
    budget: {iterations: 4, episodes_per_phase: 1, horizon: 30, checkpoint_every: 2}
    environments:
      - preset: cartpole-swingup
        robustness: {pole_mass: {points: 2}, cart_mass: {points: 2}}
    algorithms:
      - {name: rarl, params: {hidden: [8, 8], batch_size: 8, learning_starts: 30, actor_starts: 30}}
      - {name: ballast, params: {megabytes: 16}}
    evaluation: {episodes: 1, curve_episodes: 1, best_response: {steps: 60}}
"""
QUERIES = {
    "trials": "SELECT id, status, env_steps, updates FROM trials ORDER BY id",
    "curves": "SELECT trial_id, iteration, env_steps, updates, metric, value FROM curves "
              "ORDER BY trial_id, iteration, metric",
    "evaluations": "SELECT * FROM evaluations ORDER BY trial_id, kind, point",
}


def rows(run: Path, sql: str) -> list[tuple]:
    db = sqlite3.connect(run / "results.sqlite", timeout=30)
    try:
        return db.execute(sql).fetchall()
    finally:
        db.close()


def same(got: list[tuple], want: list[tuple]) -> bool:
    """Row for row the same; numbers equal to 1e-6 relative: the same trial in two runs of this suite
    was once seen to differ by one float32 ulp in one logged mean (iteration 0's entropy), with every
    other number equal."""

    def close(x, y) -> bool:
        if isinstance(x, str) and x.startswith("[") and isinstance(y, str):
            x, y = json.loads(x), json.loads(y)
        if isinstance(x, list) and isinstance(y, list):
            return len(x) == len(y) and all(map(close, x, y))
        if isinstance(x, float) and isinstance(y, float):
            return math.isclose(x, y, rel_tol=1e-6, abs_tol=1e-12)
        return x == y

    return len(got) == len(want) and all(len(g) == len(w) and all(map(close, g, w))
                                         for g, w in zip(got, want, strict=True))


def stored(run: Path) -> int:
    try:
        return rows(run, "SELECT (SELECT COUNT(*) FROM curves) + (SELECT COUNT(*) FROM evaluations)")[0][0]
    except sqlite3.OperationalError:
        return 0


class Driver:
    """``qarl-bench run`` in a forked child; its output goes to a file."""

    started: list[Driver] = []  # the test kills those still running when it ends, passed or not

    def __init__(self, argv: list[str], log: Path):
        self.pid = os.fork()
        if self.pid == 0:  # pragma: no cover - the child
            try:
                fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
                os.dup2(fd, 1)
                os.dup2(fd, 2)
                executor.LocalExecutor.start_method = "fork"
                code = cli.main(argv)
            except BaseException:
                code = 99
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
        self.code: int | None = None
        Driver.started.append(self)

    def poll(self) -> int | None:
        if self.code is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.code = os.waitstatus_to_exitcode(status)
        return self.code

    def wait(self, timeout: float = 600) -> int:
        deadline = time.monotonic() + timeout
        while self.poll() is None:
            assert time.monotonic() < deadline, "the run did not end"
            time.sleep(0.05)
        return self.code

    def processes(self) -> dict[int, str]:
        """Worker processes and the resource tracker of this driver."""
        out = {}
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                status = (entry / "status").read_text()
                ppid = next(ln for ln in status.splitlines() if ln.startswith("PPid:")).split()[1]
                if int(ppid) == self.pid and "zombie" not in status:
                    out[int(entry.name)] = (entry / "cmdline").read_bytes().decode(errors="replace")
            except (OSError, StopIteration):
                continue
        return out

    def workers(self) -> list[int]:
        return list(self.processes())


def gone(pids) -> bool:
    for p in pids:
        try:
            if "zombie" not in Path(f"/proc/{p}/status").read_text():
                return False
        except OSError:
            pass
    return True


def writing_checkpoint(pids) -> int | None:
    """The process among ``pids`` that has a checkpoint.tmp open, if any."""
    for p in pids:
        try:
            for fd in os.listdir(f"/proc/{p}/fd"):
                if os.readlink(f"/proc/{p}/fd/{fd}").endswith("checkpoint.tmp"):
                    return p
        except OSError:
            continue
    return None


def until(condition, driver: Driver, timeout: float = 900, every: float = 0.02) -> bool:
    """Wait for ``condition``; False when the run ended first."""
    deadline = time.monotonic() + timeout
    while not condition():
        if driver.poll() is not None:
            return False
        assert time.monotonic() < deadline, "timed out waiting for an injection moment"
        time.sleep(every)
    return True


@pytest.fixture
def warm_registry(monkeypatch):
    """The test plugins' registry, built here once so that every forked driver (``cli.main`` builds
    its own from the modules imported here) and worker (it inherits this one) has it at once."""
    monkeypatch.setenv("QARL_BENCH_PLUGINS", str(PLUGINS))
    process_registry.cache_clear()
    process_registry()
    yield
    process_registry.cache_clear()
    for driver in Driver.started:  # its workers follow it within a second
        if driver.poll() is None:
            os.kill(driver.pid, signal.SIGKILL)
            driver.wait()
    Driver.started.clear()


@pytest.mark.slow
@pytest.mark.timeout(1800)  # about 21 short runs: minutes on a loaded machine
def test_kill_9_anywhere_then_the_same_command_gives_the_uninterrupted_store(tmp_path, warm_registry):
    suite = tmp_path / "k.yaml"
    suite.write_text(textwrap.dedent(SUITE))
    rng = random.Random(SEED)

    def command(out: Path) -> list[str]:
        return ["run", str(suite), "--out", str(out), "--jobs", "2", "--plain", "--max-retries", "50"]

    reference = tmp_path / "reference"
    assert Driver(command(reference), tmp_path / "reference.log").wait() == 0
    expected = {name: rows(reference, sql) for name, sql in QUERIES.items()}
    total = stored(reference)
    assert {kind for (_, kind, *_) in expected["evaluations"]} == {
        "nominal", "adversary", "sweep", "grid", "best_response"}

    outcomes: list[str] = []
    round_ = 0
    while len(outcomes) < INJECTIONS:
        round_ += 1
        run = tmp_path / f"round{round_}"
        runs = 0
        while True:
            runs += 1
            assert runs < 40, "the chain of runs does not converge"
            driver = Driver(command(run), tmp_path / f"round{round_}.log")
            killed = False
            while len(outcomes) < INJECTIONS:
                kind = rng.choice(["driver", "worker", "checkpoint-worker", "checkpoint-all"])
                if kind.startswith("checkpoint"):
                    hit = until(lambda d=driver: writing_checkpoint(d.workers()) is not None, driver,
                                every=0.001)
                else:
                    target = stored(run) + rng.randint(1, max(2, total // 6))
                    hit = until(lambda r=run, n=target: stored(r) >= n, driver)
                    time.sleep(rng.uniform(0, 0.3))
                if not hit or driver.poll() is not None:
                    break
                everyone = list(driver.processes())
                if kind == "worker":
                    workers = driver.workers()
                    if not workers:
                        continue
                    os.kill(rng.choice(workers), signal.SIGKILL)
                elif kind == "checkpoint-worker":
                    writer = writing_checkpoint(driver.workers())
                    if writer is None:
                        continue
                    os.kill(writer, signal.SIGKILL)
                else:
                    writer = writing_checkpoint(driver.workers()) if kind == "checkpoint-all" else None
                    os.kill(driver.pid, signal.SIGKILL)
                    if writer is not None:
                        os.kill(writer, signal.SIGKILL)
                    killed = True
                outcomes.append(kind)
                print(f"injection {len(outcomes)}: {kind} in round {round_}", flush=True)
                if killed:
                    break
            if killed:
                driver.wait()
                deadline = time.monotonic() + 30
                while not gone(everyone):  # a dead driver's workers leave within seconds
                    assert time.monotonic() < deadline, f"processes {everyone} outlived their driver"
                    time.sleep(0.05)
                continue
            code = driver.wait()
            assert code == 0, (tmp_path / f"round{round_}.log").read_text()[-3000:]
            break
        assert rows(run, "PRAGMA integrity_check") == [("ok",)]
        for name, sql in QUERIES.items():
            assert same(rows(run, sql), expected[name]), f"round {round_}: {name} differ"
        assert Driver(command(run), tmp_path / "again.log").wait() == 0  # nothing left to do
    counts = {k: outcomes.count(k) for k in sorted(set(outcomes))}
    print(f"{len(outcomes)} injections in {round_} rounds: {counts}")
