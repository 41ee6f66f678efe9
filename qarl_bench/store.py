"""The run store: one SQLite database per run folder (WAL, every write in a transaction, one writer).

Only the driver process writes; workers send their results to it. A lock file held with ``flock``
refuses a second live run on the same folder instead of letting two writers interleave.
"""

from __future__ import annotations

import fcntl
import json
import os
import sqlite3
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from qarl_bench.errors import UserError

SCHEMA = """
CREATE TABLE IF NOT EXISTS trials (
  id TEXT PRIMARY KEY, suite TEXT, profile TEXT, environment TEXT, algorithm TEXT, curriculum TEXT,
  seed INTEGER, config TEXT, status TEXT, error TEXT, started REAL, finished REAL,
  env_steps INTEGER, updates INTEGER, wall_s REAL, cpu_s REAL);
CREATE TABLE IF NOT EXISTS curves (
  trial_id TEXT, iteration INTEGER, env_steps INTEGER, updates INTEGER, wall_s REAL, metric TEXT,
  value REAL, PRIMARY KEY (trial_id, iteration, metric));
CREATE TABLE IF NOT EXISTS evaluations (
  trial_id TEXT, kind TEXT, point INTEGER, parameter_1 TEXT, value_1 REAL, parameter_2 TEXT,
  value_2 REAL, returns TEXT, return_mean REAL, return_std REAL, episodes INTEGER,
  PRIMARY KEY (trial_id, kind, point));
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT);
CREATE TABLE IF NOT EXISTS digests (
  trial_id TEXT, iteration INTEGER, digest TEXT, PRIMARY KEY (trial_id, iteration));
"""

STATUSES = ("pending", "running", "done", "failed")
SCHEMA_COLUMNS = {
    "trials": ["id", "status", "config", "error", "env_steps", "updates", "wall_s"],
    "curves": ["trial_id", "iteration", "metric", "value", "env_steps", "updates", "wall_s"],
    "evaluations": ["trial_id", "kind", "point", "returns", "return_mean", "episodes"],
    "meta": ["key", "value"],
}


@dataclass(frozen=True)
class EvalRow:
    """One evaluation point of one seed (a row of the store's evaluations table): the episode
    returns and where in parameter space they were played.

    Played rows give the returns and leave ``return_mean``, ``return_std`` (population, 0 for one
    episode) and ``episodes`` to be computed from them; rows read from a store carry what it holds
    (and their ``trial_id``). A store rebuilt from a report's results.csv has no returns, only the
    summary (None where the CSV had none)."""

    kind: str
    point: int
    parameter_1: str | None
    value_1: float | None
    parameter_2: str | None
    value_2: float | None
    returns: tuple[float, ...]
    return_mean: float | None = None
    return_std: float | None = None
    episodes: int | None = None
    trial_id: str = ""

    def __post_init__(self) -> None:
        if self.returns:
            import numpy as np  # the store itself needs no numpy; rows that are played do

            for name, value in (("return_mean", float(np.mean(self.returns))),
                                ("return_std", float(np.std(self.returns))),
                                ("episodes", len(self.returns))):
                if getattr(self, name) is None:
                    object.__setattr__(self, name, value)


@dataclass(frozen=True)
class StoredTrial:
    """One row of the store's trials table as the run reads it: the ``config`` column is the trial's
    ``Trial.to_json()`` (``qarl_bench.suite.plan.Trial.from_json`` makes it a Trial again)."""

    id: str
    status: str
    config: dict[str, Any]

    @property
    def evaluation_id(self) -> str:
        """The digest of the evaluation settings the stored evaluations were played with."""
        return str(self.config.get("evaluation_id", ""))


