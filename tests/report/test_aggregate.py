"""Aggregate statistics on matrices small enough to compute by hand."""

from __future__ import annotations

import numpy as np
import pytest

from qarl_bench.registry import Registry
from qarl_bench.report import aggregate as agg

nan = np.nan


def test_point_metrics_by_hand():
    x = np.array([1.0, 2.0, 3.0, 4.0, 100.0, 7.0, 8.0, 9.0])
    assert agg.mean(x) == pytest.approx(134 / 8)
    assert agg.median(x) == pytest.approx(5.5)
    # 8 values: trim 2 from each end -> mean of 3, 4, 7, 8
    assert agg.iqm(x) == pytest.approx(5.5)
    assert agg.iqm(np.array([1.0, 2.0, 30.0])) == pytest.approx(11.0)  # < 4 values: plain mean
    assert isinstance(agg.iqm(x), float) and isinstance(agg.mean(x), float)


def test_missing_scores_are_left_out_not_zero():
    x = np.array([[2.0, 4.0, nan, 6.0], [nan, nan, nan, nan]])
    np.testing.assert_allclose(agg.mean(x), [4.0, nan])
    np.testing.assert_allclose(agg.median(x), [4.0, nan])
    np.testing.assert_allclose(agg.iqm(x), [4.0, nan])


def test_metrics_reduce_the_last_axis():
    x = np.arange(24.0).reshape(2, 3, 4)
    assert agg.iqm(x).shape == agg.mean(x).shape == agg.median(x).shape == (2, 3)
    np.testing.assert_allclose(agg.iqm(x), x[..., 1:3].mean(axis=-1))


def test_interval_pools_tasks_and_ignores_missing():
    scores = np.array([[1.0, 10.0], [2.0, nan], [3.0, 30.0]])
    iv = agg.interval(scores, agg.mean, reps=200)
    assert iv.estimate == pytest.approx((1 + 2 + 3 + 10 + 30) / 5)
    assert (iv.n, iv.n_tasks) == (5, 2)
    assert iv.low <= iv.estimate <= iv.high


def test_bootstrap_is_stratified_by_task():
    # Every replicate draws 2 scores from task 0 (all 0) and 2 from task 1 (all 10): the pooled mean
    # is exactly 5 in each replicate. An unstratified bootstrap would spread over [0, 10].
    scores = np.array([[0.0, 10.0], [0.0, 10.0]])
    iv = agg.interval(scores, agg.mean, reps=500, rng=np.random.default_rng(1))
    assert (iv.low, iv.estimate, iv.high) == (5.0, 5.0, 5.0)


def test_bootstrap_interval_matches_a_loop_and_is_reproducible():
    scores = np.array([[1.0], [5.0], [2.0], [9.0], [4.0]])
    a = agg.interval(scores, agg.iqm, reps=300, rng=np.random.default_rng(7))
    assert a == agg.interval(scores, agg.iqm, reps=300, rng=np.random.default_rng(7))
    rng = np.random.default_rng(7)
    idx = rng.integers(0, 5, (300, 5))
    reps = [agg.iqm(scores[i, 0]) for i in idx]
    assert (a.low, a.high) == pytest.approx(tuple(np.percentile(reps, [2.5, 97.5])))
    # a metric that handles only 1-D input works too (the loop fallback)
    b = agg.interval(scores, lambda v: float(np.max(v)), reps=50, rng=np.random.default_rng(0))
    assert b.estimate == 9.0 and b.high == 9.0 and b.low >= 1.0


def test_single_seed_and_empty():
    one = agg.interval(np.array([[3.0]]), agg.mean, reps=10)
    assert (one.estimate, one.low, one.high, one.n) == (3.0, 3.0, 3.0, 1)
    empty = agg.interval(np.array([[nan], [nan]]), agg.mean, reps=10)
    assert empty.n == 0 and np.isnan(empty.estimate)


def test_intervals_per_algorithm_have_their_own_draws():
    s = {"sac": np.array([[1.0], [2.0], [4.0]]), "qarl": np.array([[2.0], [3.0], [9.0]])}
    both = agg.intervals(s, agg.mean, reps=100, seed=3)
    alone = agg.intervals({"sac": s["sac"]}, agg.mean, reps=100, seed=3)
    assert both["sac"] == alone["sac"]
    assert list(both) == ["qarl", "sac"]


