"""What a plan costs on this host: CPU-hours, and the wall time with N worker processes. One
estimator serves ``plan``, the guard ``run`` asks before a plan of days, and the run's ETA.

``calibrate`` times, in a fresh process with one torch thread and fp32, for a few seconds: one SAC
gradient step of a group of K seeds (the seeds a process trains together) at K = 1 and 8 and at
three network sizes (2 x 16, and the widths studies use: 2 x 256 and 3 x 256), one acting step of
the group (the actor at batch 1 per seed and a replay insert) at the same widths, and one step of
each task the plan uses (random actions of both players, resets included). Times are CPU seconds of
that process; the load average it saw is kept beside them (a loaded host measures slower).

They are cached under the user cache directory (or ``$QARL_BENCH_CACHE_DIR``), in one file per
host fingerprint (hostname, CPU, core count, Python, torch and MuJoCo versions: two installations
with other versions never share a file), merged under a file lock; a file is never written without
the network figures, and a cache that cannot be read or written is said in one line, never a
failed run. A task (its environment component, task, adversary and options; not its perturbation
ranges or horizon) not seen before is measured once.

A group of K seeds of one configuration costs, per seed::

    updates x update(K, networks) / K + steps x (step(task) + players x act(K, networks) / K)

where steps are its training, learning-curve and evaluation steps (the plan's estimate: learning
starts counted); update and act are interpolated between the measured widths (linearly in K
between 1 and 8, beyond 8 along the same line; piecewise linearly in the networks' multiply-
accumulates). Not timed: an adversary with smaller networks (RARL's ``adversary_hidden``, charged
as the protagonist's), the extra work of MixedNE-LD's Langevin actors, CAT's attack and the best
response's updates, which are counted as SAC's. The wall time schedules the run's groups (as the
driver forms them) on N processes, longest first.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import platform
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from qarl_bench.errors import UserError
from qarl_bench.suite.plan import Plan, Trial, digest

if TYPE_CHECKING:
    from qarl_bench.registry import Registry

CALIBRATION_FORMAT = 3  # 3: the fastest of five slices per point (2: one window's mean)
REFERENCE = {"obs_dim": 17, "act_dim": 6, "batch_size": 256}  # dm_control cheetah-run
SHAPES = ((16, 16), (256, 256), (256, 256, 256))  # a fixed-cost anchor, and the studies' widths
WIDTHS = (1, 8)  # seeds per group the update and the acting step are timed at
DEFAULT_HIDDEN, DEFAULT_BATCH = (256, 256, 256), 256
LOCK_WAIT_S = 30.0


def _macs(widths: Sequence[int]) -> int:
    return sum(a * b for a, b in zip(widths[:-1], widths[1:], strict=True))


def actor_macs(obs_dim: int, act_dim: int, hidden: Sequence[int]) -> int:
    """Multiply-accumulates of one actor forward pass for one observation (mean and log-std out)."""
    return _macs([obs_dim, *hidden, 2 * act_dim])


def critic_macs(obs_dim: int, act_dim: int, hidden: Sequence[int]) -> int:
    """Of one of the twin critics, Q(s, a)."""
    return _macs([obs_dim + act_dim, *hidden, 1])


def update_macs(hidden: Sequence[int], batch_size: int, obs_dim: int, act_dim: int) -> int:
    return batch_size * (actor_macs(obs_dim, act_dim, hidden) + 2 * critic_macs(obs_dim, act_dim, hidden))


def _interpolate(points: Sequence[tuple[float, float]], x: float) -> float:
    """Piecewise linear through ``points`` (x, y), sorted by x; flat below the first, the last
    segment's line beyond the last; never negative."""
    pts = sorted(points)
    if len(pts) == 1 or x <= pts[0][0]:
        return max(0.0, pts[0][1])
    for (x0, y0), (x1, y1) in zip(pts[:-1], pts[1:], strict=True):
        if x <= x1 or (x1, y1) == pts[-1]:
            return max(0.0, y0 + (y1 - y0) * (x - x0) / (x1 - x0))
    raise AssertionError("unreachable")


