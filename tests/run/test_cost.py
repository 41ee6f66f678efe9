"""The plan's cost: arithmetic on a fake calibration, the per-host cache, the plan's line, the ETA.

No timing is asserted: the calibration's numbers are made up here, except in the one test that
checks a missing environment is measured (in a subprocess) and cached.
"""

import io
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from qarl_bench.run import cost, progress
from qarl_bench.suite.resolve import resolve_file

FAKE = {"update_fixed": 0.01, "update_per_mac": 0.0, "act_fixed": 0.0001, "act_per_mac": 0.0}
STEP = 0.001


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("QARL_BENCH_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def suite_file(tmp_path: Path) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent("""
        name: s
        seeds: 3
        budget: {iterations: 2, episodes_per_phase: 1, horizon: 40}
        environments: [cartpole-swingup]
        algorithms:
          - {name: sac, params: {hidden: [8], batch_size: 16, learning_starts: 10, actor_starts: 10}}
          - {name: rarl, params: {hidden: [8], batch_size: 16, learning_starts: 10, actor_starts: 10}}
        evaluation: {episodes: 1, sweeps: false, grid: false, curve_episodes: 1}
    """))
    return path


def fake_calibration(plan, dims=(5, 1)) -> dict:
    """A cache file's content for this host, covering the plan's environments."""
    return {**FAKE, "host": cost.host(),
            "env_step": {cost.env_key(t): {"seconds": STEP, "obs_dim": dims[0], "act_dim": dims[1]}
                         for t in plan.trials}}


def write_cache(cache: Path, data: dict) -> None:
    cache.mkdir(parents=True, exist_ok=True)
    (cache / cost.cache_file().name).write_text(json.dumps(data))


def by_hand(trial) -> float:
    """The documented formula with the fake numbers: updates x 0.01 + steps x (0.001 + players x 1e-4)."""
    players = 2 if trial.algorithm == "rarl" else 1
    curve = 2 * 1 * 40 * players  # iterations x curve episodes x horizon x (nominal, vs adversary)
    steps = trial.estimate["env_steps"] + trial.estimate["eval_env_steps"] + curve
    return trial.estimate["updates"] * 0.01 + steps * (STEP + players * 0.0001)


def test_estimate_follows_the_formula_and_schedules_the_groups(tmp_path, cache):
    plan = resolve_file(suite_file(tmp_path))
    write_cache(cache, fake_calibration(plan))
    cal = cost.calibration(plan.trials, measure=False)
    assert cal is not None
    expected = sum(by_hand(t) for t in plan.trials)
    one = cost.estimate(plan, jobs=1, cal=cal, seed_batch=1)
    assert one.cpu_s == pytest.approx(expected) and one.wall_s == pytest.approx(expected)
    assert len(one.group_s) == 6  # two configurations x three seeds, one process each
    many = cost.estimate(plan, jobs=6, cal=cal, seed_batch=1)
    assert many.wall_s == pytest.approx(max(by_hand(t) for t in plan.trials))
    batched = cost.estimate(plan, jobs=2, cal=cal, seed_batch=3)
    assert len(batched.group_s) == 2 and batched.cpu_s == pytest.approx(expected)  # charged as K=1


def test_longest_first_schedule():
    assert cost.schedule([2, 3, 2, 3, 2], 2) == 7  # 3+2+2 | 3+2
    assert cost.schedule([5, 1, 1], 4) == 5
    assert cost.schedule([], 3) == 0


def test_the_update_and_act_grow_with_the_networks():
    cal = cost.Calibration(0.002, 1e-9, 1e-4, 1e-8, {}, {})
    small, paper = cal.update((16, 16), 256, 17, 6), cal.update((256, 256, 256), 256, 17, 6)
    # actor 17*16 + 16*16 + 16*12, each critic 23*16 + 16*16 + 16: 720 + 2 * 640 = 2000 MACs a row
    assert small == pytest.approx(0.002 + 1e-9 * 256 * 2000)
    assert paper > small and cal.act((256, 256, 256), 17, 6) > cal.act((16, 16), 17, 6)


def test_another_host_or_an_unseen_environment_is_not_trusted(tmp_path, cache):
    plan = resolve_file(suite_file(tmp_path))
    data = fake_calibration(plan)
    write_cache(cache, {**data, "host": {**data["host"], "torch": "0.0"}})
    assert cost.calibration(plan.trials, measure=False) is None
    write_cache(cache, {**data, "env_step": {}})
    assert cost.calibration(plan.trials, measure=False) is None


def test_a_missing_environment_is_measured_once_and_cached(tmp_path, cache):
    plan = resolve_file(suite_file(tmp_path))
    data = fake_calibration(plan)
    write_cache(cache, {**data, "env_step": {}})  # the networks known, the environment not
    lines = []
    cal = cost.calibration(plan.trials, log=lines.append)
    key = cost.env_key(plan.trials[0])
    assert len(lines) == 1 and "1 environment" in lines[0]
    assert cal.update_fixed == FAKE["update_fixed"]  # what was cached is not measured again
    assert cal.env_step[key] > 0 and cal.env_dims[key] == (5, 1)  # cartpole: 5 observations, 1 action
    stored = json.loads((cache / cost.cache_file().name).read_text())
    assert stored["env_step"][key]["seconds"] == cal.env_step[key]
    again = []
    assert cost.calibration(plan.trials, log=again.append) == cal and not again


def _cli(tmp_path, *args, cache: Path):
    env = {**os.environ, "QARL_BENCH_CACHE_DIR": str(cache), "MUJOCO_GL": "disable"}
    return subprocess.run([sys.executable, "-m", "qarl_bench.cli", *args], cwd=tmp_path, env=env,
                          capture_output=True, text=True)


def test_plan_prints_cpu_hours_and_the_wall_time_for_jobs(tmp_path, cache):
    path = suite_file(tmp_path)
    plan = resolve_file(path)
    write_cache(cache, fake_calibration(plan))
    proc = _cli(tmp_path, "plan", str(path), "--jobs", "6", "--seed-batch", "1", cache=cache)
    assert proc.returncode == 0, proc.stderr
    expected = cost.estimate(plan, 6, cost.calibration(plan.trials, measure=False), 1)
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("estimated cost"))
    assert f"{cost.hours(expected.cpu_s)} CPU-hours" in line
    assert f"wall time {cost.duration(expected.wall_s)} with --jobs 6" in line
    assert "calibrating" not in proc.stderr


def test_run_uses_the_cached_calibration(tmp_path, cache):
    path = suite_file(tmp_path)
    write_cache(cache, fake_calibration(resolve_file(path)))
    proc = _cli(tmp_path, "run", str(path), "--plain", "--jobs", "1", cache=cache)
    assert proc.returncode == 0, proc.stderr
    assert "calibrating" not in proc.stderr and "ETA" in proc.stderr


def test_eta_starts_from_the_estimate_and_learns_the_speed(monkeypatch):
    now = [1000.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: now[0])
    p = progress.Progress(total=2, live=False, stream=io.StringIO(), jobs=1)
    p.add_group("a", "a", iterations=2, cost=(100.0, 20.0))
    p.add_group("b", "b", iterations=2, cost=(50.0, 0.0))
    assert p.estimated_eta() == pytest.approx(170.0)  # nothing seen yet: the estimate, one worker
    p.update("a", {"phase": "starting"})
    now[0] += 30.0
    p.update("a", {"phase": "train", "iteration": 1, "iterations": 2})
    # 50 estimated seconds done in 30 busy ones: speed (50 + 60) / (30 + 60); left 50 + 20 and 50
    assert p.estimated_eta() == pytest.approx(120.0 / (110.0 / 90.0))
    assert p.eta() == cost.duration(120.0 / (110.0 / 90.0))


def test_a_resumed_group_counts_only_the_work_done_in_this_run(monkeypatch):
    now = [0.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: now[0])
    p = progress.Progress(total=1, live=False, stream=io.StringIO(), jobs=1)
    p.add_group("a", "a", iterations=4, cost=(400.0, 0.0))
    p.update("a", {"phase": "starting"})
    now[0] = 60.0
    p.update("a", {"phase": "train", "iteration": 4, "iterations": 4})  # resumed after iteration 3
    assert p.groups["a"].estimated_done() == pytest.approx(100.0)