def test_probability_of_improvement_by_hand():
    x = np.array([[1.0, 5.0], [3.0, 5.0]])
    y = np.array([[2.0, 5.0], [2.0, 4.0], [nan, 6.0]])
    # task 0: x in {1, 3} vs y in {2, 2}: pairs 3>2 twice, 1<2 twice -> 0.5
    # task 1: x in {5, 5} vs y in {5, 4, 6}: per x: 0.5 + 1 + 0 -> 1.5 / 3 = 0.5
    assert agg.probability_of_improvement(x, y) == pytest.approx(0.5)
    assert agg.probability_of_improvement(np.array([[2.0]]), np.array([[1.0]])) == 1.0
    assert agg.probability_of_improvement(np.array([[1.0]]), np.array([[1.0]])) == 0.5
    z = np.array([[3.0, nan]])
    w = np.array([[1.0, 7.0]])
    assert agg.probability_of_improvement(z, w) == 1.0  # task 1 has no x: left out
    iv = agg.probability_of_improvement_interval(x, y, reps=200)
    assert iv.estimate == pytest.approx(0.5) and 0 <= iv.low <= 0.5 <= iv.high <= 1
    assert iv.n_tasks == 2
    sure = agg.probability_of_improvement_interval(np.array([[5.0], [6.0]]),
                                                   np.array([[1.0], [2.0]]), reps=50)
    assert (sure.low, sure.estimate, sure.high) == (1.0, 1.0, 1.0)


def test_normalise_by_reference_mean_per_task():
    ref = np.array([[10.0, 2.0, 0.0], [30.0, nan, 0.0]])
    s = {"qarl": np.array([[20.0, 3.0, 1.0], [nan, 1.0, 2.0]])}
    out = agg.normalise(s, ref)["qarl"]
    np.testing.assert_allclose(out, [[1.0, 1.5, nan], [nan, 0.5, nan]])
    zero = agg.normalise(s, ref, zero=np.array([0.0, 1.0, 0.0]))["qarl"]
    np.testing.assert_allclose(zero[:, 1], [2.0, 0.0])


def test_worst_case_cvar_and_area_by_hand():
    r = np.array([4.0, 1.0, 3.0, 2.0, 10.0])
    assert agg.worst_case(r) == 1.0
    assert agg.cvar(r, 0.2) == 1.0  # one point of five: the worst
    assert agg.cvar(r, 0.4) == pytest.approx(1.5)
    assert agg.cvar(r, 0.3) == pytest.approx((1.0 + 0.5 * 2.0) / 1.5)
    assert agg.cvar(r, 0.05) == 1.0
    assert agg.cvar(r, 1.0) == pytest.approx(np.mean(r))
    with pytest.raises(ValueError):
        agg.cvar(r, 0.0)
    values = np.array([0.0, 1.0, 2.0, 3.0, 5.0])
    # trapezoids: (4+1)/2 + (1+3)/2 + (3+2)/2 + 2*(2+10)/2 = 2.5 + 2 + 2.5 + 12 = 19, range 5
    assert agg.sweep_area(values, r) == pytest.approx(19 / 5)
    assert agg.sweep_area(np.array([7.0]), np.array([3.0])) == 3.0
    s = agg.robustness_summary(values, np.stack([r, r + 1]), alpha=0.2)
    np.testing.assert_allclose(s["worst"], [1.0, 2.0])
    np.testing.assert_allclose(s["mean"], [4.0, 5.0])
    np.testing.assert_allclose(s["area"], [19 / 5, 24 / 5])
    np.testing.assert_allclose(agg.cvar(np.array([[1.0, nan], [1.0, 2.0]]), 0.5), [nan, 1.0])


def test_grid_summary_by_hand():
    v1, v2 = np.array([0.0, 1.0]), np.array([0.0, 2.0])
    g = np.array([[1.0, 3.0], [5.0, 7.0]])  # bilinear: its volume average is the corner mean
    s = agg.grid_summary(v1, v2, g[None], alpha=0.5)
    np.testing.assert_allclose(s["area"], [4.0])
    np.testing.assert_allclose(s["mean"], [4.0])
    np.testing.assert_allclose(s["worst"], [1.0])
    np.testing.assert_allclose(s["cvar"], [2.0])


def test_metrics_plugin_registers_the_builtins():
    from qarl_bench.builtins import metrics

    registry = Registry()
    metrics.register_metrics(registry=registry.registrar("tests"))
    assert registry.names("metric") == ["iqm", "mean", "median"]
    assert registry.get("metric", "iqm").fn(np.array([1.0, 2.0, 3.0, 40.0])) == pytest.approx(2.5)


# --------------------------------------------------------------------------------------------------
# Small samples: exact answers
# --------------------------------------------------------------------------------------------------