@dataclass(frozen=True)
class Rate:
    """CPU seconds of one call for a group of K seeds, measured at K = 1 and 8 and a few network
    sizes: points (K, multiply-accumulates per seed, seconds)."""

    points: tuple[tuple[int, int, float], ...]

    def group(self, k: int, macs: float) -> float:
        """Seconds of one call of a group of ``k`` seeds whose networks have ``macs`` per seed."""
        by_k: dict[int, list[tuple[float, float]]] = {}
        for pk, pm, sec in self.points:
            by_k.setdefault(pk, []).append((pm, sec))
        ks = sorted(by_k)
        at = {pk: _interpolate(by_k[pk], macs) for pk in ks}
        if len(ks) == 1:
            return at[ks[0]] * k / ks[0]
        lo, hi = ks[0], ks[-1]  # linear in K through the smallest and largest width timed
        return max(0.0, at[lo] + (at[hi] - at[lo]) * (k - lo) / (hi - lo))

    def per_seed(self, k: int, macs: float) -> float:
        return self.group(k, macs) / max(1, k)


@dataclass(frozen=True)
class Calibration:
    """This host's figures: the update and acting step by group width and network size, each
    task's step (seconds, by task key), the tasks' dimensions, and the load the measurement saw."""

    update_rate: Rate
    act_rate: Rate
    env_step: dict[str, float]  # by task key
    env_dims: dict[str, tuple[int, int]]  # (observation, protagonist action) sizes, by task key
    load: float | None = None  # 1-minute load average when the networks were timed
    cores: int | None = None
    rough: bool = field(default=False, compare=False)  # fixed rates, no measurement (see ``rough``)

    def update(self, hidden: Sequence[int], batch_size: int, obs_dim: int, act_dim: int,
               k: int = 1) -> float:
        """CPU seconds of one gradient update per seed, in a group of ``k`` seeds."""
        return self.update_rate.per_seed(k, update_macs(hidden, batch_size, obs_dim, act_dim))

    def act(self, hidden: Sequence[int], obs_dim: int, act_dim: int, k: int = 1) -> float:
        """Of one acting step (actor forward and replay insert) per seed, in a group of ``k``."""
        return self.act_rate.per_seed(k, actor_macs(obs_dim, act_dim, hidden))

    def step(self, key: str) -> float:
        return self.env_step.get(key, ROUGH_ENV_STEP) if self.rough else self.env_step[key]

    def dims(self, key: str) -> tuple[int, int]:
        return self.env_dims.get(key, (REFERENCE["obs_dim"], REFERENCE["act_dim"])) if self.rough \
            else self.env_dims[key]

    def load_words(self) -> str:
        if self.rough:
            return ("not calibrated: at a rough 4 ms per gradient update and 0.3 ms per env step "
                    "on one core")
        if self.load is None or not self.cores:
            return "calibrated on this host"
        busy = " (measured under load: figures are high)" if self.load > 0.5 * self.cores else ""
        return f"calibrated at load average {self.load:.1f} on {self.cores} cores{busy}"


ROUGH_UPDATE, ROUGH_ENV_STEP = 4e-3, 3e-4  # the guard's figures before calibration existed


def rough() -> Calibration:
    """Fixed rates for when this host cannot be calibrated: 4 ms per seed-update, 0.3 ms per env
    step and nothing for acting (the guard's rule before the calibration; benchmarks/README.md)."""
    flat = Rate(((1, 0, ROUGH_UPDATE), (8, 0, 8 * ROUGH_UPDATE)))
    return Calibration(flat, Rate(((1, 0, 0.0), (8, 0, 0.0))), {}, {}, rough=True)


def env_key(trial: Trial) -> str:
    """What a task's step time depends on: its environment component, task, adversary and options
    (not its perturbation ranges, horizon or discount: profiles that change only those share it)."""
    e = trial.environment
    decl = e.model_dump(mode="json", include={"component", "task", "adversary", "options"})
    return f"{e.component}:{e.task}-{digest(decl, 8)}"


# --- the cache --------------------------------------------------------------------------------------


def host() -> dict[str, Any]:
    """What a calibration is valid for: a change of any of these measures again. (Read from the
    installed packages' metadata: planning imports neither torch nor MuJoCo.)"""
    from importlib.metadata import version

    return {"format": CALIBRATION_FORMAT, "hostname": socket.gethostname(), "cpu": platform.processor()
            or platform.machine(), "cores": os.cpu_count(), "torch": version("torch"),
            "mujoco": version("mujoco"), "python": platform.python_version()}


