"""Running a suite: results stored, resume executes nothing twice, failures isolated, one live run."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

PLUGIN = textwrap.dedent('''
    from qarl_bench.api import AlgorithmComponent, Capabilities
    from qarl_bench.hookspecs import hookimpl
    from qarl_bench.builtins.random_agent import RandomAgent, RandomParams


    class Explodes(RandomAgent):
        def train_iteration(self, iteration):
            if 1 in self.ctx.seeds and iteration == 1:
                raise RuntimeError("boom at iteration 1")
            return super().train_iteration(iteration)


    @hookimpl
    def register_algorithms(registry):
        registry.add_algorithm(AlgorithmComponent(
            name="explodes", description="fails on seed 1 (a test plugin)", params=RandomParams,
            build=Explodes, capabilities=Capabilities(seed_batching=False)))
''')


def wait_until(condition, what: str, timeout: float = 240.0) -> None:
    """Poll a condition on a live run (a store being written by another process) until it holds."""
    deadline = time.monotonic() + timeout
    while not _holds(condition):
        assert time.monotonic() < deadline, f"timed out after {timeout:.0f} s waiting for {what}"
        time.sleep(0.1)


def _holds(condition) -> bool:
    try:
        return bool(condition())
    except (sqlite3.OperationalError, OSError):  # a writer holds a lock; a process just exited
        return False


def curve_rows(run: Path) -> int:
    return rows(run, "SELECT COUNT(*) FROM curves")[0][0] if (run / "results.sqlite").exists() else 0


def suite(tmp_path: Path, algorithms="[random]", iterations=3, horizon=40, seeds=2) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(f"""
        name: s
        seeds: {seeds}
        budget: {{iterations: {iterations}, episodes_per_phase: 1, horizon: {horizon},
                  checkpoint_every: 1}}
        environments: [cartpole-swingup]
        algorithms: {algorithms}
        evaluation: {{episodes: 1, sweeps: false, grid: false, curve_episodes: 1}}
    """))
    return path


def env(tmp_path: Path) -> dict:
    plugins = tmp_path / "plugins"
    plugins.mkdir(exist_ok=True)
    (plugins / "explodes.py").write_text(PLUGIN)
    return {**os.environ, "QARL_BENCH_PLUGINS": str(plugins), "MUJOCO_GL": "disable"}


def qarl(tmp_path, *args, **kw):
    return subprocess.run([sys.executable, "-m", "qarl_bench.cli", *args], cwd=tmp_path,
                          env=env(tmp_path), capture_output=True, text=True, timeout=300, **kw)


def rows(run: Path, sql: str):
    db = sqlite3.connect(run / "results.sqlite")
    try:
        return db.execute(sql).fetchall()
    finally:
        db.close()


def test_run_then_resume_executes_nothing(tmp_path):
    s = suite(tmp_path)
    first = qarl(tmp_path, "run", str(s), "--jobs", "2")
    assert first.returncode == 0, first.stderr
    assert "2 trial(s) executed, 2 done" in first.stdout
    run = tmp_path / "runs" / "s-default"
    assert rows(run, "SELECT status, COUNT(*) FROM trials GROUP BY status") == [("done", 2)]
    assert rows(run, "SELECT COUNT(DISTINCT iteration) FROM curves")[0][0] == 3
    assert rows(run, "SELECT COUNT(*) FROM evaluations WHERE kind='nominal'")[0][0] == 2
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["versions"]["mujoco"] and manifest["suite_file_sha256"]
    for tid, in rows(run, "SELECT id FROM trials"):
        assert (run / "trials" / tid / "config.json").exists()
        assert (run / "trials" / tid / "checkpoint.pt").exists()
    second = qarl(tmp_path, "run", str(s), "--jobs", "2")
    assert second.returncode == 0
    assert "2 already complete, nothing to do" in second.stdout


def test_failing_trial_does_not_stop_the_others(tmp_path):
    s = suite(tmp_path, algorithms="[explodes]")
    result = qarl(tmp_path, "run", str(s), "--jobs", "2")
    assert result.returncode == 1
    run = tmp_path / "runs" / "s-default"
    status = dict(rows(run, "SELECT seed, status FROM trials"))
    assert status == {0: "done", 1: "failed"}
    error = rows(run, "SELECT error FROM trials WHERE seed=1")[0][0]
    assert "boom at iteration 1" in error and "Traceback" in error
    assert "Traceback" not in result.stderr
    again = qarl(tmp_path, "run", str(s))
    assert again.returncode == 1 and "nothing to do" in again.stdout
    retry = qarl(tmp_path, "run", str(s), "--rerun-failed")
    assert "1 trial(s) executed" in retry.stdout and retry.returncode == 1
    assert "resumed from checkpoint after iteration 0" in (
        run / "trials" / rows(run, "SELECT id FROM trials WHERE seed=1")[0][0] / "log.txt"
    ).read_text()


def test_second_live_run_is_refused(tmp_path):
    # A budget no test machine finishes in time, so the first run is surely alive when the second
    # starts; it is stopped with Ctrl-C afterwards, which must leave the store intact too.
    s = suite(tmp_path, iterations=100_000, horizon=100, seeds=1)
    env_ = env(tmp_path)
    first = subprocess.Popen([sys.executable, "-m", "qarl_bench.cli", "run", str(s), "--jobs", "1",
                              "--plain"], cwd=tmp_path, env=env_, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    run = tmp_path / "runs" / "s-default"
    wait_until(lambda: curve_rows(run) > 0, "the first run's first curve rows")
    try:
        assert first.poll() is None, "the first run ended before the second could start"
        second = qarl(tmp_path, "run", str(s))
        assert second.returncode == 2
        assert "in use by a live run" in second.stderr and len(second.stderr.strip().splitlines()) == 1
    finally:
        first.send_signal(signal.SIGINT)
        out, err = first.communicate(timeout=120)
    assert first.returncode == 130, err
    assert rows(run, "PRAGMA integrity_check") == [("ok",)]
    assert rows(run, "SELECT status FROM trials") == [("pending",)]
    assert rows(run, "SELECT COUNT(*) FROM curves")[0][0] > 0  # what the first run stored is kept


def test_interrupt_then_resume_matches_uninterrupted(tmp_path):
    straight = tmp_path / "straight"
    interrupted = tmp_path / "interrupted"
    for d in (straight, interrupted):
        d.mkdir()
    s_straight = suite(straight, iterations=30, horizon=100, seeds=1)
    s_inter = suite(interrupted, iterations=30, horizon=100, seeds=1)
    assert qarl(straight, "run", str(s_straight)).returncode == 0
    proc = subprocess.Popen([sys.executable, "-m", "qarl_bench.cli", "run", str(s_inter), "--plain"],
                            cwd=interrupted, env=env(interrupted), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    run = interrupted / "runs" / "s-default"
    wait_until(lambda: curve_rows(run) > 20, "20 curve rows")
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=120)
    assert proc.returncode == 130
    assert rows(run, "SELECT status FROM trials") == [("pending",)]
    resumed = qarl(interrupted, "run", str(s_inter))
    assert resumed.returncode == 0 and "1 trial(s) executed" in resumed.stdout
    query = "SELECT iteration, metric, value, env_steps FROM curves ORDER BY iteration, metric"
    assert rows(run, query) == rows(straight / "runs" / "s-default", query)


def test_changed_evaluation_reevaluates_without_training(tmp_path):
    from qarl_bench.run.driver import run_plan
    from qarl_bench.suite.resolve import resolve_file

    s = suite(tmp_path, seeds=1)
    run = tmp_path / "run"
    assert run_plan(resolve_file(s), run, executor="inline", live=False).exit_code == 0
    log = next((run / "groups").iterdir()) / "log.txt"
    trained = log.read_text().count("iteration 3/3")
    s.write_text(s.read_text().replace("episodes: 1,", "episodes: 3,"))
    summary = run_plan(resolve_file(s), run, executor="inline", live=False)
    assert summary.executed == 1 and summary.exit_code == 0
    assert log.read_text().count("iteration 3/3") == trained  # no training iteration ran again
    assert rows(run, "SELECT episodes FROM evaluations WHERE kind='nominal'") == [(3,)]
    assert rows(run, "SELECT COUNT(DISTINCT iteration) FROM curves") == [(3,)]


def test_changed_suite_keeps_old_trials_but_reports_the_current_plan(tmp_path):
    import csv

    from qarl_bench.report import write_report
    from qarl_bench.run.driver import run_plan
    from qarl_bench.suite.resolve import resolve_file

    s = suite(tmp_path, seeds=1, iterations=1)
    run = tmp_path / "run"
    old = resolve_file(s).trials[0].id
    assert run_plan(resolve_file(s), run, executor="inline", live=False).exit_code == 0
    s.write_text(s.read_text().replace("horizon: 40", "horizon: 30"))
    new = resolve_file(s).trials[0].id
    assert new != old
    assert run_plan(resolve_file(s), run, executor="inline", live=False).exit_code == 0
    assert sorted(rows(run, "SELECT id, status FROM trials")) == sorted([(old, "done"), (new, "done")])
    write_report([run], tmp_path / "report")
    with open(tmp_path / "report" / "results.csv") as f:
        reported = {row["trial_id"] for row in csv.DictReader(f)}
    assert reported == {new}


def test_killed_driver_leaves_no_worker_behind(tmp_path):
    s = suite(tmp_path, iterations=60, horizon=100, seeds=1)
    proc = subprocess.Popen([sys.executable, "-m", "qarl_bench.cli", "run", str(s), "--plain"],
                            cwd=tmp_path, env=env(tmp_path), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    run = tmp_path / "runs" / "s-default"
    wait_until(lambda: curve_rows(run) > 0, "the first curve rows")
    children = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True)
    workers = [int(p) for p in children.stdout.split()]
    assert workers
    proc.kill()  # SIGKILL: no chance to clean up
    proc.communicate(timeout=30)

    def alive() -> list[int]:
        return [p for p in workers if Path(f"/proc/{p}").exists()
                and "zombie" not in Path(f"/proc/{p}/status").read_text().lower()]

    wait_until(lambda: not alive(), "the workers of the killed driver to exit", timeout=60)


def test_planned_updates_equal_the_updates_made(tmp_path):
    """The plan's estimate counts learning starts, so it is what a trial really does (sac: one
    player; rarl: two, each learning from its own phases)."""
    from qarl_bench.suite.resolve import resolve_file

    params = "{learning_starts: 50, actor_starts: 50, update_every: 3}"
    s = suite(tmp_path, algorithms=f"[{{name: sac, params: {params}}}, {{name: rarl, params: {params}}}]",
              iterations=2, horizon=40, seeds=1)
    planned = {t.algorithm: t.estimate["updates"] for t in resolve_file(s).trials}
    done = qarl(tmp_path, "run", str(s))
    assert done.returncode == 0, done.stderr
    made = dict(rows(tmp_path / "runs" / "s-default",
                     "SELECT t.algorithm, t.updates FROM trials t"))
    assert made == planned and all(v > 0 for v in made.values())


def test_ctrl_c_pressed_again_while_stopping_still_ends_with_130(tmp_path):
    s = suite(tmp_path, iterations=100_000, horizon=100, seeds=2)
    proc = subprocess.Popen([sys.executable, "-m", "qarl_bench.cli", "run", str(s), "--jobs", "2",
                             "--plain"], cwd=tmp_path, env=env(tmp_path), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    run = tmp_path / "runs" / "s-default"
    wait_until(lambda: curve_rows(run) > 0, "the first curve rows")
    while proc.poll() is None:  # Ctrl-C, and again and again while it stops its workers
        proc.send_signal(signal.SIGINT)
        time.sleep(0.02)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert rows(run, "PRAGMA integrity_check") == [("ok",)]
    assert set(rows(run, "SELECT status FROM trials")) == {("pending",)}