class RunFolder:
    """A run folder's layout, the one place its paths are spelled (docs/ARCHITECTURE.md, "run folder"):
    ``results.sqlite`` (the store), ``manifest.json``, the run's ``.lock``, ``groups/<group id>/``
    (a trial group's ``checkpoint.pt`` and ``log.txt``) and ``trials/<trial id>/`` (its
    ``config.json``, links to its group's files and ``group.txt``, the id of its group)."""

    STORE = "results.sqlite"
    MANIFEST = "manifest.json"
    LOCK = ".lock"
    CHECKPOINT = "checkpoint.pt"
    LOG = "log.txt"
    GROUP_FILES = (CHECKPOINT, LOG)  # what a trial's folder links to in its group's

    def __init__(self, root: Path | str):
        self.root = Path(root)

    def __repr__(self) -> str:
        return f"RunFolder({str(self.root)!r})"

    @property
    def store(self) -> Path:
        return self.root / self.STORE

    @property
    def manifest(self) -> Path:
        return self.root / self.MANIFEST

    @property
    def manifest_tmp(self) -> Path:
        """Where manifest.json is written before it is renamed into place."""
        return self.manifest.with_suffix(".tmp")

    @property
    def lock_path(self) -> Path:
        return self.root / self.LOCK

    def has_store(self) -> bool:
        return self.store.is_file()

    def open_store(self, readonly: bool = False) -> Store:
        return Store(self.store, readonly=readonly)

    def lock(self) -> RunLock:
        """The run's lock (not yet held: ``with folder.lock():``)."""
        return RunLock(self.root)

    def group(self, group_id: str) -> Path:
        return self.root / "groups" / group_id

    def checkpoint(self, group_id: str) -> Path:
        return self.group(group_id) / self.CHECKPOINT

    def checkpoint_temporaries(self) -> list[Path]:
        """Checkpoints a write left half way (``checkpoint.tmp``, renamed into place when whole)."""
        return sorted(self.root.glob("groups/*/checkpoint.tmp"))

    def trial(self, trial_id: str) -> Path:
        return self.root / "trials" / trial_id

    def group_marker(self, trial_id: str) -> Path:
        return self.trial(trial_id) / "group.txt"

    def group_of(self, trial_id: str) -> str | None:
        """The id of the group that trained a trial (its ``group.txt``), or None where none did."""
        try:
            return self.group_marker(trial_id).read_text().strip() or None
        except OSError:
            return None

    def group_link(self, trial_id: str, group_id: str, name: str) -> tuple[Path, Path]:
        """(the link in the trial's folder, its relative target in the group's) for one group file."""
        return self.trial(trial_id) / name, Path("..") / ".." / "groups" / group_id / name


