"""``qarl-bench verify``: train the start of a stored trial again and compare it with what was stored.

Every training iteration stores a digest per trial (its curve numbers and counters, and at each
checkpoint the group's whole state: parameters, optimiser moments, RNG states). ``verify`` rebuilds the
trial's group from the stored configurations, trains its first iterations in a scratch folder and
compares the digests: on the same machine with the same versions they are identical.
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass
from pathlib import Path

from qarl_bench.errors import UserError
from qarl_bench.registry import Registry
from qarl_bench.run.worker import GroupJob, run_group
from qarl_bench.store import Store
from qarl_bench.suite.plan import Trial


@dataclass
class Verdict:
    trial: str
    iterations: int
    mismatch: int | None  # the first iteration whose digest differs

    @property
    def ok(self) -> bool:
        return self.mismatch is None


def group_of(run_dir: Path, trial_id: str, configs: dict[str, dict]) -> list[Trial]:
    """The trial and its batch mates (the trials trained in the same process), in seed order."""
    marker = run_dir / "trials" / trial_id / "group.txt"
    if not marker.exists():
        return [Trial.from_json(configs[trial_id])]
    group = marker.read_text().strip()
    mates = [tid for tid in configs
             if (run_dir / "trials" / tid / "group.txt").exists()
             and (run_dir / "trials" / tid / "group.txt").read_text().strip() == group]
    return sorted((Trial.from_json(configs[t]) for t in mates), key=lambda t: t.seed)


def verify(run_dir: Path, trial_id: str, iterations: int | None = None,
           registry: Registry | None = None) -> Verdict:
    run_dir = Path(run_dir)
    store = Store(run_dir / "results.sqlite", readonly=True)
    try:
        configs = {r["id"]: json.loads(r["config"]) for r in store.rows("trials")}
        if trial_id not in configs:
            raise UserError(f"{run_dir}: no trial {trial_id!r} in this run")
        stored = store.digests(trial_id)
    finally:
        store.close()
    if not stored:
        raise UserError(f"trial {trial_id} has no stored digests (it was trained by an older version "
                        "or not at all)")
    n = min(iterations or 1, max(stored) + 1)
    if any(i not in stored for i in range(n)):
        raise UserError(f"trial {trial_id}: digests of its first {n} iterations are not all stored")
    trials = group_of(run_dir, trial_id, configs)
    computed: dict[int, str] = {}

    def collect(event: tuple) -> None:
        if event[0] == "digest" and event[1] == trial_id:
            computed[event[2]] = event[3]

    with tempfile.TemporaryDirectory(prefix="qarl-bench-verify-") as scratch:
        job = GroupJob(trials, Path(scratch), stop_after=n, registry=registry)
        result = run_group(job, collect)
    if not result.ok:
        raise RuntimeError(f"training trial {trial_id} again failed:\n{result.error}")
    mismatch = next((i for i in range(n) if computed.get(i) != stored[i]), None)
    return Verdict(trial_id, n, mismatch)
