"""What a run does with files it cannot trust or cannot write: a crafted checkpoint is refused with
nothing in it run, a garbage store is a clean error, a full disk is one line and exit 1."""

from __future__ import annotations

import errno
import os
import sqlite3
import textwrap
from pathlib import Path

import pytest

from qarl_bench import cli
from qarl_bench.errors import StorageError, UserError
from qarl_bench.run.driver import run_plan
from qarl_bench.store import Store
from qarl_bench.suite.resolve import resolve_file


def suite(tmp_path: Path, iterations: int = 2) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(f"""
        name: s
        seeds: 1
        budget: {{iterations: {iterations}, episodes_per_phase: 1, horizon: 20, checkpoint_every: 1}}
        environments: [cartpole-swingup]
        algorithms: [random]
        evaluation: {{episodes: 1, sweeps: false, grid: false, curve_episodes: 1}}
    """))
    return path


def rows(run: Path, sql: str):
    db = sqlite3.connect(run / "results.sqlite")
    try:
        return db.execute(sql).fetchall()
    finally:
        db.close()


class Payload:
    """Pickles to a call of os.system: what a hostile checkpoint.pt would hold."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_crafted_checkpoint_is_refused_and_nothing_in_it_runs(tmp_path):
    import torch

    s = suite(tmp_path)
    run = tmp_path / "run"
    assert run_plan(resolve_file(s), run, executor="inline", live=False).exit_code == 0
    checkpoint = next((run / "groups").iterdir()) / "checkpoint.pt"
    marker = tmp_path / "executed"
    torch.save({"agent": Payload(marker), "iteration": 0, "wall_s": 0.0}, checkpoint)
    with sqlite3.connect(run / "results.sqlite") as db:  # make it resume from that checkpoint
        db.execute("UPDATE trials SET status='pending'")
    summary = run_plan(resolve_file(s), run, executor="inline", live=False)
    assert summary.exit_code == 1
    assert not marker.exists()
    (error,), = rows(run, "SELECT error FROM trials")
    assert "is not a checkpoint that can be trusted" in error and "posix.system" in error


def test_checkpoints_load_without_unpickling_code(tmp_path):
    import torch

    s = suite(tmp_path, iterations=1)
    run = tmp_path / "run"
    assert run_plan(resolve_file(s), run, executor="inline", live=False).exit_code == 0
    checkpoint = next((run / "groups").iterdir()) / "checkpoint.pt"
    state = torch.load(checkpoint, weights_only=True)
    assert state["iteration"] == 0 and [event[0] for event in state["rows"]] == ["curve", "digest"]


@pytest.mark.parametrize("content", [b"garbage" * 100, b""])
def test_a_garbage_store_is_a_clean_error(tmp_path, content):
    run = tmp_path / "run"
    run.mkdir()
    (run / "results.sqlite").write_bytes(content)
    if content:
        with pytest.raises(UserError, match="not a qarl-bench run store"):
            Store(run / "results.sqlite")
        code = cli.main(["run", str(suite(tmp_path)), "--out", str(run), "--executor", "inline"])
        assert code == 2
    else:  # an empty file is an empty SQLite database: it gains the tables
        Store(run / "results.sqlite").close()


def test_a_store_of_another_program_is_a_clean_error(tmp_path):
    path = tmp_path / "results.sqlite"
    with sqlite3.connect(path) as db:
        db.execute("CREATE TABLE trials (name TEXT)")
    with pytest.raises(UserError, match="lacks trials.id"):
        Store(path)


def test_a_full_disk_is_one_line_exit_1_and_leaves_the_store_intact(tmp_path, monkeypatch, capsys):
    import torch

    s = suite(tmp_path, iterations=3)
    run = tmp_path / "run"
    real_save, saves = torch.save, []

    def save(obj, f, *args, **kwargs):
        saves.append(f)
        if len(saves) == 2:  # the second checkpoint: half written, then the disk is full
            f.write(b"half a checkpoint")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_save(obj, f, *args, **kwargs)

    monkeypatch.setattr(torch, "save", save)
    code = cli.main(["run", str(s), "--out", str(run), "--executor", "inline", "--plain"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1
    assert err[-1].startswith(f"qarl-bench: cannot write to {run}/groups/")
    assert "No space left on device" in err[-1] and "MiB free" in err[-1]
    assert "Traceback" not in "\n".join(err)
    assert not list(run.rglob("*.tmp"))
    assert rows(run, "PRAGMA integrity_check") == [("ok",)]
    assert rows(run, "SELECT status FROM trials") != [("failed",)]
    monkeypatch.setattr(torch, "save", real_save)
    assert cli.main(["run", str(s), "--out", str(run), "--executor", "inline", "--plain"]) == 0
    assert rows(run, "SELECT COUNT(DISTINCT iteration) FROM curves") == [(3,)]


def test_a_store_that_cannot_be_written_is_one_line_exit_1(tmp_path, monkeypatch, capsys):
    s = suite(tmp_path)
    run = tmp_path / "run"
    real = Store.add_curve

    def full(self, *args):
        raise sqlite3.OperationalError("database or disk is full")

    monkeypatch.setattr(Store, "add_curve", full)
    code = cli.main(["run", str(s), "--out", str(run), "--executor", "inline", "--plain"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and err[-1].startswith(f"qarl-bench: cannot write to {run}: database or disk")
    monkeypatch.setattr(Store, "add_curve", real)
    assert cli.main(["run", str(s), "--out", str(run), "--executor", "inline", "--plain"]) == 0


def test_storage_error_message_names_folder_and_free_space(tmp_path):
    message = str(StorageError.writing(tmp_path, OSError(errno.EROFS, os.strerror(errno.EROFS))))
    assert str(tmp_path) in message and "Read-only file system" in message and "MiB free" in message


def test_a_damaged_store_is_refused_in_one_line_and_not_written(tmp_path, capsys):
    import hashlib

    s = suite(tmp_path)
    run = tmp_path / "run"
    assert run_plan(resolve_file(s), run, executor="inline", live=False).exit_code == 0
    trial = rows(run, "SELECT id FROM trials")[0][0]
    path = run / "results.sqlite"
    (page,), = rows(run, "PRAGMA page_size")
    data = bytearray(path.read_bytes())
    data[-page:] = bytes(page)  # the last page zeroed, as a torn write might leave it
    path.write_bytes(bytes(data))
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    capsys.readouterr()
    for argv in (["run", str(s), "--out", str(run), "--executor", "inline", "--plain"],
                 ["verify", str(run), "--trial", trial, "--iterations", "1"],
                 ["report", str(run), "--out", str(tmp_path / "report")]):
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "the run store is damaged (PRAGMA quick_check:" in err[0], argv
        assert hashlib.sha256(path.read_bytes()).hexdigest() == before, argv


def test_another_groups_checkpoint_is_refused_in_one_line(tmp_path):
    import shutil

    s = suite(tmp_path)
    s.write_text(s.read_text().replace("seeds: 1", "seeds: 2\nseed_batch: 1"))
    run = tmp_path / "run"
    assert run_plan(resolve_file(s), run, executor="inline", live=False).exit_code == 0
    (theirs, ours) = sorted((run / "groups").iterdir())
    shutil.copyfile(theirs / "checkpoint.pt", ours / "checkpoint.pt")
    victim = next(t.name for t in (run / "trials").iterdir()
                  if (t / "group.txt").read_text().strip() == ours.name)
    with sqlite3.connect(run / "results.sqlite") as db:
        db.execute("UPDATE trials SET status='pending' WHERE id=?", (victim,))
    summary = run_plan(resolve_file(s), run, executor="inline", live=False)
    assert summary.exit_code == 1 and summary.failed == 1
    (error,), = rows(run, f"SELECT error FROM trials WHERE id='{victim}'")
    assert error.startswith(f"{ours / 'checkpoint.pt'} is the checkpoint of group {theirs.name}, "
                            f"not of this group ({ours.name})"), error
    assert "\n" not in error and "Traceback" not in error
