"""The run protocol of ``qarl_bench.api``: events that pickle, an executor written as docs/plugins.md
shows it that stores what ``inline`` stores, the older two-argument executors still run, and the host's
executors take their types from the api."""

from __future__ import annotations

import ast
import dataclasses
import pickle
import re
import sqlite3
import types
from pathlib import Path

import pytest

from qarl_bench import api
from qarl_bench.api import RunOptions
from qarl_bench.run.driver import run_plan
from qarl_bench.suite.resolve import resolve_file

from .test_run import suite

ROOT = Path(__file__).parents[2]
RUN_BLOCK = re.compile(r"<!-- run -->\n```python\n(?P<body>.*?)^```$", re.S | re.M)
STORED = {
    "curves": "SELECT trial_id, iteration, metric, value, env_steps, updates FROM curves ORDER BY 1, 2, 3",
    "evaluations": "SELECT trial_id, kind, point, returns FROM evaluations ORDER BY 1, 2, 3",
    "digests": "SELECT trial_id, iteration, digest FROM digests ORDER BY 1, 2",
    "trials": "SELECT id, status, env_steps, updates FROM trials ORDER BY 1",
}


def stored(run: Path) -> dict[str, list]:
    db = sqlite3.connect(run / "results.sqlite")
    try:
        return {table: db.execute(sql).fetchall() for table, sql in STORED.items()}
    finally:
        db.close()


def test_every_event_is_frozen_and_pickles():
    from qarl_bench.run.evaluation import EvalRow

    row = EvalRow("sweep", 3, "pole_mass", 0.5, None, None, (1.5, 2.0))
    events = [api.CurveEvent("t", 2, {"env_steps": 90, "wall_s": 0.5}, {"return/nominal": 1.25}),
              api.DigestEvent("t", 2, "0123456789abcdef"), api.TruncateEvent("t", 1),
              api.EvalEvent("t", row), api.ProgressEvent("g", "train", iteration=3, iterations=4),
              api.LogEvent("g", "the worker process was killed by SIGKILL; retrying")]
    assert {type(e) for e in events} == set(api.Event.__args__)
    assert set(api.STORED_EVENTS) == {api.CurveEvent, api.DigestEvent, api.TruncateEvent, api.EvalEvent}
    for event in events:
        assert pickle.loads(pickle.dumps(event)) == event
        with pytest.raises(dataclasses.FrozenInstanceError):
            event.trial_id = "other"  # type: ignore[misc]


def documented_executor() -> types.ModuleType:
    """The executor block of docs/plugins.md, as a module of its own."""
    text = (ROOT / "docs" / "plugins.md").read_text()
    (code,) = [m["body"] for m in RUN_BLOCK.finditer(text) if "class SequentialExecutor" in m["body"]]
    module = types.ModuleType("doc_executor")
    exec(compile(code, "docs/plugins.md:executor", "exec"), module.__dict__)
    return module


def test_the_documented_executor_stores_what_inline_stores(tmp_path):
    from qarl_bench.registry import build_registry

    registry = build_registry()
    documented_executor().register_executors(registry.registrar("docs/plugins.md"))
    plan = resolve_file(suite(tmp_path, iterations=2, horizon=30, seeds=2), registry=registry)
    ours, inline = tmp_path / "sequential", tmp_path / "inline"
    summary = run_plan(plan, ours, executor="sequential", live=False, registry=registry)
    assert (summary.exit_code, summary.executed, summary.done) == (0, 2, 2)
    assert run_plan(plan, inline, RunOptions(executor="inline", live=False),
                    registry=registry).exit_code == 0
    got = stored(ours)
    assert got["curves"] and got["evaluations"] and len(got["digests"]) == 4
    assert got == stored(inline)
    again = run_plan(plan, ours, RunOptions(executor="sequential", live=False), registry=registry)
    assert (again.executed, again.skipped) == (0, 2)


def test_an_executor_of_the_older_two_argument_contract_still_runs(tmp_path):
    from qarl_bench.registry import build_registry

    class TwoArguments:
        def __init__(self, jobs: int):
            pass

        def run(self, jobs, on_event):
            from qarl_bench.run.worker import run_group

            for job in jobs:
                yield job, run_group(job, on_event)

        def stop(self) -> None:
            pass

    registry = build_registry()
    registry.add("executor", api.ExecutorComponent("two-arguments", "a test executor", TwoArguments))
    plan = resolve_file(suite(tmp_path, iterations=2, horizon=30, seeds=1), registry=registry)
    run = tmp_path / "run"
    assert run_plan(plan, run, executor="two-arguments", live=False, registry=registry).done == 1
    assert stored(run)["trials"][0][1] == "done" and stored(run)["evaluations"]


def test_run_options_change_by_keyword_and_refuse_unknown_ones(tmp_path):
    plan = resolve_file(suite(tmp_path, seeds=1))
    with pytest.raises(TypeError, match="jbos"):
        run_plan(plan, tmp_path / "run", RunOptions(executor="inline"), jbos=2)
    assert not (tmp_path / "run").exists()  # refused before anything was written


@pytest.mark.parametrize("module", ["executor", "ray_executor"])
def test_the_host_executors_take_their_types_from_the_api(module):
    tree = ast.parse((ROOT / "qarl_bench" / "run" / f"{module}.py").read_text())
    imported = {a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            imported |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    assert "qarl_bench.api" in imported
    assert "qarl_bench.run.worker" not in imported, "an executor is handed its work by the driver"
