"""The worker side: train one trial group (K seeds of one configuration), evaluate it, report back.

A worker never writes the store. It sends events to the driver through ``emit``:
``("curve", trial_id, iteration, counters, metrics)``, ``("truncate", trial_id, iteration)``,
``("eval", trial_id, row)``, ``("progress", group_id, info)`` and ``("log", group_id, line)``.
Checkpoints are written atomically (temporary file, then rename) at iteration boundaries, so an
interrupted group resumes from its last one and ends exactly as an uninterrupted one would.
"""

from __future__ import annotations

import logging
import os
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from qarl_bench.api import AgentContext, Budget, CurriculumContext
from qarl_bench.registry import default_registry
from qarl_bench.run.rollout import run_episodes
from qarl_bench.suite.plan import Trial, digest

Emit = Callable[[tuple], None]


@dataclass
class GroupJob:
    trials: list[Trial]
    run_dir: Path
    threads: int = 1
    skip_training: bool = False  # training finished earlier: evaluate from the final checkpoint
    done_points: dict[str, set[tuple[str, int]]] = field(default_factory=dict)

    @property
    def id(self) -> str:
        return group_id(self.trials)

    @property
    def folder(self) -> Path:
        return self.run_dir / "groups" / self.id


def group_id(trials: list[Trial]) -> str:
    return digest(sorted(t.id for t in trials))


@dataclass
class GroupResult:
    ok: bool
    error: str | None
    counters: list[dict[str, Any]]


def _evaluation_module():
    try:
        from qarl_bench.run import evaluation
    except ImportError:  # pragma: no cover - the module is part of the package
        return None
    return evaluation


def build_agent(trials: list[Trial], threads: int = 1):
    """The Agent of a group, its environment factory and the environment's spec."""
    registry = default_registry()
    first = trials[0]
    decl = first.environment
    env_component = registry.get("environment", decl.component)
    horizon = decl.horizon or first.budget["horizon"]
    make_env = partial(env_component.build, decl, horizon)
    probe = make_env()
    spec = probe.spec
    probe.close()
    algorithm = registry.get("algorithm", first.algorithm)
    params = algorithm.params.model_validate(first.params)
    budget = Budget(
        iterations=first.budget["iterations"],
        episodes_per_phase=first.budget["episodes_per_phase"],
        horizon=horizon,
        checkpoint_every=first.budget["checkpoint_every"],
    )
    curriculum = None
    if first.curriculum:
        ccomp = registry.get("curriculum", first.curriculum)
        cparams = ccomp.params.model_validate(first.curriculum_params)
        cctx = CurriculumContext(budget.iterations, budget.episodes_per_phase, spec.gamma, horizon)
        curriculum = partial(ccomp.build, cparams, cctx)
    ctx = AgentContext(
        spec=spec, make_env=make_env, seeds=[t.seed for t in trials], budget=budget,
        device=first.device, precision=first.precision, curriculum=curriculum, threads=threads,
    )
    return algorithm.build(params, ctx), make_env, spec


def _save(path: Path, state: dict[str, Any]) -> None:
    import torch

    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


def _load(path: Path) -> dict[str, Any] | None:
    import torch

    if not path.exists():
        return None
    return torch.load(path, map_location="cpu", weights_only=False)


def _curve_seeds(evaluation, cfg, iteration: int, k: int, n: int) -> np.ndarray:
    if evaluation is not None and hasattr(evaluation, "episode_seeds"):
        seeds = evaluation.episode_seeds(cfg, "curve", iteration, n)
    else:
        seeds = np.random.default_rng([10**6, iteration]).integers(0, 2**31, n)
    return np.tile(np.asarray(seeds, dtype=np.int64), (k, 1))


def run_group(job: GroupJob, emit: Emit) -> GroupResult:
    """Train (or resume) and evaluate one group. Exceptions become a failed result, never a crash."""
    job.folder.mkdir(parents=True, exist_ok=True)
    log = logging.getLogger(f"qarl_bench.group.{job.id}")
    handler = logging.FileHandler(job.folder / "log.txt")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False
    logging.getLogger("absl").setLevel(logging.ERROR)
    emit(("progress", job.id, {"phase": "starting"}))
    try:
        import torch

        torch.set_num_threads(max(1, job.threads))
        return _train_and_evaluate(job, emit, log)
    except Exception:
        text = traceback.format_exc()
        log.error("group failed:\n%s", text)
        return GroupResult(False, text, [{} for _ in job.trials])
    finally:
        log.removeHandler(handler)
        handler.close()


