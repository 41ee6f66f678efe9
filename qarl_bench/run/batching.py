"""How the driver batches a plan's trials into groups: seeds of one configuration per process."""

from __future__ import annotations

import os

from qarl_bench.registry import Registry
from qarl_bench.suite.plan import Trial, group_trials

MAX_AUTO_BATCH = 8


def default_jobs() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def batch_size(trial: Trial, override: int | None, configurations: int = 1, jobs: int = 1,
               seeds: int = MAX_AUTO_BATCH, *, registry: Registry) -> int:
    """Seeds per process: the suite's or command line's choice; 'auto' keeps every core busy.

    'auto' stacks up to 8 seeds of one configuration (faster per seed than one process each, see
    benchmarks/), but splits them when there are fewer configurations than worker processes.
    """
    caps = registry.get("algorithm", trial.algorithm).capabilities
    if not caps.seed_batching:
        return 1
    if override is not None:
        return override
    if trial.seed_batch != "auto":
        return int(trial.seed_batch)
    chunks = max(1, -(-jobs // max(1, configurations)))  # ceil(jobs / configurations)
    return max(1, min(MAX_AUTO_BATCH, -(-seeds // chunks)))


def _by_batch(trials: list[Trial], override: int | None, jobs: int,
              registry: Registry) -> list[list[list[Trial]]]:
    by_key: dict[str, list[Trial]] = {}
    for t in trials:
        by_key.setdefault(t.group_key, []).append(t)
    by_size: dict[int, list[Trial]] = {}
    for members in by_key.values():
        size = batch_size(members[0], override, len(by_key), jobs, len(members), registry=registry)
        by_size.setdefault(size, []).extend(members)
    return [group_trials(ts, size) for size, ts in sorted(by_size.items())]
