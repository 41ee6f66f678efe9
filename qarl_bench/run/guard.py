"""What ``run`` checks before it trains anything: what the plan will cost, and whether another run
folder already holds the same study.

The cost is ``plan``'s estimate (``qarl_bench.run.cost``: this host's calibration, each group at its
width); without a calibration, the rough fixed rates of ``cost.rough``. It decides only whether to
ask before a run of days, never anything a trial computes.
"""

from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from qarl_bench.errors import UserError
from qarl_bench.store import RunFolder

CONFIRM_ABOVE_CPU_HOURS = 24.0


def cost_words(cpu_s: float, cal: Any) -> str:
    hours = cpu_s / 3600
    amount = f"{hours:,.1f} CPU-hours" if hours < 48 else f"{hours / 24:,.0f} CPU-days"
    return f"about {amount} ({cal.load_words()})"


@dataclass(frozen=True)
class Sibling:
    folder: Path
    profile: str
    shared: int  # trials of this plan that the folder holds
    same_study: bool  # the folder's current plan is exactly these trials, evaluated the same way


def _stored(folder: Path) -> tuple[dict[str, Any], dict[str, str]] | None:
    """(meta, trial id -> evaluation id) of a run folder's store, read only; None if unreadable."""
    run = RunFolder(folder)
    if not run.has_store():
        return None
    try:
        store = run.open_store(readonly=True)
    except (UserError, sqlite3.DatabaseError):
        return None
    try:
        meta = {key: store.meta(key) for key in ("plan_trials", "profile")}
        records = store.trial_records(strict=False)
    except (sqlite3.DatabaseError, json.JSONDecodeError):
        return None
    finally:
        store.close()
    return meta, {trial_id: r.evaluation_id for trial_id, r in records.items()}


def siblings(plan: Any, target: Path) -> list[Sibling]:
    """Other run folders of the same suite beside ``target`` that hold any of the plan's trials."""
    root = target.parent
    if not root.is_dir():
        return []
    ours = {t.id: t.evaluation_id for t in plan.trials}
    out = []
    for folder in sorted(root.glob(f"{plan.suite}-*")):
        if folder.resolve() == target.resolve() or not folder.is_dir():
            continue
        stored = _stored(folder)
        if stored is None:
            continue
        meta, evaluations = stored
        shared = [i for i in ours if i in evaluations]
        if not shared:
            continue
        current = meta.get("plan_trials")
        same = (isinstance(current, list) and set(current) == set(ours)
                and all(evaluations[i] == ours[i] for i in ours))
        out.append(Sibling(folder, str(meta.get("profile", "?")), len(shared), same))
    return out