def cache_file(this_host: dict[str, Any] | None = None) -> Path:
    """This host fingerprint's file: another installation (other versions) has its own."""
    this_host = this_host or host()
    base = os.environ.get("QARL_BENCH_CACHE_DIR")
    if base is None:
        from platformdirs import user_cache_dir

        base = user_cache_dir("qarl-bench")
    return Path(base) / f"calibration-{this_host['hostname']}-{digest(this_host, 10)}.json"


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and x == x and x >= 0


def _valid_points(points: Any) -> bool:
    if not isinstance(points, list):
        return False
    try:
        seen = {(int(k), tuple(h)) for k, h, m, sec in points if _number(m) and _number(sec)}
    except (TypeError, ValueError):
        return False
    return seen >= {(k, h) for k in WIDTHS for h in SHAPES}


def _networks(data: dict[str, Any]) -> dict[str, Any] | None:
    """The cache's network figures if complete (every width and shape timed), else None."""
    nets = data.get("networks")
    if isinstance(nets, dict) and _valid_points(nets.get("update")) and _valid_points(nets.get("act")):
        return nets
    return None


def _env_steps(data: dict[str, Any]) -> dict[str, Any]:
    """The cache's task figures that are complete."""
    steps = data.get("env_step")
    if not isinstance(steps, dict):
        return {}
    return {k: v for k, v in steps.items() if isinstance(v, dict) and _number(v.get("seconds"))
            and isinstance(v.get("obs_dim"), int) and isinstance(v.get("act_dim"), int)}


