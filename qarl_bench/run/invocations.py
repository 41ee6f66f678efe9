"""Every `run` invocation on a run folder, and which invocation trained and which evaluated each trial.

manifest.json describes the latest invocation only (its commit, argv, versions); a run resumed or
re-run by other code, or found complete by a second command, needs more than that to say which code
produced its numbers. Two tables of the run store, added beside the others (a store written before
them gains them, empty, when a run opens it; nothing else changes):

- ``invocations``: one row per invocation: its start and end (UTC), the commit (``-dirty`` for
  changed code), argv, package versions, host, the instruction set, how many trials it executed
  and how it ended (``finished``, ``interrupted``, ``failed``; NULL: killed before it could say).
- ``trial_invocations``: (trial, invocation, role) for role ``trained`` (the invocation trained at
  least one iteration of the trial: a resumed trial has several) and ``evaluated`` (it stored
  evaluation rows of the trial).
"""

from __future__ import annotations

import json
import sqlite3
import time
from typing import Any

SCHEMA = """
CREATE TABLE IF NOT EXISTS invocations (
  id INTEGER PRIMARY KEY, started TEXT, finished TEXT, git_commit TEXT, argv TEXT, versions TEXT,
  host TEXT, executed INTEGER, outcome TEXT);
CREATE TABLE IF NOT EXISTS trial_invocations (
  trial_id TEXT, invocation INTEGER, role TEXT, PRIMARY KEY (trial_id, invocation, role));
"""

ROLES = ("trained", "evaluated")


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


class Invocation:
    """The current invocation's record; ``touch`` writes a (trial, role) pair once."""

    def __init__(self, db: sqlite3.Connection, manifest: dict[str, Any]):
        self.db = db
        host = dict(manifest.get("host") or {})
        argv = host.pop("argv", None)
        with db:
            db.executescript(SCHEMA)
            self.id = db.execute(
                "INSERT INTO invocations (started, git_commit, argv, versions, host) "
                "VALUES (?, ?, ?, ?, ?)",
                (_now(), manifest.get("git_commit"), json.dumps(argv),
                 json.dumps(manifest.get("versions")), json.dumps(host, sort_keys=True))).lastrowid
        self._seen: set[tuple[str, str]] = set()

    def touch(self, trial_id: str, role: str) -> None:
        if (trial_id, role) in self._seen:
            return
        with self.db:
            self.db.execute("INSERT OR IGNORE INTO trial_invocations VALUES (?, ?, ?)",
                            (trial_id, self.id, role))
        self._seen.add((trial_id, role))

    def end(self, executed: int, outcome: str) -> None:
        with self.db:
            self.db.execute("UPDATE invocations SET finished=?, executed=?, outcome=? WHERE id=?",
                            (_now(), executed, outcome, self.id))


def read(db: sqlite3.Connection) -> tuple[list[dict[str, Any]], dict[str, dict[str, list[int]]]]:
    """(invocations by id, {trial id: {role: [invocation ids]}}); empty for a store from before
    invocations were recorded."""
    names = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    if not {"invocations", "trial_invocations"} <= names:
        return [], {}
    invocations = []
    for row in db.execute("SELECT id, started, finished, git_commit, argv, versions, host, "
                          "executed, outcome FROM invocations ORDER BY id"):
        values = list(row)
        for i in (4, 5, 6):
            try:
                values[i] = json.loads(values[i]) if values[i] else None
            except json.JSONDecodeError:
                values[i] = None
        invocations.append(dict(zip(("id", "started", "finished", "git_commit", "argv",
                                     "versions", "host", "executed", "outcome"), values,
                                    strict=True)))
    roles: dict[str, dict[str, list[int]]] = {}
    for trial_id, invocation, role in db.execute(
            "SELECT trial_id, invocation, role FROM trial_invocations ORDER BY invocation"):
        roles.setdefault(trial_id, {}).setdefault(role, []).append(int(invocation))
    return invocations, roles