class RunLock:
    """An exclusive, non-blocking lock on a run folder for the lifetime of a run."""

    def __init__(self, folder: Path):
        self.path = RunFolder(folder).lock_path
        self.fd: int | None = None

    def acquire(self) -> RunLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            holder = self.path.read_text().strip() or "another process"
            raise UserError(f"{self.path.parent} is in use by a live run ({holder}); "
                            "wait for it to finish or use another --out") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {os.uname().nodename}".encode())
        self.fd = fd
        return self

    def release(self) -> None:
        if self.fd is not None:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _create_atomically(path: Path) -> None:
    """Write an empty store with all its tables beside ``path``, then link it into place, so that a
    reader never sees the file without its tables; a store that appeared meanwhile is kept."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.new")
    tmp.unlink(missing_ok=True)
    db = sqlite3.connect(tmp)
    try:
        with db:
            db.executescript(SCHEMA)
    finally:
        db.close()
    try:
        os.link(tmp, path)
    except FileExistsError:
        pass
    except OSError:  # a file system without hard links
        if not path.exists():
            os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


# Columns added after stores were written: an older store gains them (NULL: not recorded) when a run
# opens it for writing; readers treat a missing column as not recorded.
ADDED_COLUMNS = {"trials": (("cpu_s", "REAL"),)}


def _add_columns(db: sqlite3.Connection) -> None:
    for table, columns in ADDED_COLUMNS.items():
        have = {r[1] for r in db.execute(f"PRAGMA table_info({table})")}
        for name, kind in columns:
            if name not in have:
                db.execute(f"ALTER TABLE {table} ADD COLUMN {name} {kind}")


class Store:
    def __init__(self, path: Path, readonly: bool = False):
        self.path = Path(path)
        try:
            self._open(readonly)
        except sqlite3.DatabaseError as exc:  # not a database, or a damaged one (a lock is no verdict)
            if getattr(self, "db", None) is not None:
                self.db.close()
            if exc.__class__ is sqlite3.OperationalError and "not a database" not in str(exc):
                raise
            raise UserError(f"{self.path}: not a qarl-bench run store ({exc}); move it away to "
                            "start the run afresh") from None
        missing = self._missing_columns()
        if missing:
            self.db.close()
            raise UserError(f"{self.path}: not a qarl-bench run store (it lacks "
                            f"{', '.join(missing)}); move it away to start the run afresh")

    def _missing_columns(self) -> list[str]:
        missing = []
        for table, columns in SCHEMA_COLUMNS.items():
            have = {r[1] for r in self.db.execute(f"PRAGMA table_info({table})")}
            missing += [f"{table}.{c}" for c in columns if c not in have]
        return missing

    def _open(self, readonly: bool) -> None:
        if readonly:
            if not self.path.exists():
                raise UserError(f"{self.path}: no run store here")
            self.db = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True)
            self._check()
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if not self.path.exists():
                _create_atomically(self.path)
            self.db = sqlite3.connect(self.path, timeout=30)
            self._check()  # before anything is written to it
            self.db.execute("PRAGMA journal_mode=WAL")  # garbage or a damaged file fails here
            self.db.execute("PRAGMA synchronous=NORMAL")
            with self.db:
                self.db.executescript(SCHEMA)  # a store of an older version gains new tables
                _add_columns(self.db)
        self.db.row_factory = sqlite3.Row
        self.db.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()  # garbage fails here

    def _check(self) -> None:
        """A damaged store (``PRAGMA quick_check`` is not ok: a zeroed or torn page) is refused with
        one line, before anything reads from or writes to it."""
        try:
            found = [r[0] for r in self.db.execute("PRAGMA quick_check(3)")]
        except sqlite3.DatabaseError as exc:
            if "not a database" in str(exc):  # garbage: not a store at all (said by the caller)
                raise
            if exc.__class__ is sqlite3.OperationalError and "malformed" not in str(exc):
                raise  # locked or busy: no verdict on the file
            found = [str(exc)]
        if found != ["ok"]:
            self.db.close()
            what = "; ".join(" ".join(f.split()) for f in found)
            raise UserError(f"{self.path}: the run store is damaged (PRAGMA quick_check: {what}); "
                            "nothing was written to it: restore it from a copy, or move it away to "
                            "start the run afresh")

    def close(self) -> None:
        self.db.close()

    # --- meta --------------------------------------------------------------------------------------
    def set_meta(self, key: str, value: Any) -> None:
        with self.db:
            self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, json.dumps(value)))

    def meta(self, key: str, default: Any = None) -> Any:
        row = self.db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return default if row is None else json.loads(row[0])

    # --- trials ------------------------------------------------------------------------------------
    def add_trials(self, trials: Iterable[Any]) -> None:
        """Register planned trials; existing ones (same id) keep their status and results."""
        with self.db:
            for t in trials:
                self.db.execute(
                    "INSERT OR IGNORE INTO trials (id, suite, profile, environment, algorithm,"
                    " curriculum, seed, config, status) VALUES (?, ?, ?, ?, ?, ?, ?, ?, 'pending')",
                    (t.id, t.suite, t.profile, t.env_id, t.algorithm_label, t.curriculum_label,
                     t.seed, json.dumps(t.to_json(), sort_keys=True)),
                )

    def update_config(self, trial: Any) -> None:
        """Store a trial's configuration again (its evaluation settings changed; its id did not)."""
        with self.db:
            self.db.execute("UPDATE trials SET config=? WHERE id=?",
                            (json.dumps(trial.to_json(), sort_keys=True), trial.id))

    def trial_records(self, status: str | None = None, strict: bool = True) -> dict[str, StoredTrial]:
        """Every stored trial (or those of one status), id -> its record with the ``config`` column
        read; a config that is not a JSON object is one line naming the store and the trial (not
        ``strict``: an empty config)."""
        rows = self.db.execute("SELECT id, status, config FROM trials").fetchall()
        out = {}
        for trial_id, found, text in rows:
            if status is not None and found != status:
                continue
            try:
                config = json.loads(text) if text else {}
            except (TypeError, json.JSONDecodeError):
                config = None
            if not isinstance(config, dict) and not strict:
                config = {}
            if not isinstance(config, dict):
                raise UserError(f"{self.path}: table trials, row id {trial_id!r}, column config: "
                                "not a JSON object; restore the store from a copy")
            out[trial_id] = StoredTrial(trial_id, found, config)
        return out

    def status(self, trial_id: str) -> str | None:
        row = self.db.execute("SELECT status FROM trials WHERE id = ?", (trial_id,)).fetchone()
        return None if row is None else row[0]

    def statuses(self) -> dict[str, str]:
        return {r[0]: r[1] for r in self.db.execute("SELECT id, status FROM trials")}

    def mark_running(self, trial_ids: Iterable[str]) -> None:
        with self.db:
            for tid in trial_ids:
                self.db.execute("UPDATE trials SET status='running', error=NULL WHERE id=?", (tid,))

    def mark_started(self, trial_ids: Iterable[str]) -> None:
        """When a worker begins the trials' group (queued groups wait; a resume keeps the first)."""
        with self.db:
            for tid in trial_ids:
                self.db.execute("UPDATE trials SET started=COALESCE(started, ?) WHERE id=?",
                                (time.time(), tid))

    def finish(self, trial_id: str, ok: bool, error: str | None, counters: dict[str, Any]) -> None:
        with self.db:
            self.db.execute(
                "UPDATE trials SET status=?, error=?, finished=?, env_steps=?, updates=?, wall_s=?,"
                " cpu_s=? WHERE id=?",
                ("done" if ok else "failed", error, time.time(), counters.get("env_steps"),
                 counters.get("updates"), counters.get("wall_s"), counters.get("cpu_s"), trial_id))

    def reset_interrupted(self) -> int:
        """Trials left 'running' by a run that died are pending again (they resume from checkpoints)."""
        with self.db:
            return self.db.execute(
                "UPDATE trials SET status='pending' WHERE status='running'").rowcount

    # --- results -----------------------------------------------------------------------------------
    def add_curve(self, trial_id: str, iteration: int, counters: dict[str, Any],
                  metrics: dict[str, float]) -> None:
        with self.db:
            self.db.executemany(
                "INSERT OR REPLACE INTO curves VALUES (?, ?, ?, ?, ?, ?, ?)",
                [(trial_id, iteration, counters.get("env_steps"), counters.get("updates"),
                  counters.get("wall_s"), k, float(v)) for k, v in sorted(metrics.items())])

    def truncate_curve(self, trial_id: str, after_iteration: int) -> None:
        """Drop curve points past a checkpoint (they are recomputed identically on resume)."""
        with self.db:
            for table in ("curves", "digests"):
                self.db.execute(f"DELETE FROM {table} WHERE trial_id=? AND iteration>?",
                                (trial_id, after_iteration))

    def add_digest(self, trial_id: str, iteration: int, digest: str) -> None:
        with self.db:
            self.db.execute("INSERT OR REPLACE INTO digests VALUES (?, ?, ?)",
                            (trial_id, iteration, digest))

    def digests(self, trial_id: str) -> dict[int, str]:
        """Per iteration, the hash of a trial's trajectory (and at checkpoints its state): verify's."""
        try:
            rows = self.db.execute("SELECT iteration, digest FROM digests WHERE trial_id=?", (trial_id,))
        except sqlite3.OperationalError:  # a store of a version before digests, opened read only
            return {}
        return {r[0]: r[1] for r in rows}

    def add_evaluation(self, trial_id: str, row: EvalRow) -> None:
        returns = [float(r) for r in row.returns]
        with self.db:
            self.db.execute(
                "INSERT OR REPLACE INTO evaluations VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (trial_id, row.kind, row.point, row.parameter_1, row.value_1, row.parameter_2,
                 row.value_2, json.dumps(returns), row.return_mean, row.return_std, row.episodes))

    def curve_iterations(self, trial_id: str) -> set[int]:
        rows = self.db.execute("SELECT DISTINCT iteration FROM curves WHERE trial_id=?", (trial_id,))
        return {r[0] for r in rows}

    def evaluated_points(self, trial_id: str) -> set[tuple[str, int]]:
        rows = self.db.execute("SELECT kind, point FROM evaluations WHERE trial_id=?", (trial_id,))
        return {(r[0], r[1]) for r in rows}

    def clear_evaluations(self, trial_id: str) -> None:
        with self.db:
            self.db.execute("DELETE FROM evaluations WHERE trial_id=?", (trial_id,))

    def rows(self, table: str) -> list[dict[str, Any]]:
        assert table in ("trials", "curves", "evaluations", "meta", "digests")
        return [dict(r) for r in self.db.execute(f"SELECT * FROM {table}")]
