"""Reading run stores (read only) into plain records, and score matrices over them.

Several run folders combine into one report. A trial counts only when its status is "done": a failed,
pending or interrupted trial is missing (listed in the report), never a zero score.
"""

from __future__ import annotations

import json
import sqlite3
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qarl_bench.errors import UserError
from qarl_bench.run.evaluation import KINDS
from qarl_bench.run.invocations import read as read_invocations
from qarl_bench.store import EvalRow, RunFolder, Store

# keys under which a run's meta carries its invocations (run.invocations), beside the stored meta
INVOCATIONS, TRIAL_INVOCATIONS = "invocations (recorded)", "trial invocations (recorded)"


@dataclass(frozen=True)
class TrialRecord:
    id: str
    suite: str
    profile: str
    environment: str
    algorithm: str
    curriculum: str
    seed: int
    status: str
    error: str | None
    env_steps: int | None
    updates: int | None
    wall_s: float | None  # the group's wall time, training and evaluation (older stores: training)
    run: str
    started: float | None = None  # Unix time the trial's group first started
    finished: float | None = None
    cpu_s: float | None = None  # the group's CPU seconds (None in stores older than the column)
    config: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def done(self) -> bool:
        return self.status == "done"


@dataclass(frozen=True)
class CurvePoint:
    trial_id: str
    iteration: int
    env_steps: int | None
    metric: str
    value: float


