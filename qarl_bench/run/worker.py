"""The worker side: train one trial group (K seeds of one configuration), evaluate it, report back.

A worker never writes the store. It sends events to the driver through ``emit`` (the event
dataclasses of ``qarl_bench.api``: ``CurveEvent``, ``TruncateEvent``, ``DigestEvent``, ``EvalEvent``,
``ProgressEvent``). ``run_group`` is the ``work`` the driver hands its executor (``api.Executor``).
Checkpoints are written atomically (temporary file, then rename) at iteration boundaries, so an
interrupted group resumes from its last one and ends exactly as an uninterrupted one would.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import time
import traceback
from dataclasses import dataclass, field, replace
from functools import cache, partial
from pathlib import Path
from typing import Any

import numpy as np

from qarl_bench.api import (
    AgentContext,
    CurriculumContext,
    CurveEvent,
    DigestEvent,
    EvalEvent,
    GroupResult,
    OnEvent,
    ProgressEvent,
    TruncateEvent,
)
from qarl_bench.errors import StorageError, is_storage_error
from qarl_bench.registry import Registry, build_registry
from qarl_bench.run.rollout import run_episodes
from qarl_bench.store import RunFolder
from qarl_bench.suite.plan import Trial, digest

Emit = OnEvent


@dataclass
class GroupJob:
    trials: list[Trial]
    run_dir: Path
    threads: int = 1
    skip_training: bool = False  # training finished earlier: evaluate from the final checkpoint
    done_points: dict[str, set[tuple[str, int]]] = field(default_factory=dict)
    timeout: float | None = None  # seconds one attempt may run (executors stop it after that)
    max_retries: int = 2  # a worker that dies is replaced and the group retried this many times
    # The registry of whoever made the job (the driver, verify), for a group run in its process; it
    # does not pickle: a job sent to another process runs with that process's (``process_registry``).
    registry: Registry | None = field(default=None, repr=False, compare=False)
    stop_after: int | None = None  # train only this many iterations, store nothing (verify)

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "registry": None}

    @property
    def id(self) -> str:
        return group_id(self.trials)

    @property
    def folder(self) -> Path:
        return RunFolder(self.run_dir).group(self.id)


def group_id(trials: list[Trial]) -> str:
    return digest(sorted(t.id for t in trials))


@cache
def process_registry() -> Registry:
    """The registry of a worker process, built once (while it waits for its first group, or at it)
    from the same plugin sources as its driver's: a group sent from another process arrives without
    the driver's registry and runs with this one."""
    return build_registry()


def build_agent(trials: list[Trial], threads: int = 1, *, registry: Registry):
    """The Agent of a group, its environment factory and the environment's spec."""
    first = trials[0]
    decl = first.environment
    env_component = registry.get("environment", decl.component)
    horizon = first.horizon
    make_env = partial(env_component.build, decl, horizon)
    probe = make_env()
    spec = probe.spec
    probe.close()
    algorithm = registry.get("algorithm", first.algorithm)
    params = algorithm.params.model_validate(first.params)
    budget = replace(first.budget, horizon=horizon)  # the horizon the trial plays
    curriculum = None
    if first.curriculum:
        ccomp = registry.get("curriculum", first.curriculum)
        cparams = ccomp.params.model_validate(first.curriculum_params)
        cctx = CurriculumContext(budget.iterations, budget.episodes_per_phase, spec.gamma, horizon)
        curriculum = partial(ccomp.build, cparams, cctx)
    ctx = AgentContext(
        spec=spec, make_env=make_env, seeds=[t.seed for t in trials], budget=budget,
        device=first.device, precision=first.precision, curriculum=curriculum, threads=threads,
        robustness=dict(decl.robustness), environment=decl,
    )
    return algorithm.build(params, ctx), make_env, spec


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used: the group fails with this one line, not a traceback."""


def _check_owner(path: Path, state: dict[str, Any], job: GroupJob) -> None:
    """A checkpoint names its group (since it was written with one): another group's is refused."""
    owner = state.get("group")
    if owner is not None and owner != job.id:
        raise CheckpointError(f"{path} is the checkpoint of group {owner}, not of this group "
                              f"({job.id}); nothing of it was loaded. Put it back where it came from, "
                              "or delete it to train this group from its start")