def _train_and_evaluate(job: GroupJob, emit: Emit, log: logging.Logger) -> GroupResult:
    trials = job.trials
    first = trials[0]
    k = len(trials)
    evaluation = _evaluation_module()
    cfg = evaluation.EvaluationConfig.model_validate(first.evaluation) if evaluation else None
    agent, make_env, spec = build_agent(trials, job.threads)
    checkpoint = job.folder / "checkpoint.pt"
    iterations = first.budget["iterations"]
    every = first.budget["checkpoint_every"]
    start, wall_offset = 0, 0.0
    curve: list[tuple] = []  # every curve event so far; checkpoints keep it, a resume sends it again
    state = _load(checkpoint)
    if state is not None:
        agent.load_state_dict(state["agent"])
        start, wall_offset = state["iteration"] + 1, state["wall_s"]
        log.info("resumed from checkpoint after iteration %d", state["iteration"])
        for t in trials:
            emit(("truncate", t.id, state["iteration"]))
        # The driver may have died before it stored what was sent before the checkpoint: send it again
        # (checkpoints of older versions lack it, and their rows are as the driver stored them).
        curve = [tuple(event) for event in state.get("curves", [])]
        for event in curve:
            emit(event)
    elif job.skip_training:
        raise RuntimeError("training is marked finished but its checkpoint is missing")
    t0 = time.perf_counter()
    curve_envs = [make_env() for _ in trials]
    curve_episodes = cfg.curve_episodes if cfg is not None else 2
    deterministic = cfg.deterministic if cfg is not None else True
    last_steps, last_time = None, time.perf_counter()
    for it in range(start, iterations):
        records = agent.train_iteration(it)
        seeds = _curve_seeds(evaluation, cfg, it, k, curve_episodes)
        protagonist = agent.protagonist()
        nominal = run_episodes(curve_envs, protagonist, None, seeds, deterministic).mean(axis=1)
        adversary = agent.curve_adversary()
        against = (run_episodes(curve_envs, protagonist, adversary, seeds, deterministic).mean(axis=1)
                   if adversary is not None else None)
        wall = wall_offset + time.perf_counter() - t0
        counters = agent.counters()
        for i, t in enumerate(trials):
            metrics = {"return/nominal": float(nominal[i]), **records[i]}
            if against is not None:
                metrics["return/adversary"] = float(against[i])
            curve.append(("curve", t.id, it, {**counters[i], "wall_s": wall}, metrics))
            emit(curve[-1])
        if (it + 1) % every == 0 or it == iterations - 1:
            _save(checkpoint, {"agent": agent.state_dict(), "iteration": it, "wall_s": wall,
                               "curves": curve})
        now = time.perf_counter()
        steps = sum(c["env_steps"] for c in counters)
        rate = (steps - last_steps) / (now - last_time) if last_steps is not None else None
        last_steps, last_time = steps, now
        emit(("progress", job.id, {"iteration": it + 1, "iterations": iterations,
                                    "env_steps_per_s": rate, "phase": "train"}))
        log.info("iteration %d/%d: %s", it + 1, iterations,
                 ", ".join(f"{k_}={v:.4g}" for k_, v in sorted(records[0].items())))
    for env in curve_envs:
        env.close()
    train_wall = wall_offset + time.perf_counter() - t0
    if evaluation is not None and cfg is not None:
        emit(("progress", job.id, {"phase": "evaluate"}))
        skip = frozenset.intersection(*[frozenset(job.done_points.get(t.id, set())) for t in trials])
        trainer = _best_response_trainer(trials, cfg)
        for index, row in evaluation.evaluate(agent, make_env, first.environment, cfg, k, skip=skip,
                                              train_best_response=trainer):
            emit(("eval", trials[index].id, row))
    counters = agent.counters()
    return GroupResult(True, None, [{**c, "wall_s": train_wall} for c in counters])


def _best_response_trainer(trials: list[Trial], cfg):
    from qarl_bench.run.best_response import train_best_response

    return partial(train_best_response, seeds=[t.seed for t in trials],
                   deterministic=cfg.deterministic, device=trials[0].device)
