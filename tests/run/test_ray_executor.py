"""The ray executor runs trial groups as Ray tasks (skipped where Ray is not installed)."""

import sqlite3
import textwrap

import pytest

pytest.importorskip("ray")


def test_ray_executor_runs_and_stores(tmp_path):
    from qarl_bench.run.driver import run_plan
    from qarl_bench.suite.resolve import resolve_file

    suite = tmp_path / "r.yaml"
    suite.write_text(textwrap.dedent("""
        name: r
        seeds: 2
        budget: {iterations: 2, episodes_per_phase: 1, horizon: 20, checkpoint_every: 1}
        environments: [cartpole-swingup]
        algorithms: [random]
        evaluation: {episodes: 1, sweeps: false, grid: false, curve_episodes: 1}
    """))
    summary = run_plan(resolve_file(suite), tmp_path / "run", jobs=1, executor="ray", live=False)
    assert summary.exit_code == 0 and summary.done == 2
    db = sqlite3.connect(tmp_path / "run" / "results.sqlite")
    assert db.execute("SELECT COUNT(*) FROM curves WHERE metric='return/nominal'").fetchone() == (4,)


def test_a_group_past_its_timeout_is_stopped_and_stored_failed(tmp_path):
    from qarl_bench.run.driver import run_plan
    from qarl_bench.suite.resolve import resolve_file

    suite = tmp_path / "t.yaml"
    suite.write_text(textwrap.dedent("""
        name: t
        seeds: 1
        budget: {iterations: 100000, episodes_per_phase: 1, horizon: 50, checkpoint_every: 1000}
        environments: [cartpole-swingup]
        algorithms: [random]
        evaluation: {episodes: 1, sweeps: false, grid: false, curve_episodes: 1}
    """))
    summary = run_plan(resolve_file(suite), tmp_path / "run", jobs=1, executor="ray", live=False,
                       timeout=2)
    assert summary.exit_code == 1 and summary.failed == 1
    db = sqlite3.connect(tmp_path / "run" / "results.sqlite")
    status, error = db.execute("SELECT status, error FROM trials").fetchone()
    assert status == "failed" and "ran past its timeout of 2 s and was stopped (ray worker on" in error
    trained = db.execute("SELECT MAX(iteration) FROM curves").fetchone()[0]
    assert trained is None or trained < 100000 - 1


def _descends_from(pid: int, ancestor: int) -> bool:
    from pathlib import Path

    while pid > 1:
        if pid == ancestor:
            return True
        try:  # the parent is the 4th field of /proc/PID/stat, after the ")" that ends the name
            pid = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            return False
    return False


def _queue_actor_pids() -> list[int]:
    """This test's own queue actors: descendants of this process (the local Ray instance it starts),
    never another test run's beside it."""
    import os
    from pathlib import Path

    pids = []
    for entry in Path("/proc").iterdir():
        try:
            if (entry.name.isdigit() and (entry / "cmdline").read_bytes().startswith(b"ray::_QueueActor")
                    and _descends_from(int(entry.name), os.getpid())):
                pids.append(int(entry.name))
        except OSError:
            continue
    return pids


def test_the_run_survives_its_events_queue_actor_being_killed(tmp_path, capfd):
    """The queue's actor killed with SIGKILL while the groups train (as a node's OOM killer might):
    the run finishes, and stores what an inline run of the same plan stores."""
    import os
    import signal
    import threading
    import time

    from qarl_bench.run.driver import run_plan
    from qarl_bench.suite.resolve import resolve_file

    suite = tmp_path / "q.yaml"
    suite.write_text(textwrap.dedent("""
        name: q
        seeds: 2
        seed_batch: 1
        budget: {iterations: 6, episodes_per_phase: 1, horizon: 100, checkpoint_every: 2}
        environments: [cartpole-swingup]
        algorithms: [random]
        evaluation: {episodes: 1, sweeps: false, grid: false, curve_episodes: 1}
    """))
    run = tmp_path / "run"
    killed: list[int] = []

    def kill_the_queue_once_training() -> None:
        # As soon as the queue's actor exists (the run has started its groups): waiting for stored
        # curve rows as well lost the race at load, when the six tiny iterations finished first.
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            pids = _queue_actor_pids()
            if pids:
                for pid in pids:
                    os.kill(pid, signal.SIGKILL)
                killed.extend(pids)
                return
            time.sleep(0.02)

    killer = threading.Thread(target=kill_the_queue_once_training, daemon=True)
    killer.start()
    summary = run_plan(resolve_file(suite), run, jobs=2, executor="ray", live=False)
    killer.join(timeout=10)
    err = capfd.readouterr().err
    assert killed, "the queue's actor was never seen"
    assert summary.exit_code == 0 and summary.done == 2, err
    assert "the Ray events queue died" in err
    inline = tmp_path / "inline"
    assert run_plan(resolve_file(suite), inline, executor="inline", live=False).exit_code == 0
    query = ("SELECT trial_id, iteration, metric, value FROM curves ORDER BY 1, 2, 3",
             "SELECT trial_id, kind, point, returns FROM evaluations ORDER BY 1, 2, 3",
             "SELECT trial_id, iteration, digest FROM digests ORDER BY 1, 2")
    for q in query:
        got = sqlite3.connect(run / "results.sqlite").execute(q).fetchall()
        assert got and got == sqlite3.connect(inline / "results.sqlite").execute(q).fetchall(), q
