"""Every invocation on a run folder is recorded, with which one trained and which evaluated each
trial; a store written before these tables reads as 'not recorded' and gains them untouched."""

from __future__ import annotations

import sqlite3

from qarl_bench.run.driver import run_plan
from qarl_bench.run.invocations import read
from qarl_bench.suite.resolve import resolve_file

from .test_run import suite


def _read(run):
    db = sqlite3.connect(run / "results.sqlite")
    try:
        return read(db)
    finally:
        db.close()


def test_train_then_reevaluate_then_nothing(tmp_path):
    s = suite(tmp_path, seeds=1)
    run = tmp_path / "run"
    assert run_plan(resolve_file(s), run, executor="inline", live=False).exit_code == 0
    s.write_text(s.read_text().replace("episodes: 1,", "episodes: 3,"))  # re-evaluates only
    assert run_plan(resolve_file(s), run, executor="inline", live=False).executed == 1
    assert run_plan(resolve_file(s), run, executor="inline", live=False).executed == 0
    invocations, roles = _read(run)
    assert [(i["id"], i["executed"], i["outcome"]) for i in invocations] == [
        (1, 1, "finished"), (2, 1, "finished"), (3, 0, "finished")]
    first = invocations[0]
    assert first["argv"] and first["versions"]["mujoco"] and first["started"] <= first["finished"]
    assert "instruction_set" in first["host"]
    ((trial, found),) = roles.items()
    assert found == {"trained": [1], "evaluated": [1, 2]}


def test_a_store_from_before_invocations_reads_empty_and_keeps_its_rows(tmp_path):
    s = suite(tmp_path, seeds=1)
    run = tmp_path / "run"
    run_plan(resolve_file(s), run, executor="inline", live=False)
    db = sqlite3.connect(run / "results.sqlite")
    with db:
        db.execute("DROP TABLE invocations")
        db.execute("DROP TABLE trial_invocations")
    before = db.execute("SELECT * FROM evaluations ORDER BY trial_id, kind, point").fetchall()
    db.close()
    assert _read(run) == ([], {})
    assert run_plan(resolve_file(s), run, executor="inline", live=False).executed == 0
    invocations, roles = _read(run)
    assert [i["id"] for i in invocations] == [1] and roles == {}  # nothing ran: no trial touched
    db = sqlite3.connect(run / "results.sqlite")
    assert db.execute("SELECT * FROM evaluations ORDER BY trial_id, kind, point").fetchall() == before
    db.close()


def test_the_report_setup_shows_them(tmp_path):
    from qarl_bench.builtins import metrics, reporters
    from qarl_bench.registry import Registry
    from qarl_bench.report import ReportConfig, write_report

    registry = Registry()
    metrics.register_metrics(registry=registry.registrar("tests"))
    reporters.register_reporters(registry=registry.registrar("tests"))

    s = suite(tmp_path, seeds=1)
    run = tmp_path / "run"
    run_plan(resolve_file(s), run, executor="inline", live=False)
    s.write_text(s.read_text().replace("episodes: 1,", "episodes: 3,"))
    run_plan(resolve_file(s), run, executor="inline", live=False)
    out = tmp_path / "report"
    write_report([run], out, ReportConfig(bootstrap=10, formats=("markdown",)), registry=registry)
    md = (out / "index.md").read_text()
    setup = md[md.index("## Setup"):md.index("## Overview")]
    assert "**Invocations of run run.**" in setup
    assert setup.count("| finished |") == 2
    assert "| cartpole-swingup | random | 1: seed 0 | 1: seed 0; 2: seed 0 |" in setup
