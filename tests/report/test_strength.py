"""The adversary's strength on the page: the bound in units of the pushed bodies' weight (from the
MuJoCo model), and a random adversary's effect where the store has such rows."""

from __future__ import annotations

import pytest

from qarl_bench.report import ReportConfig
from qarl_bench.report.context import ReportContext
from qarl_bench.report.data import ReportData, TrialRecord
from qarl_bench.report.strength import pushes, strength_table
from qarl_bench.store import EvalRow


@pytest.fixture(scope="module")
def cartpole_config():
    from qarl_bench.suite.resolve import resolve_file

    plan = resolve_file("suites/mujoco.yaml", "repro")
    trial = next(t for t in plan.trials if t.env_id == "cartpole-balance")
    return {"environment": trial.environment.model_dump(mode="json")}


def test_cartpoles_bound_is_twice_the_poles_weight(cartpole_config, registry):
    (push,) = pushes(cartpole_config, registry)
    assert (push.body, push.bound, push.axes) == ("pole_1", 2.0, ("x", "z"))
    assert push.mass == pytest.approx(0.1)  # dm_control's cartpole.xml: the pole's mass
    assert push.ratio == pytest.approx(2.0 / (0.1 * 9.81))


def _ctx(config, kinds, registry):
    trials, evaluations = [], {}
    for seed in range(3):
        tid = f"sac-{seed}"
        trials.append(TrialRecord(tid, "mujoco", "repro", "cartpole-balance", "sac", "", seed,
                                  "done", None, None, None, None, "run", config=config))
        evaluations[tid] = [EvalRow(kind, 0, None, None, None, None, (), v + seed, 0.0, 1, trial_id=tid)
                            for kind, v in {"nominal": 400.0, **kinds}.items()]
    data = ReportData([("run", {})], trials, evaluations, {})
    return ReportContext(data, ReportConfig(), None, {}, registry=registry)


def test_the_table_shows_a_random_adversary_when_the_store_has_one(cartpole_config, registry):
    table = strength_table(_ctx(cartpole_config, {"random": 290.0}, registry))
    assert table.columns[-1] == "random"
    (row,) = table.rows
    assert row[1] == "pole_1 (x/z): 2 N = 2.04 x its weight (0.1 kg)"
    assert row[2] == "401.0" and row[3] == "291.0 (290.0 to 292.0, n=3)"


def test_without_random_rows_the_bound_alone(cartpole_config, registry):
    table = strength_table(_ctx(cartpole_config, {}, registry))
    assert len(table.columns) == 3
    assert "no evaluation against a random adversary, so only the bound is shown" in table.caption


def test_a_threat_evaluation_that_names_random_in_its_parameter_is_found(cartpole_config, registry):
    ctx = _ctx(cartpole_config, {}, registry)
    for tid, rows in ctx.data.evaluations.items():
        rows.append(EvalRow("threat", 0, "random", None, None, None, (), 250.0, 0.0, 1, trial_id=tid))
    ctx.data.__post_init__()
    table = strength_table(ctx)
    assert table.columns[-1] == "threat random" and table.rows[0][3].startswith("250.0 (")
