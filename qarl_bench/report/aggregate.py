"""Aggregate statistics: pure functions over one array contract (as rliable's).

Scores are ``dict[algorithm -> np.ndarray of shape (n_seeds, n_tasks)]``; NaN marks a missing score
(a failed trial is missing, never zero) and is left out, never counted. Point metrics reduce the last
axis; intervals are percentile intervals of a stratified bootstrap that resamples seeds within each
task, from a seeded generator so that a report is reproducible.

Robustness summaries reduce a sweep or grid of returns (the per-point return means of one seed) to
one number per seed: mean, worst case, CVaR, and the area under the sweep.
"""

from __future__ import annotations

import warnings
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

Metric = Callable[[np.ndarray], "np.ndarray | float"]


# --------------------------------------------------------------------------------------------------
# Point metrics over the last axis
# --------------------------------------------------------------------------------------------------


def mean(x: np.ndarray) -> np.ndarray | float:
    """Mean over the last axis, NaN left out: (..., n) -> (...); NaN where nothing is left."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(np.asarray(x, dtype=float), axis=-1)


def median(x: np.ndarray) -> np.ndarray | float:
    """Median over the last axis, NaN left out: (..., n) -> (...)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(np.asarray(x, dtype=float), axis=-1)


def iqm(x: np.ndarray) -> np.ndarray | float:
    """Interquartile mean over the last axis (``trim_mean(x, 0.25)``), NaN left out: (..., n) -> (...).

    ``trim_mean`` cuts ``int(0.25 * n)`` values from each end: the plain mean below 4 values.
    """
    from scipy.stats import trim_mean  # scipy.stats takes a second to import: not for validate

    x = np.asarray(x, dtype=float)
    if not np.isnan(x).any():
        return trim_mean(x, 0.25, axis=-1) if x.shape[-1] else np.full(x.shape[:-1], np.nan)
    flat = x.reshape(-1, x.shape[-1])
    out = np.array([trim_mean(r[~np.isnan(r)], 0.25) if (~np.isnan(r)).any() else np.nan
                    for r in flat])
    return out.reshape(x.shape[:-1])[()]


METRICS: dict[str, tuple[Metric, str]] = {
    "mean": (mean, "mean over seeds"),
    "median": (median, "median over seeds"),
    "iqm": (iqm, "interquartile mean over seeds (the mean of the middle 50%, as rliable)"),
}


# --------------------------------------------------------------------------------------------------
# Stratified bootstrap
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Interval:
    """A point estimate with its bootstrap confidence interval, and how many scores it rests on."""

    estimate: float
    low: float
    high: float
    n: int  # scores used (seeds x tasks present)
    n_tasks: int  # tasks with at least one score


def rng_for(seed: int, *key: str) -> np.random.Generator:
    """A generator from a base seed and a label, so that each interval's draws are its own."""
    return np.random.default_rng([seed, *(zlib.crc32(k.encode()) for k in key)])


def columns(scores: np.ndarray) -> list[np.ndarray]:
    """The present scores of each task: (n_seeds, n_tasks) -> n_tasks' arrays, empty ones dropped."""
    scores = np.asarray(scores, dtype=float)
    assert scores.ndim == 2, f"scores must be (n_seeds, n_tasks), got shape {scores.shape}"
    cols = [scores[:, t][~np.isnan(scores[:, t])] for t in range(scores.shape[1])]
    return [c for c in cols if len(c)]


def _apply(fn: Metric, samples: np.ndarray) -> np.ndarray:
    """fn over the rows of samples (reps, n) -> (reps,): one call when fn reduces the last axis."""
    out = np.asarray(fn(samples), dtype=float)
    if out.shape == samples.shape[:1]:
        return out
    return np.array([float(fn(row)) for row in samples])


def _percentiles(stats: np.ndarray, confidence: float) -> tuple[float, float]:
    tail = (1 - confidence) / 2 * 100
    low, high = np.percentile(stats, [tail, 100 - tail])
    return float(low), float(high)


