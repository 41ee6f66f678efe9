"""Seeds needed by resampling: the simulated power of the rank test against its analytic value, the
seed count it picks, and the plan's price said or its absence explained."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from qarl_bench.registry import Registry
from qarl_bench.report import ReportConfig
from qarl_bench.report import aggregate as agg
from qarl_bench.report.context import ReportContext
from qarl_bench.report.data import CurvePoint, ReportData, TrialRecord
from qarl_bench.report.power import section
from qarl_bench.store import EvalRow


@pytest.mark.parametrize("n", [10, 20])
def test_power_of_a_normal_shift_matches_the_analytic_value(n):
    rng = np.random.default_rng(5)
    d = 0.8
    x, y = rng.normal(d, 1, 3000)[:, None], rng.normal(0, 1, 3000)[:, None]
    h = 1.06 * 3000 ** -0.2  # the smoothing's bandwidth in units of sd: it widens the spread
    p = norm.cdf(d / np.sqrt(2 * (1 + h * h)))  # P(X > Y) of the smoothed draws
    sigma = np.sqrt((2 * n + 1) / (12 * n * n))  # sd of P(X > Y) under the null
    analytic = norm.cdf((p - 0.5) / sigma - norm.ppf(0.975))
    assert agg.rank_power(x, y, n, sims=3000, rng=np.random.default_rng(1)) == \
        pytest.approx(analytic, abs=0.05)


def test_no_difference_rejects_at_the_level_and_needs_more_than_any_count():
    rng = np.random.default_rng(2)
    x, y = rng.normal(0, 1, 2000)[:, None], rng.normal(0, 1, 2000)[:, None]
    assert agg.rank_power(x, y, 20, sims=4000, rng=np.random.default_rng(3)) == \
        pytest.approx(0.05, abs=0.015)
    found = agg.seeds_needed(x, y, sims=500, counts=(4, 10, 20))
    assert found.seeds is None and found.power < 0.2


def test_separated_seeds_are_told_apart_with_four():
    x = np.array([[120.0], [130.0], [140.0], [150.0]])
    y = np.array([[330.0], [340.0], [350.0], [360.0]])
    found = agg.seeds_needed(x, y)
    assert found.seeds == 4 and found.effect == pytest.approx(-210 / np.std([0, 10, 20, 30], ddof=1))


def _ctx(curve_slope: float):
    trials, evaluations, curves = [], {}, {}
    for alg, base in (("sac", 300.0), ("qarl", 250.0)):
        for seed in range(4):
            tid = f"{alg}-{seed}"
            trials.append(TrialRecord(tid, "mujoco", "repro", "cartpole-balance", alg, "", seed,
                                      "done", None, None, None, None, "run"))
            evaluations[tid] = [EvalRow("nominal", 0, None, None, None, None, (),
                                        base + 20.0 * seed, 0.0, 1, trial_id=tid)]
            curves[tid] = [CurvePoint(tid, it, None, "return/nominal", 10.0 + curve_slope * it)
                           for it in range(9)]
    manifest = {"suite_file": "nowhere.yaml", "profile": "repro"}
    data = ReportData([("run", {"manifest": manifest})], trials, evaluations, curves)
    return ReportContext(data, ReportConfig(), None, {}, registry=Registry())  # the suite is not here


def test_the_section_prices_or_says_why_not_and_reads_the_curves():
    s = section(_ctx(curve_slope=5.0))
    (row,) = s.tables[0].rows
    assert row[:2] == ("qarl vs sac", "nominal")
    assert row[5] == "not priced: the suite file nowhere.yaml is not here"
    assert "still rising over the last 3 of its 9 iterations (+5 per iteration" in s.text[0]
    assert "needs more than 9 iterations" in s.text[0]
    assert "flat or falling" in section(_ctx(curve_slope=0.0)).text[0]


def test_a_self_paced_teachers_pace_gives_the_iterations_to_its_target():
    from qarl_bench.report.power import teacher_steps

    params = {"initial_shape": 50.0, "target_shape": 1.0, "rate": 1000.0, "epsilon": 0.5,
              "target_kl": 0.01, "xi": 10.0, "buffer_size": 30}
    assert teacher_steps(50.0, params) == 13  # 50, 43.3, 37.1, 31.4, 26.1, ..., 1.9, 1
    assert teacher_steps(1.0, params) == 0
    ctx = _ctx(curve_slope=5.0)
    data = ctx.data
    for i, t in enumerate(list(data.trials)):
        if t.algorithm != "qarl":
            continue
        data.trials[i] = TrialRecord(**{**t.__dict__, "config": {"curriculum_params": params}})
        data.curves[t.id] += [CurvePoint(t.id, it, None, "curriculum/accepted", float(it // 3))
                              for it in range(12)]
        data.curves[t.id] += [CurvePoint(t.id, 11, None, "curriculum/mean", 26.13 / 1000)]
    data.__post_init__()
    text = " ".join(section(ctx).text)
    assert ("the self-paced teacher took 4 of the 13 trust-region steps from its initial to its "
            "target distribution in 12 iterations (mean over 4 seeds); at that pace it reaches the "
            "target after about 39 iterations") in text
