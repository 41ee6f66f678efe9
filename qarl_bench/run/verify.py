"""``qarl-bench verify``: train the start of a stored trial again and compare it with what was stored.

Every training iteration stores a digest per trial (its curve numbers and counters, and at each
checkpoint the group's whole state: parameters, optimiser moments, RNG states). ``verify`` rebuilds the
trial's group from the stored configurations, trains its first iterations in a scratch folder and
compares the digests: on the same machine with the same versions they are identical. It then checks
the stored curve rows of those iterations against what their digests were computed from (the retrained
rows, whose digests matched): a row changed after it was stored (``UPDATE curves SET value=...``), or
one missing or added, is named.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from qarl_bench.api import CurveEvent, DigestEvent, Event
from qarl_bench.errors import UserError
from qarl_bench.registry import Registry
from qarl_bench.run.worker import GroupJob, run_group
from qarl_bench.store import RunFolder
from qarl_bench.suite.plan import Trial


@dataclass
class Verdict:
    trial: str
    iterations: int
    mismatch: int | None  # the first iteration whose digest differs
    # stored curve rows that differ from what their (matching) digests were computed from, in words
    rows: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.mismatch is None and not self.rows


def group_of(run_dir: Path, trial_id: str, configs: dict[str, dict]) -> list[Trial]:
    """The trial and its batch mates (the trials trained in the same process), in seed order."""
    run = RunFolder(run_dir)
    group = run.group_of(trial_id)
    if group is None:
        return [Trial.from_json(configs[trial_id])]
    mates = [tid for tid in configs if run.group_of(tid) == group]
    return sorted((Trial.from_json(configs[t]) for t in mates), key=lambda t: t.seed)


def verify(run_dir: Path, trial_id: str, iterations: int | None, registry: Registry) -> Verdict:
    run_dir = Path(run_dir)
    store = RunFolder(run_dir).open_store(readonly=True)
    try:
        configs = {i: r.config for i, r in store.trial_records().items()}
        if trial_id not in configs:
            raise UserError(f"{run_dir}: no trial {trial_id!r} in this run")
        stored = store.digests(trial_id)
        curve_rows = [r for r in store.rows("curves") if r["trial_id"] == trial_id]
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
    retrained: dict[tuple[int, str], tuple[str, object]] = {}  # (iteration, column) -> (what, value)

    def collect(event: Event) -> None:
        if isinstance(event, DigestEvent) and event.trial_id == trial_id:
            computed[event.iteration] = event.digest
        elif isinstance(event, CurveEvent) and event.trial_id == trial_id:
            for name, value in event.metrics.items():
                retrained[(event.iteration, name)] = (name, float(value))
            for name in ("env_steps", "updates"):
                retrained[(event.iteration, f"<{name}>")] = (name, event.counters.get(name))

    with tempfile.TemporaryDirectory(prefix="qarl-bench-verify-") as scratch:
        job = GroupJob(trials, Path(scratch), stop_after=n, registry=registry)
        result = run_group(job, collect)
    if not result.ok:
        raise RuntimeError(f"training trial {trial_id} again failed:\n{result.error}")
    mismatch = next((i for i in range(n) if computed.get(i) != stored[i]), None)
    rows = [] if mismatch is not None else stored_rows_differ(curve_rows, retrained, n)
    return Verdict(trial_id, n, mismatch, rows)


def stored_rows_differ(curve_rows: list[dict], retrained: dict[tuple[int, str], tuple[str, object]],
                       n: int) -> list[str]:
    """The stored curve rows of the first ``n`` iterations that differ from the retrained ones, each
    as 'iteration I metric M: stored X, digest's Y' (the digest hashes the retrained numbers)."""
    have: dict[tuple[int, str], tuple[str, object]] = {}
    for r in curve_rows:
        if r["iteration"] >= n:
            continue
        have[(r["iteration"], r["metric"])] = (r["metric"], r["value"])
        for name in ("env_steps", "updates"):  # one copy per metric row: each must agree
            key = (r["iteration"], f"<{name}>")
            if have.get(key, (name, r[name]))[1] != r[name]:
                have[key] = (name, "several values")
            else:
                have[key] = (name, r[name])
    out = []
    for key in sorted(set(have) | set(retrained)):
        iteration = key[0]
        if key not in have:
            out.append(f"iteration {iteration} {retrained[key][0]}: not stored")
        elif key not in retrained:
            out.append(f"iteration {iteration} {have[key][0]}: stored, not in the digest")
        elif not _same(have[key][1], retrained[key][1]):
            out.append(f"iteration {iteration} {have[key][0]}: stored {have[key][1]!r}, "
                       f"digest's {retrained[key][1]!r}")
    return out


def _same(a: object, b: object) -> bool:
    if isinstance(b, float) and b != b:  # NaN: SQLite stores it as NULL
        return a is None or (isinstance(a, float) and a != a)
    return a == b