def interval(
    scores: np.ndarray,
    fn: Metric,
    reps: int = 2000,
    confidence: float = 0.95,
    rng: np.random.Generator | None = None,
) -> Interval:
    """fn of the pooled present scores, with a stratified-bootstrap CI.

    scores: (n_seeds, n_tasks). The estimate is fn over every present score of every task (pooled,
    as rliable's aggregate IQM); each bootstrap replicate resamples, with replacement, the present
    seeds of each task separately. One task: the ordinary bootstrap over seeds.
    """
    cols = columns(scores)
    n = sum(len(c) for c in cols)
    if n == 0:
        return Interval(np.nan, np.nan, np.nan, 0, 0)
    estimate = float(fn(np.concatenate(cols)))
    rng = rng if rng is not None else np.random.default_rng(0)
    samples = np.concatenate([c[rng.integers(0, len(c), (reps, len(c)))] for c in cols], axis=1)
    low, high = _percentiles(_apply(fn, samples), confidence)
    return Interval(estimate, low, high, n, len(cols))


def intervals(
    scores: Mapping[str, np.ndarray],
    fn: Metric,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> dict[str, Interval]:
    """``interval`` per algorithm: {algorithm: (n_seeds, n_tasks)} -> {algorithm: Interval}.

    Each algorithm's draws come from its own generator (seed, algorithm name): adding an algorithm
    does not move the others' intervals.
    """
    return {
        name: interval(s, fn, reps, confidence, rng_for(seed, name))
        for name, s in sorted(scores.items())
    }


# --------------------------------------------------------------------------------------------------
# Probability of improvement
# --------------------------------------------------------------------------------------------------


def _improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + 0.5 P(X = Y) over all seed pairs: x (..., n_x), y (..., n_y) -> (...)."""
    gt = x[..., :, None] > y[..., None, :]
    eq = x[..., :, None] == y[..., None, :]
    return (gt + 0.5 * eq).mean(axis=(-2, -1))


def _paired_tasks(x: np.ndarray, y: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    assert x.ndim == y.ndim == 2 and x.shape[1] == y.shape[1], (
        f"x and y must be (n_seeds, n_tasks) over the same tasks, got {x.shape} and {y.shape}"
    )
    pairs = [(x[:, t][~np.isnan(x[:, t])], y[:, t][~np.isnan(y[:, t])]) for t in range(x.shape[1])]
    return [(a, b) for a, b in pairs if len(a) and len(b)]


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y) + 0.5 P(X = Y) over seed pairs, per task, averaged over tasks.

    x: (n_x, n_tasks), y: (n_y, n_tasks) (seed counts may differ). Tasks where either side has no
    score are left out; NaN when none is left.
    """
    pairs = _paired_tasks(x, y)
    return float(np.mean([_improvement(a, b) for a, b in pairs])) if pairs else np.nan


def probability_of_improvement_interval(
    x: np.ndarray,
    y: np.ndarray,
    reps: int = 2000,
    confidence: float = 0.95,
    rng: np.random.Generator | None = None,
) -> Interval:
    """``probability_of_improvement`` with a stratified-bootstrap CI (x and y resampled
    independently within each task). x: (n_x, n_tasks), y: (n_y, n_tasks)."""
    pairs = _paired_tasks(x, y)
    if not pairs:
        return Interval(np.nan, np.nan, np.nan, 0, 0)
    rng = rng if rng is not None else np.random.default_rng(0)
    stats = np.zeros(reps)
    for a, b in pairs:
        stats += _improvement(a[rng.integers(0, len(a), (reps, len(a)))],
                              b[rng.integers(0, len(b), (reps, len(b)))])
    low, high = _percentiles(stats / len(pairs), confidence)
    n = sum(len(a) + len(b) for a, b in pairs)
    return Interval(probability_of_improvement(x, y), low, high, n, len(pairs))


# --------------------------------------------------------------------------------------------------
# Normalisation
# --------------------------------------------------------------------------------------------------


def normalise(
    scores: Mapping[str, np.ndarray], reference: np.ndarray, zero: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """Scores relative to a reference per task: (score - zero) / (reference mean - zero).

    scores: {algorithm: (n_seeds, n_tasks)}; reference: (n_ref_seeds, n_tasks), e.g. SAC's nominal
    returns, averaged over its present seeds; zero: (n_tasks,) or None (0: score / reference mean).
    A task whose reference mean is missing or equals zero becomes NaN (missing), not infinite.
    """
    ref = mean(np.asarray(reference, dtype=float).T)
    ref = np.atleast_1d(ref)
    base = np.zeros_like(ref) if zero is None else np.asarray(zero, dtype=float)
    scale = ref - base
    scale = np.where(np.isfinite(scale) & (scale != 0), scale, np.nan)
    return {name: (np.asarray(s, dtype=float) - base) / scale for name, s in sorted(scores.items())}


# --------------------------------------------------------------------------------------------------
# Robustness summaries over a sweep or grid
# --------------------------------------------------------------------------------------------------


def _nan_rows(returns: np.ndarray, axes: tuple[int, ...]) -> np.ndarray:
    return np.isnan(returns).any(axis=axes)


def worst_case(returns: np.ndarray) -> np.ndarray | float:
    """The lowest return over the points: (..., n_points) -> (...); NaN if any point is missing."""
    return np.min(np.asarray(returns, dtype=float), axis=-1)


def cvar(returns: np.ndarray, alpha: float) -> np.ndarray | float:
    """Conditional value at risk: the mean of the worst alpha-fraction of the points.

    returns: (..., n_points) -> (...). With m = alpha * n_points, the worst floor(m) points count
    fully and the next one by m - floor(m) (the exact lower-tail mean of the points' uniform
    distribution); alpha * n_points <= 1 gives the worst case, alpha = 1 the mean. NaN if any point
    is missing.
    """
    if not 0 < alpha <= 1:
        raise ValueError(f"the CVaR level must be in (0, 1], got {alpha}")
    x = np.asarray(returns, dtype=float)
    n = x.shape[-1]
    m = round(alpha * n, 9)
    weights = np.clip(m - np.arange(n), 0.0, 1.0)  # 1, 1, ..., m - floor(m), 0, ...
    out = (np.sort(x, axis=-1) * weights).sum(axis=-1) / m
    return np.where(_nan_rows(x, (-1,)), np.nan, out)[()]


def sweep_area(values: np.ndarray, returns: np.ndarray) -> np.ndarray | float:
    """Area under the sweep by the trapezoid rule, divided by the parameter range.

    values: (n_points,) increasing parameter values; returns: (..., n_points) -> (...). The result is
    the average return over the range (one point: that point's return).
    """
    v = np.asarray(values, dtype=float)
    x = np.asarray(returns, dtype=float)
    if len(v) == 1 or v[-1] == v[0]:
        return np.mean(x, axis=-1)
    return np.trapezoid(x, v, axis=-1) / (v[-1] - v[0])


def grid_area(values_1: np.ndarray, values_2: np.ndarray, returns: np.ndarray) -> np.ndarray | float:
    """Volume under the grid (trapezoid rule in both parameters) divided by the area of the ranges.

    values_1: (n1,), values_2: (n2,); returns: (..., n1, n2) -> (...).
    """
    x = np.asarray(returns, dtype=float)
    inner = sweep_area(values_2, x)  # (..., n1)
    return sweep_area(values_1, inner)


def robustness_summary(
    values: np.ndarray, returns: np.ndarray, alpha: float
) -> dict[str, np.ndarray | float]:
    """mean, worst case, CVaR(alpha) and normalised area of a sweep.

    values: (n_points,); returns: (..., n_points) -> each summary (...).
    """
    x = np.asarray(returns, dtype=float)
    return {
        "mean": np.mean(x, axis=-1),
        "worst": worst_case(x),
        "cvar": cvar(x, alpha),
        "area": sweep_area(values, x),
    }


def grid_summary(
    values_1: np.ndarray, values_2: np.ndarray, returns: np.ndarray, alpha: float
) -> dict[str, np.ndarray | float]:
    """mean, worst case, CVaR(alpha) over the grid's cells and its normalised volume.

    values_1: (n1,), values_2: (n2,); returns: (..., n1, n2) -> each summary (...).
    """
    x = np.asarray(returns, dtype=float)
    flat = x.reshape(*x.shape[:-2], -1)
    return {
        "mean": np.mean(flat, axis=-1),
        "worst": worst_case(flat),
        "cvar": cvar(flat, alpha),
        "area": grid_area(values_1, values_2, x),
    }


# --------------------------------------------------------------------------------------------------
# Small samples: what a handful of seeds can say exactly
# --------------------------------------------------------------------------------------------------


def range_coverage(n: int) -> float:
    """Exact coverage of [min, max] of n independent draws as an interval for their distribution's
    median: 1 - 2 * 0.5**n (any continuous distribution). 0 below 2 draws.

    A percentile bootstrap of n seeds never reaches beyond the seeds' extremes, so for the median (the
    IQM of 4 seeds is their median) no bootstrap interval of n seeds covers more than this.
    """
    return 0.0 if n < 2 else 1.0 - 2.0 * 0.5 ** n


def bootstrap_min_seeds(confidence: float) -> int:
    """The fewest seeds per environment whose [min, max] range covers the median with at least
    ``confidence`` (``range_coverage``): below it a percentile-bootstrap interval cannot reach its
    nominal coverage (95%: 6 seeds; 4 seeds give at most 87.5%)."""
    n = 2
    while range_coverage(n) < confidence:
        n += 1
    return n


@dataclass(frozen=True)
class RankTest:
    """An exact two-sided rank test of X against Y with the Hodges-Lehmann shift.

    probability: P(X > Y) + 0.5 P(X = Y) over seed pairs (averaged over environments); p: exact
    two-sided p of the (stratified) Mann-Whitney statistic under exchangeability of the seeds within
    each environment; min_p: the smallest p these seed counts can give. shift: the Hodges-Lehmann
    estimate of X - Y (median of the pairwise differences; one environment only, else NaN) and
    [shift_low, shift_high], its exact distribution-free interval with its coverage (the largest
    coverage not above the asked one when one exists, else the widest interval, [min, max] of the
    differences, with the coverage it has).
    """

    probability: float
    p: float
    min_p: float
    n_x: int
    n_y: int
    n_tasks: int
    shift: float = np.nan
    shift_low: float = np.nan
    shift_high: float = np.nan
    shift_coverage: float = np.nan
    exact: bool = True  # False: seed counts past exact enumeration, the normal approximation


def _u_distribution(scores: np.ndarray, n_x: int) -> dict[float, int]:
    """The permutation distribution of U (X's wins, ties counted half) over every split of
    ``scores`` into n_x values for X and the rest for Y: {u: count}."""
    from itertools import combinations

    scores = np.asarray(scores, dtype=float)
    everyone = range(len(scores))
    out: dict[float, int] = {}
    for chosen in combinations(everyone, n_x):
        mask = np.zeros(len(scores), bool)
        mask[list(chosen)] = True
        x, y = scores[mask], scores[~mask]
        u = float((x[:, None] > y[None, :]).sum() + 0.5 * (x[:, None] == y[None, :]).sum())
        out[u] = out.get(u, 0) + 1
    return out


MAX_SPLITS = 200_000  # exact enumeration up to this many splits per environment


def _tail_count(dist: dict[float, int], centre: float, observed: float) -> tuple[int, int]:
    total = sum(dist.values())
    far = abs(observed - centre) - 1e-9
    return sum(c for s, c in dist.items() if abs(s - centre) >= far), total


def rank_test(x: np.ndarray, y: np.ndarray, confidence: float = 0.95) -> RankTest:
    """Exact stratified Mann-Whitney test of x against y, and the Hodges-Lehmann shift.

    x: (n_x, n_tasks), y: (n_y, n_tasks), NaN missing. The statistic is the mean over environments of
    each environment's P(X > Y); its null distribution is the exact convolution of the environments'
    permutation distributions (seeds exchanged within an environment only). One environment without
    ties: the p of ``scipy.stats.mannwhitneyu(x, y, method="exact")``.
    """
    from math import comb

    pairs = _paired_tasks(x, y)
    if not pairs:
        return RankTest(np.nan, np.nan, np.nan, 0, 0, 0)
    if any(comb(len(a) + len(b), len(a)) > MAX_SPLITS for a, b in pairs):
        return _rank_test_normal(pairs, confidence)
    dist: dict[float, int] = {0.0: 1}
    min_dist: dict[float, int] = {0.0: 1}
    observed = 0.0
    for a, b in pairs:
        m = len(a) * len(b)
        task = {u / m: c for u, c in _u_distribution(np.concatenate([a, b]), len(a)).items()}
        distinct = {u / m: c for u, c in _u_distribution(np.arange(len(a) + len(b)), len(a)).items()}
        dist = _convolve(dist, task)
        min_dist = _convolve(min_dist, distinct)
        observed += float(_improvement(a, b))
    k = len(pairs)
    centre = 0.5 * k
    hits, total = _tail_count(dist, centre, observed)
    lowest = min(min_dist)
    min_hits, min_total = _tail_count(min_dist, centre, lowest)
    n_x, n_y = sum(len(a) for a, _ in pairs), sum(len(b) for _, b in pairs)
    test = RankTest(observed / k, min(1.0, hits / total), min(1.0, min_hits / min_total), n_x, n_y, k)
    if k != 1:
        return test
    a, b = pairs[0]
    low, high, coverage = hodges_lehmann_interval(a, b, confidence)
    return RankTest(test.probability, test.p, test.min_p, n_x, n_y, 1,
                    hodges_lehmann(a, b), low, high, coverage)


def _rank_test_normal(pairs: list[tuple[np.ndarray, np.ndarray]], confidence: float) -> RankTest:
    """``rank_test`` by the normal approximation (no tie correction), for seed counts past exact
    enumeration: the mean over environments of P(X > Y) against its null mean 0.5 and variance."""
    from math import comb

    from scipy.stats import norm

    k = len(pairs)
    observed = float(np.mean([_improvement(a, b) for a, b in pairs]))
    var = sum((len(a) + len(b) + 1) / (12 * len(a) * len(b)) for a, b in pairs) / k ** 2
    p = float(min(1.0, 2 * norm.sf(abs(observed - 0.5) / np.sqrt(var))))
    min_p = float(min(1.0, 2 * np.prod([1 / comb(len(a) + len(b), len(a)) for a, b in pairs])))
    n_x, n_y = sum(len(a) for a, _ in pairs), sum(len(b) for _, b in pairs)
    if k != 1:
        return RankTest(observed, p, min_p, n_x, n_y, k, exact=False)
    a, b = pairs[0]
    m, n = len(a), len(b)
    d = np.sort((a[:, None] - b[None, :]).ravel())
    z = norm.ppf(1 - (1 - confidence) / 2)
    c = max(1, int(np.floor(m * n / 2 - z * np.sqrt(m * n * (m + n + 1) / 12))))
    coverage = 1 - 2 * norm.cdf((c - 0.5 - m * n / 2) / np.sqrt(m * n * (m + n + 1) / 12))
    return RankTest(observed, p, min_p, n_x, n_y, 1, hodges_lehmann(a, b), float(d[c - 1]),
                    float(d[len(d) - c]), float(coverage), exact=False)


def _convolve(p: dict[float, int], q: dict[float, int]) -> dict[float, int]:
    out: dict[float, int] = {}
    for s, c in p.items():
        for t, d in q.items():
            key = round(s + t, 9)
            out[key] = out.get(key, 0) + c * d
    return out


def hodges_lehmann(x: np.ndarray, y: np.ndarray) -> float:
    """The Hodges-Lehmann shift of x over y: the median of every difference x_i - y_j."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return float(np.median((x[:, None] - y[None, :]).ravel()))


def hodges_lehmann_interval(x: np.ndarray, y: np.ndarray,
                            confidence: float = 0.95) -> tuple[float, float, float]:
    """The exact distribution-free interval for the shift of x over y (Lehmann; Hollander & Wolfe):
    [D_(c), D_(mn+1-c)] of the sorted differences, where c is the largest count with
    P(U <= c - 1) <= (1 - confidence) / 2 under the null (no ties). Returns (low, high, coverage):
    coverage = 1 - 2 P(U <= c - 1) >= confidence; when even c = 1 falls short (too few seeds), the
    widest interval [min, max] of the differences with the coverage it has."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    n_x, n_y = len(x), len(y)
    d = np.sort((x[:, None] - y[None, :]).ravel())
    dist = _u_distribution(np.arange(n_x + n_y, dtype=float), n_x)
    total = sum(dist.values())
    cdf = np.cumsum([dist.get(float(u), 0) for u in range(n_x * n_y + 1)]) / total  # P(U <= u)
    alpha = (1 - confidence) / 2
    c = 1
    while c < len(d) // 2 and cdf[c] <= alpha + 1e-12:  # c + 1 still keeps P(U <= c) <= alpha
        c += 1
    coverage = 1 - 2 * cdf[c - 1]
    return float(d[c - 1]), float(d[len(d) - c]), float(coverage)


def spread(scores: np.ndarray, fn: Metric) -> Interval:
    """fn of the pooled present scores with their lowest and highest value (a range, labelled as
    such: not a confidence interval). scores: (n_seeds, n_tasks)."""
    cols = columns(scores)
    if not cols:
        return Interval(np.nan, np.nan, np.nan, 0, 0)
    pooled = np.concatenate(cols)
    return Interval(float(fn(pooled)), float(pooled.min()), float(pooled.max()), len(pooled),
                    len(cols))


# --------------------------------------------------------------------------------------------------
# Seeds needed: power by resampling the measured spread
# --------------------------------------------------------------------------------------------------

SEED_COUNTS = (4, 5, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50, 60, 80, 100)


def _smoothed(values: np.ndarray, n: int, sims: int, rng: np.random.Generator) -> np.ndarray:
    """sims x n draws from the smoothed bootstrap of values: a resampled value plus Gaussian noise of
    Silverman's bandwidth (1.06 sd n^-1/5), so that a handful of seeds is not taken as the whole
    distribution."""
    sd = float(np.std(values, ddof=1)) if len(values) > 1 else 0.0
    h = 1.06 * sd * len(values) ** -0.2
    return values[rng.integers(0, len(values), (sims, n))] + h * rng.standard_normal((sims, n))


def rank_power(x: np.ndarray, y: np.ndarray, n: int, alpha: float = 0.05, sims: int = 1000,
               rng: np.random.Generator | None = None) -> float:
    """The share of simulated designs with n seeds per side and environment in which the two-sided
    stratified Mann-Whitney test (its normal approximation; equal weight per environment) rejects
    at level alpha. x: (n_x, n_tasks), y: (n_y, n_tasks); each environment's seeds are drawn from
    the smoothed bootstrap of that environment's measured seeds."""
    from scipy.stats import norm, rankdata

    pairs = _paired_tasks(x, y)
    if not pairs:
        return np.nan
    rng = rng if rng is not None else np.random.default_rng(0)
    stat = np.zeros(sims)
    for a, b in pairs:
        both = np.concatenate([_smoothed(a, n, sims, rng), _smoothed(b, n, sims, rng)], axis=1)
        ranks = rankdata(both, axis=1)
        stat += (ranks[:, :n].sum(axis=1) - n * (n + 1) / 2) / (n * n)  # P(X > Y) per design
    k = len(pairs)
    z = (stat / k - 0.5) / np.sqrt((2 * n + 1) / (12 * n * n * k))
    return float(np.mean(np.abs(z) > norm.ppf(1 - alpha / 2)))


@dataclass(frozen=True)
class SeedsNeeded:
    """The fewest seeds per side and environment (of ``SEED_COUNTS``) whose simulated power reaches
    the target, None when even the largest does not; the power at that count, and the effect size
    (Cohen's d, pooled sd, averaged over environments) the run measured."""

    seeds: int | None
    power: float
    effect: float


def seeds_needed(x: np.ndarray, y: np.ndarray, alpha: float = 0.05, power: float = 0.8,
                 sims: int = 1000, rng: np.random.Generator | None = None,
                 counts: tuple[int, ...] = SEED_COUNTS) -> SeedsNeeded:
    """The fewest of ``counts`` whose ``rank_power`` reaches ``power``. x, y: (n, n_tasks)."""
    pairs = _paired_tasks(x, y)
    if not pairs:
        return SeedsNeeded(None, np.nan, np.nan)
    effects = []
    for a, b in pairs:
        pooled = np.sqrt((np.var(a, ddof=1) + np.var(b, ddof=1)) / 2) if min(len(a), len(b)) > 1 \
            else np.nan
        effects.append((a.mean() - b.mean()) / pooled if pooled and np.isfinite(pooled) else np.nan)
    effect = float(np.nanmean(effects)) if np.isfinite(effects).any() else np.nan
    rng = rng if rng is not None else np.random.default_rng(0)
    # power grows with the seed count: the largest first, then bisection (4 or 5 evaluations of 15)
    found = {len(counts) - 1: rank_power(x, y, counts[-1], alpha, sims, rng)}
    if found[len(counts) - 1] < power:
        return SeedsNeeded(None, found[len(counts) - 1], effect)
    low, high = 0, len(counts) - 1  # counts[high] reaches the power
    while low < high:
        mid = (low + high) // 2
        found[mid] = rank_power(x, y, counts[mid], alpha, sims, rng)
        low, high = (low, mid) if found[mid] >= power else (mid + 1, high)
    return SeedsNeeded(counts[high], found[high], effect)