def test_range_coverage_and_the_bootstrap_threshold():
    assert agg.range_coverage(4) == 0.875  # 1 - 2 / 16
    assert agg.range_coverage(1) == 0.0
    assert agg.bootstrap_min_seeds(0.95) == 6  # 5 seeds: 0.9375 < 0.95 <= 0.96875
    assert agg.bootstrap_min_seeds(0.90) == 5
    # the reason: a percentile bootstrap of 4 seeds' median is their range
    x = np.array([[3.0], [1.0], [7.0], [4.0]])
    iv = agg.interval(x, agg.median, reps=4000)
    assert (iv.low, iv.high) == (1.0, 7.0)


@pytest.mark.parametrize("n_x,n_y,shift", [(4, 4, 0.7), (3, 5, 0.0), (5, 5, 1.5), (6, 4, -0.4)])
def test_rank_test_p_is_scipys_exact_mann_whitney(n_x, n_y, shift):
    from scipy.stats import mannwhitneyu

    rng = np.random.default_rng(n_x * 10 + n_y)
    x, y = rng.normal(shift, 1, n_x), rng.normal(0, 1, n_y)
    test = agg.rank_test(x[:, None], y[:, None])
    assert test.p == pytest.approx(mannwhitneyu(x, y, method="exact").pvalue, rel=1e-12)
    assert test.probability == pytest.approx(mannwhitneyu(x, y).statistic / (n_x * n_y))
    assert test.shift == pytest.approx(np.median(np.subtract.outer(x, y)))


def test_four_against_four_separated_seeds():
    x, y = np.array([[1.0], [2.0], [3.0], [4.0]]), np.array([[5.0], [6.0], [7.0], [8.0]])
    test = agg.rank_test(x, y)
    assert test.probability == 0.0
    assert test.p == test.min_p == pytest.approx(2 / 70)  # the smallest p 4 against 4 can give
    # HL interval: P(U <= 0) = 1/70 <= 0.025 < P(U <= 1) = 2/70: c = 1, the whole range
    assert (test.shift, test.shift_low, test.shift_high) == (-4.0, -7.0, -1.0)
    assert test.shift_coverage == pytest.approx(1 - 2 / 70)


def test_hodges_lehmann_interval_five_against_five():
    # P(U <= 2) = 4/252 <= 0.025 < P(U <= 3) = 7/252: c = 3, [D_(3), D_(23)], coverage 1 - 8/252
    x, y = np.arange(5.0) * 1.1, np.arange(5.0) * 0.7 + 0.3
    d = np.sort(np.subtract.outer(x, y).ravel())
    low, high, coverage = agg.hodges_lehmann_interval(x, y)
    assert (low, high) == (d[2], d[22])
    assert coverage == pytest.approx(1 - 8 / 252)


def test_too_few_seeds_for_the_asked_coverage_say_what_they_have():
    low, high, coverage = agg.hodges_lehmann_interval([1.0, 2.0, 3.0], [0.0, 0.5, 4.0])
    assert (low, high) == (-3.0, 3.0)  # 3 against 3: [min, max] of the differences
    assert coverage == pytest.approx(1 - 2 / 20)  # 90%, below the asked 95%


def test_stratified_rank_test_is_the_exact_permutation_test():
    from itertools import combinations, product

    x = np.array([[1.0, 10.0], [2.5, 12.0], [4.0, 9.0]])
    y = np.array([[0.5, 11.0], [3.0, 8.0], [2.0, 7.5]])
    test = agg.rank_test(x, y)
    stat = lambda a, b: float(agg._improvement(a, b))  # noqa: E731
    observed = sum(stat(x[:, t], y[:, t]) for t in range(2)) / 2
    splits = []
    for t in range(2):
        pool = np.concatenate([x[:, t], y[:, t]])
        splits.append([stat(pool[list(c)], np.delete(pool, list(c))) for c in combinations(range(6), 3)])
    null = [(a + b) / 2 for a, b in product(*splits)]
    expected = np.mean([abs(s - 0.5) >= abs(observed - 0.5) - 1e-9 for s in null])
    assert test.probability == pytest.approx(observed)
    assert test.p == pytest.approx(expected)
    assert np.isnan(test.shift)  # a shift is per environment
    assert test.n_tasks == 2


def test_seed_counts_past_exact_enumeration_use_the_normal_approximation():
    from scipy.stats import mannwhitneyu

    rng = np.random.default_rng(4)
    x, y = rng.normal(0.5, 1, 30), rng.normal(0, 1, 25)
    test = agg.rank_test(x[:, None], y[:, None])
    assert not test.exact
    reference = mannwhitneyu(x, y, method="asymptotic", use_continuity=False).pvalue
    assert test.p == pytest.approx(reference, rel=1e-9)
    assert test.shift_low < test.shift < test.shift_high
    assert test.shift_coverage == pytest.approx(0.95, abs=0.01)
