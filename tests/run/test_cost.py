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
import threading
import time
from pathlib import Path

import pytest

from qarl_bench.api import ProgressEvent
from qarl_bench.registry import build_registry
from qarl_bench.run import cost, progress
from qarl_bench.suite.resolve import resolve_file

STEP = 0.001
UPDATE = {1: 0.01, 8: 0.04}  # seconds of one update call of a group of K seeds (any network size)
ACT = {1: 1e-4, 8: 4e-4}


def _points(seconds: dict[int, float]) -> list:
    return [[k, list(h), 1000 * (i + 1), seconds[k]] for k in cost.WIDTHS
            for i, h in enumerate(cost.SHAPES)]


FAKE_NETWORKS = {"update": _points(UPDATE), "act": _points(ACT), "load": {"average": 0.5, "cores": 2}}


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("QARL_BENCH_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def suite_file(tmp_path: Path, iterations: int = 2) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(f"""
        name: s
        seeds: 3
        budget: {{iterations: {iterations}, episodes_per_phase: 1, horizon: 40}}
        environments: [cartpole-swingup]
        algorithms:
          - {{name: sac, params: {{hidden: [8], batch_size: 16, learning_starts: 10, actor_starts: 10}}}}
          - {{name: rarl, params: {{hidden: [8], batch_size: 16, learning_starts: 10, actor_starts: 10}}}}
        evaluation: {{episodes: 1, sweeps: false, grid: false, curve_episodes: 1}}
    """))
    return path


def fake_calibration(plan, dims=(5, 1), host=None) -> dict:
    """A cache file's content for this host, covering the plan's tasks."""
    return {"host": host or cost.host(), "networks": FAKE_NETWORKS,
            "env_step": {cost.env_key(t): {"seconds": STEP, "obs_dim": dims[0], "act_dim": dims[1]}
                         for t in plan.trials}}


def write_cache(cache: Path, data: dict) -> Path:
    cache.mkdir(parents=True, exist_ok=True)
    path = cache / cost.cache_file().name
    path.write_text(json.dumps(data))
    return path


def per_seed(seconds: dict[int, float], k: int) -> float:
    """The fake figures, linear in K through K = 1 and 8, per seed."""
    return (seconds[1] + (seconds[8] - seconds[1]) * (k - 1) / 7) / k


def by_hand(trial, k: int = 1) -> float:
    """The documented formula with the fake numbers, per seed of a group of K."""
    players = 2 if trial.algorithm == "rarl" else 1
    curve = 2 * 1 * 40 * players  # iterations x curve episodes x horizon x (nominal, vs adversary)
    steps = trial.estimate["env_steps"] + trial.estimate["eval_env_steps"] + curve
    return (trial.estimate["updates"] * per_seed(UPDATE, k)
            + steps * (STEP + players * per_seed(ACT, k)))


def test_estimate_follows_the_formula_and_charges_each_group_at_its_width(tmp_path, cache):
    registry = build_registry()
    plan = resolve_file(suite_file(tmp_path), registry=registry)
    write_cache(cache, fake_calibration(plan))
    cal = cost.calibration(plan.trials, measure=False)
    assert cal is not None
    alone = sum(by_hand(t) for t in plan.trials)
    one = cost.estimate(plan, jobs=1, cal=cal, seed_batch=1, registry=registry)
    assert one.cpu_s == pytest.approx(alone) and one.wall_s == pytest.approx(alone)
    assert len(one.group_s) == 6  # two configurations x three seeds, one process each
    many = cost.estimate(plan, jobs=6, cal=cal, seed_batch=1, registry=registry)
    assert many.wall_s == pytest.approx(max(by_hand(t) for t in plan.trials))
    batched = cost.estimate(plan, jobs=2, cal=cal, seed_batch=3, registry=registry)
    assert len(batched.group_s) == 2
    assert batched.cpu_s == pytest.approx(sum(by_hand(t, 3) for t in plan.trials))
    assert batched.cpu_s < alone


def test_longest_first_schedule():
    assert cost.schedule([2, 3, 2, 3, 2], 2) == 7  # 3+2+2 | 3+2
    assert cost.schedule([5, 1, 1], 4) == 5
    assert cost.schedule([], 3) == 0


def test_the_update_is_interpolated_between_the_widths_it_was_timed_at():
    m = [cost.update_macs(h, 256, 17, 6) for h in cost.SHAPES]
    rate = cost.Rate(tuple((k, mm, sec) for k in (1, 8) for mm, sec in zip(
        m, (0.002, 0.012, 0.020) if k == 1 else (0.006, 0.090, 0.160), strict=True)))
    cal = cost.Calibration(rate, rate, {}, {})
    assert cal.update((256, 256, 256), 256, 17, 6, k=1) == pytest.approx(0.020)  # measured points
    assert cal.update((256, 256, 256), 256, 17, 6, k=8) == pytest.approx(0.020)  # 0.160 / 8
    assert cal.update((256, 256), 256, 17, 6, k=8) == pytest.approx(0.090 / 8)
    k4 = (0.020 + (0.160 - 0.020) * 3 / 7) / 4  # linear in K between the widths
    assert cal.update((256, 256, 256), 256, 17, 6, k=4) == pytest.approx(k4)
    mid = cost.update_macs((256, 384), 256, 17, 6)  # between 2 x 256 and 3 x 256
    assert 0.012 < cal.update((256, 384), 256, 17, 6) < 0.020
    assert cal.update((256, 384), 256, 17, 6) == pytest.approx(
        0.012 + 0.008 * (mid - m[1]) / (m[2] - m[1]))
    assert cal.update((8,), 16, 5, 1) == pytest.approx(0.002)  # below the smallest: its figure


def test_profiles_that_change_only_ranges_or_horizon_share_a_task_key(tmp_path):
    plan = resolve_file(suite_file(tmp_path))
    t = plan.trials[0]
    other = t.environment.model_copy(update={"horizon": 7, "robustness": {}})
    assert cost.env_key(t) == cost.env_key(type(t)(**{**t.__dict__, "environment": other}))


def test_another_host_or_an_unseen_task_is_not_trusted(tmp_path, cache):
    plan = resolve_file(suite_file(tmp_path))
    data = fake_calibration(plan)
    write_cache(cache, {**data, "host": {**data["host"], "torch": "0.0"}})
    assert cost.calibration(plan.trials, measure=False) is None
    write_cache(cache, {**data, "env_step": {}})
    assert cost.calibration(plan.trials, measure=False) is None
    write_cache(cache, {**data, "networks": {"update": FAKE_NETWORKS["update"][:2]}})
    assert cost.calibration(plan.trials, measure=False) is None  # incomplete: never a KeyError


def test_each_installation_has_its_own_file():
    here = cost.host()
    assert cost.cache_file(here) != cost.cache_file({**here, "mujoco": "0.0.1"})
    assert cost.cache_file(here).name.startswith(f"calibration-{here['hostname']}-")


def test_concurrent_calibrations_merge_under_the_lock(tmp_path, cache, monkeypatch):
    """Four runs calibrate one task each at once, while another installation rewrites its own file
    (empty) each time: every call gets a whole calibration and the file keeps all four tasks."""
    plans = []
    for i, task in enumerate(["cartpole-swingup", "cartpole-balance", "walker-walk", "hopper-hop"]):
        folder = tmp_path / str(i)
        folder.mkdir()
        path = suite_file(folder)
        path.write_text(path.read_text().replace("cartpole-swingup", task))
        plans.append(resolve_file(path))
    write_cache(cache, {"host": cost.host(), "networks": FAKE_NETWORKS, "env_step": {}})
    foreign = cache / cost.cache_file({**cost.host(), "mujoco": "0.0.1"}).name
    barrier = threading.Barrier(len(plans))

    def measure(trials, networks):
        assert not networks
        barrier.wait(timeout=60)  # all four have read the file before any writes it
        foreign.write_text("{}")
        return {"env_step": {cost.env_key(t): {"seconds": STEP, "obs_dim": 5, "act_dim": 1}
                             for t in trials}}

    monkeypatch.setattr(cost, "_measure_in_subprocess", measure)
    results, errors = [], []

    def calibrate(plan):
        try:
            results.append(cost.calibration(plan.trials))
        except Exception as exc:  # noqa: BLE001 - the test reports it
            errors.append(exc)

    threads = [threading.Thread(target=calibrate, args=(p,)) for p in plans]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not errors and len(results) == 4 and all(r is not None for r in results)
    stored = json.loads((cache / cost.cache_file().name).read_text())
    assert set(stored["env_step"]) == {cost.env_key(p.trials[0]) for p in plans}
    assert stored["networks"]["update"] == FAKE_NETWORKS["update"]
    assert all(cost.calibration(p.trials, measure=False) is not None for p in plans)


def test_a_file_without_the_network_figures_is_never_written(tmp_path, cache):
    path = cache / "c.json"
    merged = cost._merge_into_cache(path, cost.host(), {"networks": None, "env_step": {"x": {}}})
    assert merged["networks"] is None and not path.exists()


def test_a_cache_that_cannot_be_written_costs_a_line_not_the_run(tmp_path, cache, monkeypatch):
    plan = resolve_file(suite_file(tmp_path))
    write_cache(cache, {**fake_calibration(plan), "env_step": {}})

    def refuse(*args):
        raise OSError(13, "Permission denied")

    monkeypatch.setattr(cost, "_merge_into_cache", refuse)
    monkeypatch.setattr(cost, "_measure_in_subprocess", lambda trials, networks: {"env_step": {
        cost.env_key(t): {"seconds": STEP, "obs_dim": 5, "act_dim": 1} for t in trials}})
    lines = []
    cal = cost.calibration(plan.trials, log=lines.append)
    assert cal is not None and cal.step(cost.env_key(plan.trials[0])) == STEP
    assert any("cannot be written" in line and "Permission denied" in line for line in lines)


def test_a_missing_task_is_measured_once_and_cached(tmp_path, cache):
    plan = resolve_file(suite_file(tmp_path))
    data = fake_calibration(plan)
    write_cache(cache, {**data, "env_step": {}})  # the networks known, the task not
    lines = []
    cal = cost.calibration(plan.trials, log=lines.append)
    key = cost.env_key(plan.trials[0])
    assert len(lines) == 1 and "1 task(s);" in lines[0]
    assert cal.update_rate == cost._rate(FAKE_NETWORKS["update"])  # cached: not measured again
    assert cal.env_step[key] > 0 and cal.env_dims[key] == (5, 1)  # cartpole: 5 observations, 1 action
    stored = json.loads((cache / cost.cache_file().name).read_text())
    assert stored["env_step"][key]["seconds"] == cal.env_step[key]
    assert stored["env_step"][key]["load"]["cores"] >= 1  # the load it saw is kept
    again = []
    assert cost.calibration(plan.trials, log=again.append) == cal and not again


def _cli(tmp_path, *args, cache: Path):
    env = {**os.environ, "QARL_BENCH_CACHE_DIR": str(cache), "MUJOCO_GL": "disable"}
    return subprocess.run([sys.executable, "-m", "qarl_bench.cli", *args], cwd=tmp_path, env=env,
                          capture_output=True, text=True)


def test_plan_prints_cpu_hours_and_the_wall_time_for_jobs(tmp_path, cache):
    path = suite_file(tmp_path)
    registry = build_registry()
    plan = resolve_file(path, registry=registry)
    write_cache(cache, fake_calibration(plan))
    proc = _cli(tmp_path, "plan", str(path), "--jobs", "6", "--seed-batch", "1", cache=cache)
    assert proc.returncode == 0, proc.stderr
    expected = cost.estimate(plan, 6, cost.calibration(plan.trials, measure=False), 1, registry)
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
    p.update(ProgressEvent("a", "starting"))
    now[0] += 30.0
    p.update(ProgressEvent("a", "train", iteration=1, iterations=2))
    # 50 estimated seconds done in 30 busy ones: speed (50 + 60) / (30 + 60); left 50 + 20 and 50
    assert p.estimated_eta() == pytest.approx(120.0 / (110.0 / 90.0))
    assert p.eta() == cost.duration(120.0 / (110.0 / 90.0))


def test_a_resumed_group_counts_only_the_work_done_in_this_run(monkeypatch):
    now = [0.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: now[0])
    p = progress.Progress(total=1, live=False, stream=io.StringIO(), jobs=1)
    p.add_group("a", "a", iterations=4, cost=(400.0, 0.0))
    p.update(ProgressEvent("a", "starting"))
    now[0] = 60.0
    p.update(ProgressEvent("a", "train", iteration=4, iterations=4))  # resumed after iteration 3
    assert p.groups["a"].estimated_done() == pytest.approx(100.0)


def test_the_run_guard_says_the_figure_plan_prints(tmp_path, cache):
    path = suite_file(tmp_path, iterations=10**5)
    registry = build_registry()
    plan = resolve_file(path, registry=registry)
    write_cache(cache, fake_calibration(plan))
    cal = cost.calibration(plan.trials, measure=False)
    expected = cost.estimate(plan, 2, cal, None, registry)
    assert expected.cpu_s > 24 * 3600  # above the guard's threshold
    planned = _cli(tmp_path, "plan", str(path), "--jobs", "2", cache=cache)
    assert f"estimated cost on this host: {cost.hours(expected.cpu_s)} CPU-hours" in planned.stdout
    proc = _cli(tmp_path, "run", str(path), "--jobs", "2", cache=cache)
    assert proc.returncode == 2 and "pass --yes" in proc.stderr
    from qarl_bench.run.guard import cost_words

    assert f"estimated {cost_words(expected.cpu_s, cal)}" in proc.stderr
    assert "calibrated at load average 0.5 on 2 cores" in proc.stderr


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        try:
            status = (entry / "status").read_text()
        except (OSError, NotADirectoryError):
            continue
        if f"\nPPid:\t{pid}\n" in status and "zombie" not in status:
            out.append(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        return "zombie" not in Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False


def _wait(condition, what: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


@pytest.mark.skipif(sys.platform != "linux", reason="the parent-death signal is Linux's")
def test_the_calibration_child_dies_with_its_parent(tmp_path, cache):
    """Its parent killed with SIGKILL while the networks are timed (seconds of CPU), the child is
    gone at once, long before it could have finished on its own."""
    script = "from qarl_bench.run import cost; cost._measure_in_subprocess([], True)"
    parent = subprocess.Popen([sys.executable, "-c", script], env={**os.environ})
    try:
        _wait(lambda: _children(parent.pid), "the calibration child", timeout=60)
        (child,) = _children(parent.pid)
    finally:
        parent.kill()
        parent.wait()
    killed = time.monotonic()
    _wait(lambda: not _alive(child), "the calibration child to die with its parent", timeout=30)
    assert time.monotonic() - killed < 2.0  # timing the networks alone takes over 2 CPU-seconds
