"""What a plan costs on this host: CPU-hours, and the wall time with N worker processes.

``calibrate`` times, in a fresh process with one torch thread and fp32, for a few seconds: one SAC
gradient step at two network sizes (a fixed cost plus a cost per multiply-accumulate of the
networks), one acting step (the actor at batch 1 and a replay insert) at the same sizes, and one step
of each environment the plan uses (random actions of both players, resets included). Times are CPU
seconds of that process. They are cached per host under the user cache directory (or
``$QARL_BENCH_CACHE_DIR``); an environment not seen before is measured once.

A trial's cost, alone in its process (K=1)::

    updates x update(networks) + steps x (step(environment) + players x act(networks))

where steps are its training, learning-curve and evaluation steps (the plan's estimate: learning
starts counted). Seeds trained together in one process (``seed_batch``) cost less per seed, and an
adversary with smaller networks (RARL's ``adversary_hidden``) less than the protagonist's, so the
figure is an upper bound for them. Not timed: the extra work of MixedNE-LD's Langevin actors, CAT's
attack and the best response's updates, which are counted as SAC's. The wall time schedules the
run's groups (as the driver forms them) on N processes, longest first.
"""

from __future__ import annotations

import json
import os
import platform
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from qarl_bench.errors import UserError
from qarl_bench.suite.plan import Plan, Trial, digest

CALIBRATION_FORMAT = 1
REFERENCE = {"obs_dim": 17, "act_dim": 6, "batch_size": 256}  # dm_control cheetah-run
SHAPES = ((16, 16), (256, 256, 256))  # small and the paper's: fixed cost and cost per MAC
DEFAULT_HIDDEN, DEFAULT_BATCH = (256, 256, 256), 256


@dataclass(frozen=True)
class Calibration:
    """Seconds of one thread's CPU time. update = update_fixed + update_per_mac x MACs, likewise act."""

    update_fixed: float
    update_per_mac: float
    act_fixed: float
    act_per_mac: float
    env_step: dict[str, float]  # by environment key
    env_dims: dict[str, tuple[int, int]]  # (observation, protagonist action) sizes, by environment key

    def update(self, hidden: Sequence[int], batch_size: int, obs_dim: int, act_dim: int) -> float:
        macs = batch_size * (actor_macs(obs_dim, act_dim, hidden) + 2 * critic_macs(obs_dim, act_dim, hidden))
        return self.update_fixed + self.update_per_mac * macs

    def act(self, hidden: Sequence[int], obs_dim: int, act_dim: int) -> float:
        return self.act_fixed + self.act_per_mac * actor_macs(obs_dim, act_dim, hidden)


def _macs(widths: Sequence[int]) -> int:
    return sum(a * b for a, b in zip(widths[:-1], widths[1:], strict=True))


def actor_macs(obs_dim: int, act_dim: int, hidden: Sequence[int]) -> int:
    """Multiply-accumulates of one actor forward pass for one observation (mean and log-std out)."""
    return _macs([obs_dim, *hidden, 2 * act_dim])


def critic_macs(obs_dim: int, act_dim: int, hidden: Sequence[int]) -> int:
    """Of one of the twin critics, Q(s, a)."""
    return _macs([obs_dim + act_dim, *hidden, 1])


def env_key(trial: Trial) -> str:
    """What an environment's step time depends on: its declaration and horizon."""
    horizon = trial.environment.horizon or trial.budget["horizon"]
    return f"{trial.env_id}-{digest([trial.environment.model_dump(mode='json'), horizon], 8)}"


# --- the cache --------------------------------------------------------------------------------------


def host() -> dict[str, Any]:
    """What a calibration is valid for: a change of any of these measures again. (Read from the
    installed packages' metadata: planning imports neither torch nor MuJoCo.)"""
    from importlib.metadata import version

    return {"format": CALIBRATION_FORMAT, "hostname": socket.gethostname(), "cpu": platform.processor()
            or platform.machine(), "cores": os.cpu_count(), "torch": version("torch"),
            "mujoco": version("mujoco"), "python": platform.python_version()}


def cache_file(hostname: str | None = None) -> Path:
    base = os.environ.get("QARL_BENCH_CACHE_DIR")
    if base is None:
        from platformdirs import user_cache_dir

        base = user_cache_dir("qarl-bench")
    return Path(base) / f"calibration-{hostname or socket.gethostname()}.json"


def _read_cache(path: Path, this_host: dict[str, Any]) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if data.get("host") == this_host else {}


def _write_cache(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True))
    os.replace(tmp, path)  # two runs calibrating at once: the last complete file wins


