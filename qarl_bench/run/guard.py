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
    path = folder / "results.sqlite"
    if not path.is_file():
        return None
    try:
        db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            meta = {k: json.loads(v) for k, v in db.execute("SELECT key, value FROM meta")}
            rows = db.execute("SELECT id, config FROM trials").fetchall()
        finally:
            db.close()
    except (sqlite3.DatabaseError, json.JSONDecodeError):
        return None
    evaluations = {}
    for trial_id, config in rows:
        try:
            evaluations[trial_id] = json.loads(config or "{}").get("evaluation_id", "")
        except (json.JSONDecodeError, AttributeError):
            evaluations[trial_id] = ""
    return meta, evaluations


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