def _save(path: Path, state: dict[str, Any]) -> None:
    """Write a checkpoint atomically: a temporary file, renamed over the last one when complete."""
    import torch

    tmp = path.with_suffix(".tmp")
    try:
        with open(tmp, "wb") as f:
            torch.save(state, f)
        os.replace(tmp, path)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if is_storage_error(exc):
            raise StorageError.writing(path.parent, exc) from exc
        raise


def _load(path: Path) -> dict[str, Any] | None:
    """A checkpoint's tensors, numbers and RNG states; a file holding anything else (code to run) is
    refused before any of it is run."""
    import pickle

    import torch

    path.with_suffix(".tmp").unlink(missing_ok=True)  # a write a kill interrupted
    if not path.exists():
        return None
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError) as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        detail = next((ln for ln in lines if "GLOBAL" in ln or "Unsupported" in ln),
                      lines[0] if lines else type(exc).__name__)
        raise CheckpointError(
            f"{path} is not a checkpoint that can be trusted ({detail}); nothing in it was run. "
            "Delete the file to train this group again from its start, or restore a trusted copy"
        ) from None


def _as_row(event: CurveEvent | DigestEvent) -> tuple:
    """A curve or digest event as a checkpoint keeps it: a plain tuple, which ``torch.load`` with
    ``weights_only`` reads (a dataclass it refuses), as checkpoints have always held them."""
    if isinstance(event, CurveEvent):
        return ("curve", event.trial_id, event.iteration, event.counters, event.metrics)
    return ("digest", event.trial_id, event.iteration, event.digest)


def _from_row(row) -> CurveEvent | DigestEvent:
    kind, *fields = row
    return CurveEvent(*fields) if kind == "curve" else DigestEvent(*fields)


def _curve_seeds(evaluation, cfg, iteration: int, k: int, n: int) -> np.ndarray:
    seeds = evaluation.episode_seeds(cfg, "curve", iteration, n)
    return np.tile(np.asarray(seeds, dtype=np.int64), (k, 1))


def state_digest(state: Any) -> str:
    """A hash of an agent's state: its parameters, optimiser moments and RNG states, bit for bit.
    Replay buffers are left out (large, and determined by the trajectory the curves already hash)."""
    h = hashlib.sha256()

    def walk(x: Any, key: str = "") -> None:
        if "buffer" in key:
            return
        if isinstance(x, dict):
            for k in sorted(x, key=str):
                h.update(f"<{k}>".encode())
                walk(x[k], str(k))
        elif isinstance(x, (list, tuple)):
            h.update(f"[{len(x)}]".encode())
            for item in x:
                walk(item, key)
        elif hasattr(x, "detach"):  # a tensor
            t = x.detach().cpu().contiguous()
            h.update(f"{t.dtype}{tuple(t.shape)}".encode())
            h.update(t.reshape(-1).view(torch_uint8()).numpy().tobytes())
        elif isinstance(x, np.ndarray):
            h.update(f"{x.dtype}{x.shape}".encode() + np.ascontiguousarray(x).tobytes())
        else:
            h.update(repr(x).encode())

    walk(state)
    return h.hexdigest()[:16]


def torch_uint8():
    import torch

    return torch.uint8