def calibration(trials: Sequence[Trial], measure: bool = True, log=None) -> Calibration | None:
    """This host's calibration covering every environment of ``trials``, measuring what the cache
    lacks (in a subprocess) unless ``measure`` is false; None when it is incomplete and not measured."""
    this_host = host()
    path = cache_file(this_host["hostname"])
    data = _read_cache(path, this_host)
    envs = {env_key(t): t for t in trials}
    missing = {k: t for k, t in envs.items() if k not in data.get("env_step", {})}
    if missing or "update_fixed" not in data:
        if not measure:
            return None
        if log is not None:
            log(f"calibrating this host ({len(missing)} environment(s); cached in {path})")
        fresh = _measure_in_subprocess(list(missing.values()), "update_fixed" not in data)
        data = {**_read_cache(path, this_host), **{k: v for k, v in fresh.items() if k != "env_step"}}
        data["env_step"] = {**data.get("env_step", {}), **fresh.get("env_step", {})}
        data["host"] = this_host
        _write_cache(path, data)
    steps = {k: data["env_step"][k] for k in envs}
    return Calibration(data["update_fixed"], data["update_per_mac"], data["act_fixed"],
                       data["act_per_mac"], {k: v["seconds"] for k, v in steps.items()},
                       {k: (v["obs_dim"], v["act_dim"]) for k, v in steps.items()})