@dataclass
class ReportData:
    """Everything a report reads, sorted so that every output comes out in the same order."""

    runs: list[tuple[str, dict[str, Any]]]  # (run name, meta)
    trials: list[TrialRecord]
    evaluations: dict[str, list[EvalRow]]  # trial id -> its rows, in kind then point order
    curves: dict[str, list[CurvePoint]]  # trial id -> its points, by metric then iteration
    reference: str = "sac"
    train_wall: dict[str, float] = field(default_factory=dict)  # trial id -> last curve point's wall s
    _groups: dict[tuple[str, str], list[TrialRecord]] = field(default_factory=dict, repr=False)
    _by_kind: dict[tuple[str, str], list[EvalRow]] = field(default_factory=dict, repr=False)
    _grids: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict,
                                                                         repr=False)

    def __post_init__(self) -> None:
        groups: dict[tuple[str, str], list[TrialRecord]] = defaultdict(list)
        for t in self.trials:
            if t.done:
                groups[(t.environment, t.algorithm)].append(t)
        self._groups = dict(groups)
        by_kind: dict[tuple[str, str], list[EvalRow]] = defaultdict(list)
        for trial_id, rows in self.evaluations.items():
            for r in rows:
                by_kind[(trial_id, r.kind)].append(r)
        self._by_kind = dict(by_kind)

    # --- what there is -----------------------------------------------------------------------------
    def environments(self) -> list[str]:
        return sorted({t.environment for t in self.trials})

    def algorithms(self) -> list[str]:
        """Algorithm labels, the reference first, then by name."""
        names = sorted({t.algorithm for t in self.trials})
        return sorted(names, key=lambda n: (n != self.reference, n))

    def done(self, environment: str, algorithm: str) -> list[TrialRecord]:
        """The finished trials of one cell, by seed."""
        return self._groups.get((environment, algorithm), [])

    def missing(self) -> list[TrialRecord]:
        return [t for t in self.trials if not t.done]

    def rows(self, trial: TrialRecord, kind: str) -> list[EvalRow]:
        return self._by_kind.get((trial.id, kind), [])

    def parameters(self, environment: str, kind: str = "sweep") -> list[str]:
        """Swept parameters of an environment (sweep) or the grid's pair (grid), by name."""
        names = set()
        for algorithm in self.algorithms():
            for t in self.done(environment, algorithm):
                for r in self.rows(t, kind):
                    names.add(r.parameter_1 if kind == "sweep" else (r.parameter_1, r.parameter_2))
        return sorted(names)

    # --- per-seed scores ---------------------------------------------------------------------------
    def point_score(self, trial: TrialRecord, kind: str, point: int = 0) -> float:
        for r in self.rows(trial, kind):
            if r.point == point:
                return r.return_mean
        return np.nan

    def sweep(self, trial: TrialRecord, parameter: str) -> tuple[np.ndarray, np.ndarray]:
        """(values (n,), returns (n,)) of one trial's sweep of one parameter, by value."""
        rows = sorted((r.value_1, r.return_mean) for r in self.rows(trial, "sweep")
                      if r.parameter_1 == parameter)
        return np.array([v for v, _ in rows]), np.array([m for _, m in rows])

    def all_sweeps(self, trial: TrialRecord) -> np.ndarray:
        """Every sweep point of one trial (all parameters), shape (n_points,)."""
        return np.array([r.return_mean for r in self.rows(trial, "sweep")])

    def grid(self, trial: TrialRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(values_1 (n1,), values_2 (n2,), returns (n1, n2)) of one trial; NaN where a cell is missing."""
        if trial.id not in self._grids:
            rows = self.rows(trial, "grid")
            a = np.array([r.value_1 for r in rows], dtype=float)
            b = np.array([r.value_2 for r in rows], dtype=float)
            v1, v2 = np.unique(a), np.unique(b)
            out = np.full((len(v1), len(v2)), np.nan)
            out[np.searchsorted(v1, a), np.searchsorted(v2, b)] = [r.return_mean for r in rows]
            self._grids[trial.id] = (v1, v2, out)
        return self._grids[trial.id]

    def matrix(self, algorithm: str, environments: list[str], score) -> np.ndarray:
        """(n_seeds, n_tasks) of ``score(trial)`` over the done trials of each environment.

        Row i of column t is the i-th done trial (by seed) of that environment; shorter columns are
        padded with NaN, so a failed trial is missing rather than zero.
        """
        cols = [[score(t) for t in self.done(env, algorithm)] for env in environments]
        n = max((len(c) for c in cols), default=0)
        out = np.full((n, len(environments)), np.nan)
        for j, c in enumerate(cols):
            out[: len(c), j] = c
        return out

    def curve(self, trial: TrialRecord, metric: str) -> list[CurvePoint]:
        return [p for p in self.curves.get(trial.id, []) if p.metric == metric]

    def curve_metrics(self) -> set[str]:
        return {p.metric for points in self.curves.values() for p in points}


def _store_path(run_dir: Path) -> Path:
    path = Path(run_dir)
    if path.is_dir():
        path = RunFolder(path).store
    if not path.is_file():
        raise UserError(f"{run_dir}: no run store here (expected {path})")
    return path


def _meta_value(text: str | None) -> Any:
    try:
        return json.loads(text) if text is not None else None
    except json.JSONDecodeError:
        return text


def _run_name(run_dir: Path) -> str:
    path = Path(run_dir)
    return path.parent.name if path.is_file() else path.resolve().name


class _Cells:
    """Typed reads of one store's cells: a value of the wrong type (``trials.seed = 'x'``, a
    ``returns`` that is not a JSON list of numbers) is one line naming the file, the row and the
    column, exit 2, not an internal error."""

    def __init__(self, path: Path):
        self.path = path

    def _bad(self, table: str, row: dict[str, Any], column: str, what: str) -> UserError:
        key = (f"id {row['id']!r}" if table == "trials" else
               ", ".join(f"{k} {row.get(k)!r}" for k in ("trial_id", "kind", "point", "iteration",
                                                           "metric") if k in row))
        return UserError(f"{self.path}: table {table}, row {key}, column {column}: "
                         f"{row.get(column)!r} is not {what}")

    def integer(self, table: str, row: dict[str, Any], column: str, optional: bool = False):
        value = row.get(column)
        if value is None and optional:
            return None
        if isinstance(value, int) or (isinstance(value, float) and value.is_integer()):
            return int(value)
        raise self._bad(table, row, column, "an integer")

    def number(self, table: str, row: dict[str, Any], column: str, optional: bool = True):
        value = row.get(column)
        if value is None and optional:
            return None
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise self._bad(table, row, column, "a number")

    def numbers(self, table: str, row: dict[str, Any], column: str) -> tuple[float, ...]:
        try:
            value = json.loads(row.get(column) or "[]")
        except (TypeError, json.JSONDecodeError):
            raise self._bad(table, row, column, "a JSON list of numbers") from None
        if not isinstance(value, list) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise self._bad(table, row, column, "a JSON list of numbers")
        return tuple(float(v) for v in value)

    def text(self, table: str, row: dict[str, Any], column: str) -> str | None:
        value = row.get(column)
        if value is None or isinstance(value, str):
            return value
        raise self._bad(table, row, column, "text")


def load(run_dirs: list[Path], reference: str = "sac") -> ReportData:
    """Read every run store (read only). A trial id found in two runs is read once: the first done
    copy, else the first one."""
    if not run_dirs:
        raise UserError("no run folder given")
    runs, trials, evaluations, curves, train_wall = [], {}, {}, {}, {}
    for run_dir in run_dirs:
        path = _store_path(run_dir)
        name = _run_name(path)
        store = Store(path, readonly=True)
        try:
            meta = {r["key"]: _meta_value(r["value"]) for r in store.rows("meta")}
            t_rows, e_rows, c_rows = store.rows("trials"), store.rows("evaluations"), store.rows("curves")
            configs = {i: r.config for i, r in store.trial_records(strict=False).items()}
            # run.invocations: empty lists for a store from before invocations were recorded
            meta[INVOCATIONS], meta[TRIAL_INVOCATIONS] = read_invocations(store.db)
        except sqlite3.DatabaseError as exc:
            raise UserError(f"{path}: not a readable run store ({exc})") from exc
        finally:
            store.close()
        runs.append((name, meta))
        current = meta.get("plan_trials")
        if isinstance(current, list):  # trials of an earlier version of the suite stay stored, unreported
            keep = set(current)
            t_rows = [r for r in t_rows if r["id"] in keep]
        fresh = set()
        cell = _Cells(path)
        for r in t_rows:
            if not isinstance(r["id"], str):
                raise UserError(f"{path}: table trials, a row's id is {r['id']!r}, not text")
            rec = TrialRecord(
                id=r["id"], suite=cell.text("trials", r, "suite") or "",
                profile=cell.text("trials", r, "profile") or "",
                environment=cell.text("trials", r, "environment") or "",
                algorithm=cell.text("trials", r, "algorithm") or "",
                curriculum=cell.text("trials", r, "curriculum") or "",
                seed=cell.integer("trials", r, "seed"), status=cell.text("trials", r, "status") or "",
                error=r["error"], env_steps=cell.integer("trials", r, "env_steps", optional=True),
                updates=cell.integer("trials", r, "updates", optional=True),
                wall_s=cell.number("trials", r, "wall_s"), run=name,
                started=cell.number("trials", r, "started"),
                finished=cell.number("trials", r, "finished"),
                cpu_s=cell.number("trials", r, "cpu_s"), config=configs.get(r["id"], {}))
            known = trials.get(rec.id)
            if known is None or (not known.done and rec.done):
                trials[rec.id] = rec
                evaluations.pop(rec.id, None)  # rows of an earlier, unfinished copy
                curves.pop(rec.id, None)
                train_wall.pop(rec.id, None)
                fresh.add(rec.id)
        for r in e_rows:
            if r["trial_id"] not in fresh:
                continue
            mean, std = (cell.number("evaluations", r, c) for c in ("return_mean", "return_std"))
            evaluations.setdefault(r["trial_id"], []).append(EvalRow(
                trial_id=r["trial_id"], kind=cell.text("evaluations", r, "kind") or "",
                point=cell.integer("evaluations", r, "point"),
                parameter_1=cell.text("evaluations", r, "parameter_1"),
                value_1=cell.number("evaluations", r, "value_1"),
                parameter_2=cell.text("evaluations", r, "parameter_2"),
                value_2=cell.number("evaluations", r, "value_2"),
                returns=cell.numbers("evaluations", r, "returns"),
                return_mean=np.nan if mean is None else mean, return_std=np.nan if std is None else std,
                episodes=cell.integer("evaluations", r, "episodes", optional=True) or 0))
        for r in c_rows:
            if r["trial_id"] not in fresh:
                continue
            wall = cell.number("curves", r, "wall_s")
            if wall is not None:
                train_wall[r["trial_id"]] = max(train_wall.get(r["trial_id"], 0.0), wall)
            value = cell.number("curves", r, "value")
            if value is not None:
                curves.setdefault(r["trial_id"], []).append(CurvePoint(
                    r["trial_id"], cell.integer("curves", r, "iteration"),
                    cell.integer("curves", r, "env_steps", optional=True),
                    cell.text("curves", r, "metric") or "", value))
    order = {k: i for i, k in enumerate(KINDS)}
    for rows in evaluations.values():
        rows.sort(key=lambda r: (order.get(r.kind, len(order)), r.kind, r.point))
    for points in curves.values():
        points.sort(key=lambda p: (p.metric, p.iteration))
    ordered = sorted(trials.values(), key=lambda t: (t.environment, t.algorithm, t.seed, t.id))
    return ReportData(runs, ordered, evaluations, curves, reference, train_wall)