def _read_cache(path: Path, this_host: dict[str, Any]) -> dict[str, Any]:
    """What the file holds for this host: {} when it is missing, unreadable or of another host."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict) or data.get("host") != this_host:
        return {}
    return {"networks": _networks(data), "env_step": _env_steps(data)}


@contextlib.contextmanager
def _locked(path: Path):
    """Hold ``path``.lock exclusively (every installation of this host merges through it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path.with_name(path.name + ".lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        deadline = time.monotonic() + LOCK_WAIT_S
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise OSError(f"{path}.lock held for over {LOCK_WAIT_S:g} s") from None
                time.sleep(0.01)
        yield
    finally:
        os.close(fd)  # releases the lock


def _merge_into_cache(path: Path, this_host: dict[str, Any], ours: dict[str, Any]) -> dict[str, Any]:
    """Under the lock: re-read the file, add what we know, write it back (atomically) if it has the
    network figures. Returns what was merged (what the file now holds)."""
    with _locked(path):
        theirs = _read_cache(path, this_host)
        merged = {"host": this_host,
                  "networks": theirs.get("networks") or ours.get("networks"),
                  "env_step": {**theirs.get("env_step", {}), **ours.get("env_step", {})}}
        if merged["networks"] is None:  # a file without them would make every reader measure
            return merged
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        try:
            tmp.write_text(json.dumps(merged, indent=2, sort_keys=True))
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        return merged


def calibration(trials: Sequence[Trial], measure: bool = True,
                log: Callable[[str], None] | None = None) -> Calibration | None:
    """This host's calibration covering every task of ``trials``, measuring what the cache lacks
    (in a subprocess) unless ``measure`` is false; None when it is incomplete and not measured.
    A cache that cannot be read or written costs a line on ``log``, never the calibration."""
    say = log or (lambda line: None)
    this_host = host()
    path = cache_file(this_host)
    data = _read_cache(path, this_host)
    envs = {env_key(t): t for t in trials}
    missing = {k: t for k, t in envs.items() if k not in data.get("env_step", {})}
    networks = data.get("networks") is None
    if missing or networks:
        if not measure:
            return None
        say(f"calibrating this host ({len(missing)} task(s){' and the networks' if networks else ''}; "
            f"a few seconds, cached in {path})")
        fresh = _measure_in_subprocess(list(missing.values()), networks)
        data = {"networks": data.get("networks") or fresh.get("networks"),
                "env_step": {**data.get("env_step", {}), **fresh.get("env_step", {})}}
        try:
            merged = _merge_into_cache(path, this_host, data)
            data = {"networks": data["networks"] or merged["networks"],
                    "env_step": {**merged["env_step"], **data["env_step"]}}
        except OSError as exc:
            say(f"the calibration cache {path} cannot be written ({exc}); measured again next time")
    nets = data["networks"]
    steps = {k: data["env_step"][k] for k in envs}
    load = nets.get("load") or {}
    return Calibration(_rate(nets["update"]), _rate(nets["act"]),
                       {k: float(v["seconds"]) for k, v in steps.items()},
                       {k: (v["obs_dim"], v["act_dim"]) for k, v in steps.items()},
                       load.get("average"), load.get("cores"))


def _rate(points: list) -> Rate:
    return Rate(tuple((int(k), int(m), float(sec)) for k, _, m, sec in points))


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """The calibration child gets SIGKILL when the process that started it dies (Linux)."""
    try:
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _measure_in_subprocess(trials: list[Trial], networks: bool) -> dict[str, Any]:
    request = {"networks": networks, "parent": os.getpid(),
               "environments": {env_key(t): {"decl": t.environment.model_dump(mode="json"),
                                             "horizon": t.horizon}
                                for t in trials}}
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MUJOCO_GL": "disable"}
    proc = subprocess.run([sys.executable, "-m", "qarl_bench.run.cost"], input=json.dumps(request),
                          env=env, capture_output=True, text=True,
                          preexec_fn=_die_with_parent if sys.platform == "linux" else None)
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
        raise UserError(f"calibration failed: {lines[-1] if lines else f'exit {proc.returncode}'}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


# --- the measurement (in its own process) -----------------------------------------------------------


def _per_call(fn, window: float, slices: int = 5) -> float:
    """CPU seconds per call of ``fn``: the fastest of ``slices`` means, each over at least
    ``window / slices`` CPU seconds, after two warm-up calls.

    The fastest slice, not the mean of one window: on a shared host a neighbour's burst (cache,
    memory bandwidth, a sibling hyper-thread) only ever slows a slice down, so the minimum is the
    figure that repeats between calibrations (``timeit``'s rule)."""
    fn()
    fn()
    best = float("inf")
    for _ in range(slices):
        n, start = 0, time.process_time()
        while True:
            fn()
            n += 1
            used = time.process_time() - start
            if used >= window / slices:
                break
        best = min(best, used / n)
    return best


def _player(hidden: Sequence[int], obs_dim: int, act_dim: int, batch_size: int, k: int = 1):
    import torch

    from qarl_bench.sac.learner import SAC, SACParams

    params = SACParams(hidden=tuple(hidden), batch_size=batch_size, learning_starts=1, actor_starts=1)
    player = SAC(params, obs_dim=obs_dim, act_dim=act_dim, seeds=list(range(k)), role="protagonist",
                 gamma=0.99, capacity=4096, precision="fp32")
    player.buffer.data.normal_(generator=torch.Generator().manual_seed(0))
    player.buffer.data[..., obs_dim:obs_dim + act_dim].clamp_(-1, 1)
    player.buffer.size = player.buffer.capacity
    return player


def measure_networks(window: float = 0.3) -> dict[str, Any]:
    """Points [K, hidden, MACs per seed, CPU seconds per call] of the update and the acting step."""
    import torch

    o, a, b = REFERENCE["obs_dim"], REFERENCE["act_dim"], REFERENCE["batch_size"]
    update, act = [], []
    for k in WIDTHS:
        for hidden in SHAPES:
            player = _player(hidden, o, a, b, k)
            update.append([k, list(hidden), update_macs(hidden, b, o, a), _per_call(player.update, window)])
            obs, row = torch.zeros(k, o), torch.zeros(k, player.buffer.row_dim)

            def step(player=player, obs=obs, row=row):
                player.act(obs, player.action_noise(1)[:, 0])
                player.buffer.add(row)

            act.append([k, list(hidden), actor_macs(o, a, hidden), _per_call(step, window / 3)])
    return {"update": update, "act": act}


def measure_env_step(decl: dict[str, Any], horizon: int, registry: Registry,
                     window: float = 0.3) -> dict[str, Any]:
    import numpy as np

    from qarl_bench.api import EnvironmentDecl

    parsed = EnvironmentDecl.model_validate(decl)
    env = registry.get("environment", parsed.component).build(parsed, horizon)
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
                "act_dim": spec.protagonist_action_dim, "load": _load()}
    finally:
        env.close()


def _load() -> dict[str, Any]:
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return {"average": round(os.getloadavg()[0], 2), "cores": cores, "at": round(time.time())}


def main() -> int:
    """Read a request (JSON on stdin), print the measurements as one JSON line."""
    request = json.loads(sys.stdin.read())
    parent = request.get("parent")
    if parent is not None and os.getppid() != parent:  # its parent died before it was watched
        return 1
    import logging

    import torch

    torch.set_num_threads(1)
    logging.getLogger("absl").setLevel(logging.ERROR)
    out: dict[str, Any] = {}
    if request.get("networks"):
        out["networks"] = {**measure_networks(), "load": _load()}
    environments = request.get("environments", {})
    if environments:
        from qarl_bench.registry import build_registry

        registry = build_registry()  # this process's, from the same plugin sources as its parent's
        out["env_step"] = {key: measure_env_step(e["decl"], e["horizon"], registry)
                           for key, e in environments.items()}
    else:
        out["env_step"] = {}
    print(json.dumps(out))
    return 0


# --- the estimate -----------------------------------------------------------------------------------


def _players(trial: Trial, registry: Registry) -> int:
    caps = registry.get("algorithm", trial.algorithm).capabilities
    return 2 if caps.needs_adversary else 1


def curve_env_steps(trial: Trial, registry: Registry) -> int:
    """Learning-curve episodes after every iteration: nominal, and against the adversary if any."""
    return (trial.budget.iterations * trial.evaluation.curve_episodes * trial.horizon
            * _players(trial, registry))


def _networks_of(trial: Trial, registry: Registry) -> tuple[tuple[int, ...], int]:
    component = registry.get("algorithm", trial.algorithm)
    try:
        params = component.params.model_validate(trial.params)
    except Exception:  # noqa: BLE001 - validation reported it; keep the estimate rough
        params = None
    return tuple(getattr(params, "hidden", DEFAULT_HIDDEN)), int(getattr(params, "batch_size", DEFAULT_BATCH))


def trial_parts(trial: Trial, cal: Calibration, registry: Registry, k: int = 1) -> tuple[float, float]:
    """CPU seconds of one trial trained in a group of ``k`` seeds (its share of the group):
    (training with its learning curves, final evaluation). ``registry``: where the algorithm comes
    from."""
    hidden, batch = _networks_of(trial, registry)
    key = env_key(trial)
    obs_dim, act_dim = cal.dims(key)
    step = cal.step(key) + _players(trial, registry) * cal.act(hidden, obs_dim, act_dim, k)
    updates = trial.estimate.get("updates", 0) * cal.update(hidden, batch, obs_dim, act_dim, k)
    train = updates + (trial.estimate.get("env_steps", 0) + curve_env_steps(trial, registry)) * step
    return train, trial.estimate.get("eval_env_steps", 0) * step


def trial_seconds(trial: Trial, cal: Calibration, registry: Registry, k: int = 1) -> float:
    return sum(trial_parts(trial, cal, registry, k))


def group_parts(trials: Sequence[Trial], cal: Calibration, registry: Registry) -> tuple[float, float]:
    """A group's estimate (training, evaluation): its trials trained together, at its width."""
    parts = [trial_parts(t, cal, registry, len(trials)) for t in trials]
    return sum(p[0] for p in parts), sum(p[1] for p in parts)


@dataclass(frozen=True)
class Cost:
    cpu_s: float  # every group's CPU seconds, summed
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


def estimate(plan: Plan, jobs: int, cal: Calibration, seed_batch: int | None,
             registry: Registry) -> Cost:
    """The plan's cost on this host with ``jobs`` worker processes, its groups formed as the driver
    forms them, each charged at its width (what ``run``'s guard and ETA use too)."""
    from qarl_bench.run.batching import _by_batch
    from qarl_bench.run.worker import group_id

    groups = [g for batch in _by_batch(list(plan.trials), seed_batch, jobs, registry) for g in batch]
    group_s = {group_id(g): sum(group_parts(g, cal, registry)) for g in groups}
    return Cost(sum(group_s.values()), schedule(list(group_s.values()), jobs), jobs, group_s)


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