def _measure_in_subprocess(trials: list[Trial], networks: bool) -> dict[str, Any]:
    request = {"networks": networks,
               "environments": {env_key(t): {"decl": t.environment.model_dump(mode="json"),
                                             "horizon": t.environment.horizon or t.budget["horizon"]}
                                for t in trials}}
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MUJOCO_GL": "disable"}
    proc = subprocess.run([sys.executable, "-m", "qarl_bench.run.cost"], input=json.dumps(request),
                          env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
        raise UserError(f"calibration failed: {lines[-1] if lines else f'exit {proc.returncode}'}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


# --- the measurement (in its own process) -----------------------------------------------------------


def _per_call(fn, window: float) -> float:
    """CPU seconds per call of ``fn``, over at least ``window`` CPU seconds after two warm-up calls."""
    fn()
    fn()
    n, start = 0, time.process_time()
    while True:
        fn()
        n += 1
        used = time.process_time() - start
        if used >= window:
            return used / n


def _player(hidden: Sequence[int], obs_dim: int, act_dim: int, batch_size: int):
    import torch

    from qarl_bench.sac.learner import SAC, SACParams

    params = SACParams(hidden=tuple(hidden), batch_size=batch_size, learning_starts=1, actor_starts=1)
    player = SAC(params, obs_dim=obs_dim, act_dim=act_dim, seeds=[0], role="protagonist", gamma=0.99,
                 capacity=4096, precision="fp32")
    player.buffer.data.normal_(generator=torch.Generator().manual_seed(0))
    player.buffer.data[..., obs_dim:obs_dim + act_dim].clamp_(-1, 1)
    player.buffer.size = player.buffer.capacity
    return player


def _fit(x: Sequence[float], y: Sequence[float]) -> tuple[float, float]:
    """(fixed, per unit) through two points, neither negative."""
    slope = max(0.0, (y[1] - y[0]) / (x[1] - x[0]))
    return max(0.0, y[0] - slope * x[0]), slope


def measure_networks(window: float = 0.4) -> dict[str, float]:
    import torch

    o, a, b = REFERENCE["obs_dim"], REFERENCE["act_dim"], REFERENCE["batch_size"]
    update_x, update_y, act_x, act_y = [], [], [], []
    for hidden in SHAPES:
        player = _player(hidden, o, a, b)
        update_x.append(b * (actor_macs(o, a, hidden) + 2 * critic_macs(o, a, hidden)))
        update_y.append(_per_call(player.update, window))
        obs, row = torch.zeros(1, o), torch.zeros(1, player.buffer.row_dim)

        def act(player=player, obs=obs, row=row):
            player.act(obs, player.action_noise(1)[:, 0])
            player.buffer.add(row)

        act_x.append(actor_macs(o, a, hidden))
        act_y.append(_per_call(act, window / 2))
    update_fixed, update_per_mac = _fit(update_x, update_y)
    act_fixed, act_per_mac = _fit(act_x, act_y)
    points = [list(p) for p in zip(update_x, update_y, strict=True)]
    return {"update_fixed": update_fixed, "update_per_mac": update_per_mac, "act_fixed": act_fixed,
            "act_per_mac": act_per_mac, "update_points": points}


def measure_env_step(decl: dict[str, Any], horizon: int, window: float = 0.3) -> dict[str, Any]:
    import numpy as np

    from qarl_bench.api import EnvironmentDecl
    from qarl_bench.registry import default_registry

    parsed = EnvironmentDecl.model_validate(decl)
    env = default_registry().get("environment", parsed.component).build(parsed, horizon)
    rng = np.random.default_rng(0)
    spec = env.spec
    episode = [0]
    env.reset(0)

    def step():
        adv = rng.uniform(-1, 1, spec.adversary_action_dim) if spec.adversary_action_dim else None
        _, _, terminated, truncated = env.step(rng.uniform(-1, 1, spec.protagonist_action_dim), adv)
        if terminated or truncated:
            episode[0] += 1
            env.reset(episode[0])

    try:
        return {"seconds": _per_call(step, window), "obs_dim": spec.obs_dim,
                "act_dim": spec.protagonist_action_dim}
    finally:
        env.close()


def main() -> int:
    """Read a request (JSON on stdin), print the measurements as one JSON line."""
    import logging

    import torch

    torch.set_num_threads(1)
    logging.getLogger("absl").setLevel(logging.ERROR)
    request = json.loads(sys.stdin.read())
    out: dict[str, Any] = measure_networks() if request.get("networks") else {}
    out["env_step"] = {key: measure_env_step(e["decl"], e["horizon"])
                       for key, e in request.get("environments", {}).items()}
    print(json.dumps(out))
    return 0


# --- the estimate -----------------------------------------------------------------------------------


def _players(trial: Trial, registry=None) -> int:
    from qarl_bench.registry import default_registry

    caps = (registry or default_registry()).get("algorithm", trial.algorithm).capabilities
    return 2 if caps.needs_adversary else 1


def curve_env_steps(trial: Trial, registry=None) -> int:
    """Learning-curve episodes after every iteration: nominal, and against the adversary if any."""
    from qarl_bench.suite.schema import EvaluationConfig

    cfg = EvaluationConfig.model_validate(trial.evaluation)
    horizon = trial.environment.horizon or trial.budget["horizon"]
    return trial.budget["iterations"] * cfg.curve_episodes * horizon * _players(trial, registry)


def trial_parts(trial: Trial, cal: Calibration, registry=None) -> tuple[float, float]:
    """CPU seconds of one trial alone in its process (K=1): (training with its learning curves,
    final evaluation). ``registry``: where the algorithm comes from (default: the process's)."""
    from qarl_bench.registry import default_registry

    registry = registry or default_registry()
    component = registry.get("algorithm", trial.algorithm)
    try:
        params = component.params.model_validate(trial.params)
    except Exception:  # noqa: BLE001 - validation reported it; keep the estimate rough
        params = None
    hidden = tuple(getattr(params, "hidden", DEFAULT_HIDDEN))
    batch = int(getattr(params, "batch_size", DEFAULT_BATCH))
    key = env_key(trial)
    obs_dim, act_dim = cal.env_dims[key]
    step = cal.env_step[key] + _players(trial, registry) * cal.act(hidden, obs_dim, act_dim)
    updates = trial.estimate.get("updates", 0) * cal.update(hidden, batch, obs_dim, act_dim)
    train = updates + (trial.estimate.get("env_steps", 0) + curve_env_steps(trial, registry)) * step
    return train, trial.estimate.get("eval_env_steps", 0) * step


def trial_seconds(trial: Trial, cal: Calibration, registry=None) -> float:
    return sum(trial_parts(trial, cal, registry))


def group_parts(trials: Sequence[Trial], cal: Calibration, registry=None) -> tuple[float, float]:
    """A group's estimate (training, evaluation), charged as its trials alone: an upper bound."""
    parts = [trial_parts(t, cal, registry) for t in trials]
    return sum(p[0] for p in parts), sum(p[1] for p in parts)


@dataclass(frozen=True)
class Cost:
    cpu_s: float  # every trial's CPU seconds, summed
    wall_s: float  # with ``jobs`` processes
    jobs: int
    group_s: dict[str, float]  # per group of the run (its trials' sum), by group id


def schedule(durations: Sequence[float], jobs: int) -> float:
    """Wall time of ``durations`` on ``jobs`` processes, each next longest to the least loaded."""
    loads = [0.0] * max(1, jobs)
    for d in sorted(durations, reverse=True):
        i = loads.index(min(loads))
        loads[i] += d
    return max(loads)


def estimate(plan: Plan, jobs: int, cal: Calibration, seed_batch: int | None = None,
             registry=None) -> Cost:
    """The plan's cost on this host with ``jobs`` worker processes, its groups formed as the driver
    forms them (each group charged as its trials alone: an upper bound)."""
    from qarl_bench.run.batching import _by_batch
    from qarl_bench.run.worker import group_id

    per_trial = {t.id: trial_seconds(t, cal, registry) for t in plan.trials}
    groups = [g for batch in _by_batch(list(plan.trials), seed_batch, jobs, registry) for g in batch]
    group_s = {group_id(g): sum(per_trial[t.id] for t in g) for g in groups}
    return Cost(sum(per_trial.values()), schedule(list(group_s.values()), jobs), jobs, group_s)


def hours(seconds: float) -> str:
    """'0.42 CPU-hours'-style figure: about two significant digits."""
    h = seconds / 3600
    return f"{h:.2g}" if h < 10 else f"{h:,.0f}"


def duration(seconds: float) -> str:
    """'3 d 04:05:06' or '04:05:06'."""
    seconds = max(0, round(seconds))
    days, rest = divmod(seconds, 86400)
    text = time.strftime("%H:%M:%S", time.gmtime(rest))
    return f"{days} d {text}" if days else text


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