def iteration_digest(metrics: dict[str, float], counters: dict[str, Any], parameters: str | None) -> str:
    """What ``verify`` compares: one seed's iteration (its curve numbers and counters, and at a
    checkpoint the group's state) as 16 hex digits."""
    text = json.dumps([metrics, counters, parameters], sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class NonFiniteLoss(RuntimeError):
    pass


def _check_losses(metrics: dict[str, float], trial: Trial, iteration: int) -> None:
    """A loss that is nan or infinite has broken training: stop the group instead of storing it."""
    bad = {k: v for k, v in metrics.items() if "loss" in k.split("/") and not math.isfinite(v)}
    if bad:
        what = ", ".join(f"{k}={v}" for k, v in sorted(bad.items()))
        raise NonFiniteLoss(f"non-finite loss at iteration {iteration} of seed {trial.seed}: {what}")


def _plain(values: dict[str, Any]) -> dict[str, Any]:
    """numpy scalars as Python numbers: what a checkpoint holds must load with ``weights_only``."""
    return {k: v.item() if isinstance(v, np.generic) else v for k, v in values.items()}


class _LogFile(logging.FileHandler):
    def handleError(self, record: logging.LogRecord) -> None:
        pass  # a log line that cannot be written (disk full) is no reason to print a traceback


def run_group(job: GroupJob, emit: Emit) -> GroupResult:
    """Train (or resume) and evaluate one group. Exceptions become a failed result, never a crash."""
    log = logging.getLogger(f"qarl_bench.group.{job.id}")
    log.setLevel(logging.INFO)
    log.propagate = False
    logging.getLogger("absl").setLevel(logging.ERROR)
    handler: logging.Handler | None = None
    sent = 0

    def counted(event) -> None:
        nonlocal sent
        emit(event)
        sent += 1

    counted(ProgressEvent(job.id, "starting"))
    try:
        job.folder.mkdir(parents=True, exist_ok=True)
        handler = _LogFile(job.folder / RunFolder.LOG)
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        log.addHandler(handler)
        import torch

        torch.set_num_threads(max(1, job.threads))
        registry = job.registry if job.registry is not None else process_registry()
        result = _train_and_evaluate(job, registry, counted, log)
    except StorageError as exc:
        result = GroupResult(False, str(exc), [{} for _ in job.trials], fatal=True)
    except CheckpointError as exc:
        log.error("group failed: %s", exc)
        result = GroupResult(False, str(exc), [{} for _ in job.trials])
    except Exception as exc:
        if is_storage_error(exc):
            result = GroupResult(False, str(StorageError.writing(job.folder, exc)),
                                 [{} for _ in job.trials], fatal=True)
        else:
            text = traceback.format_exc()
            log.error("group failed:\n%s", text)
            result = GroupResult(False, text, [{} for _ in job.trials])
    finally:
        if handler is not None:
            log.removeHandler(handler)
            handler.close()
    result.events = sent
    return result


def _train_and_evaluate(job: GroupJob, registry: Registry, emit: Emit, log: logging.Logger) -> GroupResult:
    trials = job.trials
    first = trials[0]
    k = len(trials)
    from qarl_bench.run import evaluation

    cfg = first.evaluation
    agent, make_env, spec = build_agent(trials, job.threads, registry=registry)
    _log_observation_std(first.environment, make_env, log)
    checkpoint = job.folder / RunFolder.CHECKPOINT
    iterations = first.budget.iterations
    every = first.budget.checkpoint_every
    start, wall_offset, cpu_offset = 0, 0.0, 0.0
    sent: list = []  # every curve and digest event so far: checkpoints keep them, a resume resends
    state = _load(checkpoint)
    if state is not None:
        _check_owner(checkpoint, state, job)
        try:
            agent.load_state_dict(state["agent"])
        except Exception as exc:  # noqa: BLE001 - shapes or seeds of another configuration
            first_line = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise CheckpointError(f"{checkpoint} does not fit this group ({type(exc).__name__}: "
                                  f"{first_line}); delete it to train the group from its start") from None
        start, wall_offset = state["iteration"] + 1, state["wall_s"]
        cpu_offset = state.get("cpu_s", 0.0)  # checkpoints before CPU time was kept: from here on
        log.info("resumed from checkpoint after iteration %d", state["iteration"])
        for t in trials:
            emit(TruncateEvent(t.id, state["iteration"]))
        # The driver may have died before it stored what was sent before the checkpoint: send it again
        # (checkpoints of older versions lack it, and their rows are as the driver stored them).
        sent = [_from_row(row) for row in state.get("rows", [])]
        for event in sent:
            emit(event)
    elif job.skip_training:
        raise RuntimeError("training is marked finished but its checkpoint is missing")
    t0, cpu0 = time.perf_counter(), time.process_time()
    curve_envs = [make_env() for _ in trials]
    curve_episodes = cfg.curve_episodes
    deterministic = cfg.deterministic
    last_steps, last_time = None, time.perf_counter()
    for it in range(start, min(iterations, job.stop_after or iterations)):
        records = agent.train_iteration(it)
        seeds = _curve_seeds(evaluation, cfg, it, k, curve_episodes)
        protagonist = agent.curve_protagonist()
        nominal = run_episodes(curve_envs, protagonist, None, seeds, deterministic).mean(axis=1)
        adversary = agent.curve_adversary()
        against = (run_episodes(curve_envs, protagonist, adversary, seeds, deterministic).mean(axis=1)
                   if adversary is not None else None)
        wall = wall_offset + time.perf_counter() - t0
        counters = agent.counters()
        checkpointed = (it + 1) % every == 0 or it == iterations - 1
        state = agent.state_dict() if checkpointed else None
        parameters = state_digest(state) if state is not None else None
        for i, t in enumerate(trials):
            metrics = {"return/nominal": float(nominal[i]), **_plain(records[i])}
            if against is not None:
                metrics["return/adversary"] = float(against[i])
            _check_losses(metrics, t, it)
            plain = _plain(counters[i])
            for event in (CurveEvent(t.id, it, {**plain, "wall_s": wall}, metrics),
                          DigestEvent(t.id, it, iteration_digest(metrics, plain, parameters))):
                sent.append(event)
                emit(event)
        if state is not None and job.stop_after is None:
            _save(checkpoint, {"agent": state, "iteration": it, "wall_s": wall,
                               "rows": [_as_row(event) for event in sent], "group": job.id,
                               "cpu_s": cpu_offset + time.process_time() - cpu0})
        now = time.perf_counter()
        steps = sum(c["env_steps"] for c in counters)
        rate = (steps - last_steps) / (now - last_time) if last_steps is not None else None
        last_steps, last_time = steps, now
        emit(ProgressEvent(job.id, "train", iteration=it + 1, iterations=iterations,
                           env_steps_per_s=rate))
        log.info("iteration %d/%d: %s", it + 1, iterations,
                 ", ".join(f"{k_}={v:.4g}" for k_, v in sorted(records[0].items())))
    for env in curve_envs:
        env.close()
    evaluated: list[set[tuple[str, int]]] = [set() for _ in trials]
    if job.stop_after is None:
        emit(ProgressEvent(job.id, "evaluate"))
        skip = frozenset.intersection(*[frozenset(job.done_points.get(t.id, set())) for t in trials])
        trainer = _best_response_trainer(trials, cfg)
        planned = [0]
        rows = evaluation.evaluate(agent, make_env, first.environment, cfg, k, skip=skip,
                                   train_best_response=trainer,
                                   on_points=lambda n: planned.__setitem__(0, n),
                                   threat_envs=threat_factories(trials, cfg, registry, log))
        for done, (index, row) in enumerate(rows, start=1):
            emit(EvalEvent(trials[index].id, row))
            evaluated[index].add((row.kind, row.point))
            if done % k == 0:  # every seed has played the point
                emit(ProgressEvent(job.id, "evaluate", point=done // k, points=planned[0]))
        evaluated = [points | skip for points in evaluated]
    rows = [{"iterations": iterations, "evaluations": sorted(points)} for points in evaluated]
    # The group's whole cost, evaluation and best-response training included (the curves keep the
    # training's wall time per iteration).
    cost = {"wall_s": wall_offset + time.perf_counter() - t0,
            "cpu_s": cpu_offset + time.process_time() - cpu0}
    return GroupResult(True, None, [{**c, **cost} for c in agent.counters()], rows=rows)


def threat_factories(trials: list[Trial], cfg, registry: Registry,
                     log: logging.Logger | None = None) -> list:
    """One environment factory per ``evaluation.threats`` entry: the group's environment with that
    entry's adversary (resolved at validate, so each is a whole declaration)."""
    from qarl_bench.suite.threats import threat_environment

    first = trials[0]
    decl = first.environment
    component = registry.get("environment", decl.component)
    horizon = first.horizon
    factories = []
    for entry in cfg.threats:
        threat = threat_environment(entry, decl)
        factories.append(partial(component.build, threat, horizon))
        if log is not None:
            _log_observation_std(threat, factories[-1], log)
    return factories


def _log_observation_std(decl, make_env, log: logging.Logger) -> None:
    """Record the per-dimension standard deviation an observation adversary's ``scale: std`` uses
    (measured once per task and process over nominal rollouts) in the group's log."""
    if getattr(decl.adversary, "scale", None) != "std":
        return
    probe = make_env()
    std = getattr(getattr(probe, "threat", None), "std", None)
    probe.close()
    if std is not None:
        log.info("observation adversary of %s (bound %g x std): per-dimension std over nominal "
                 "rollouts %s", decl.id, decl.adversary.bound, [float(x) for x in std])


def _best_response_trainer(trials: list[Trial], cfg):
    from qarl_bench.run.best_response import train_best_response

    return partial(train_best_response, seeds=[t.seed for t in trials],
                   deterministic=cfg.deterministic, device=trials[0].device)
