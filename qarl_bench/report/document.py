"""The report's content, in order: sections of tables and figures that every output format renders.

Every table cell with an estimate carries its confidence interval; every row states its number of
seeds. Failed or missing trials are listed, and left out of every statistic (never counted as zero).
"""

from __future__ import annotations

import time
from collections import Counter

import numpy as np

from qarl_bench.report import aggregate
from qarl_bench.report.about import about, seeds_per_cell
from qarl_bench.report.context import ReportContext, Section, Table
from qarl_bench.report.measures import (
    Measure,
    comparison_measures,
    grid_measures,
    main_measures,
    sweep_measures,
)
from qarl_bench.report.threats import estimates as threat_estimates

DASH = "–"
BOOTSTRAP, RANGE = "bootstrap", "range"  # how a cell's bracket was made
WEAK = "†"  # beside a best-response return that exceeds the nominal one


def decimals(*values: float) -> int:
    """Decimals that show about four significant digits of the largest value (0 to 6)."""
    largest = max((abs(v) for v in values if np.isfinite(v)), default=0.0)
    return 1 if largest == 0 else int(np.clip(3 - np.floor(np.log10(largest)), 0, 6))


def fmt(iv: aggregate.Interval, digits: int | None = None, n: int | None = None,
        too_few: bool = False) -> str:
    """'123.4 [110.1, 134.5]' (a confidence interval), with '(n=3)' when it rests on fewer seeds
    than its row says; ``too_few``: ``iv`` is a range (``aggregate.spread``), '123.4 (110.1 to
    134.5)', or the value alone when it rests on one seed.

    ``digits`` None: about four significant digits (returns range from 1e-3 to 1e3 across tasks).
    """
    if iv.n == 0 or not np.isfinite(iv.estimate):
        return DASH
    if digits is None:
        digits = decimals(iv.estimate, iv.low, iv.high)
    seeds = "" if n is None or iv.n == n else f"n={iv.n}"
    if too_few:
        spread = "" if iv.n == 1 else f"{iv.low:.{digits}f} to {iv.high:.{digits}f}"
        inside = ", ".join(x for x in (spread, seeds) if x)
        return f"{iv.estimate:.{digits}f}" + (f" ({inside})" if inside else "")
    text = f"{iv.estimate:.{digits}f} [{iv.low:.{digits}f}, {iv.high:.{digits}f}]"
    return f"{text} ({seeds})" if seeds else text


def min_seeds(ctx: ReportContext) -> int:
    """``ReportContext.min_seeds``: from this many seeds per environment on, bootstrap intervals."""
    return ctx.min_seeds


def too_few(ctx: ReportContext, iv: aggregate.Interval, sides: int = 1) -> bool:
    """Whether an interval rests on fewer seeds per environment (and side) than ``min_seeds``."""
    per_task = iv.n / max(1, iv.n_tasks) / sides
    return iv.n > 0 and per_task < min_seeds(ctx)


def cell(ctx: ReportContext, scores: np.ndarray, fn: aggregate.Metric, key: tuple[str, ...],
         methods: set[str], digits: int | None = None, n: int | None = None) -> tuple[str, int, int]:
    """One estimate with its bracket: a bootstrap interval when every environment has enough seeds,
    else the seeds' range; records which in ``methods``. Returns (text, scores, environments)."""
    iv = ctx.interval(scores, fn, *key)
    if iv.n == 0:
        return DASH, 0, 0
    if too_few(ctx, iv):
        methods.add(RANGE)
        return fmt(aggregate.spread(scores, fn), digits, n, too_few=True), iv.n, iv.n_tasks
    methods.add(BOOTSTRAP)
    return fmt(iv, digits, n), iv.n, iv.n_tasks


def weak_best_responses(ctx: ReportContext, env: str, algorithm: str) -> int:
    """Finished seeds whose best-response return exceeds their nominal return."""
    data = ctx.data
    return sum(1 for t in data.done(env, algorithm)
               if data.point_score(t, "best_response") > data.point_score(t, "nominal"))


def dash_note(rows: list[list[str]], columns: list[str], reasons: dict[str, str], first: int,
              who: int) -> str:
    """' – marks no value: <column>: <row names> (<why>); ...' for every value column with an empty
    cell, naming each row by its cell ``who`` (e.g. the algorithm); '' when no cell is empty."""
    parts = []
    for i, column in enumerate(columns[first:], start=first):
        names = sorted({r[who] for r in rows if r[i] == DASH})
        if names:
            parts.append(f"{column}: {', '.join(names)} ({reasons.get(column, 'not measured')})")
    return f" {DASH} marks no value: {'; '.join(parts)}." if parts else ""


def _number(x: float | None, digits: int = 0) -> str:
    return DASH if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def _cells(ctx: ReportContext, env: str, algorithm: str, measures: list[Measure], scope: str,
           methods: set[str], metric: str | None = None) -> tuple[list[str], bool]:
    """Formatted cells of one row, and whether any has a value.

    An interval's draws depend on (metric, scope, environment, algorithm, measure) only, so the same
    quantity has the same interval in every table that shows it.
    """
    metric = metric or ctx.config.metric
    n = len(ctx.data.done(env, algorithm))
    cells, any_value = [], False
    for m in measures:
        scores = ctx.data.matrix(algorithm, [env], m.score)
        text, count, _ = cell(ctx, scores, ctx.metrics[metric].fn,
                              (metric, scope, env, algorithm, m.key), methods, n=n)
        any_value |= count > 0
        weak = weak_best_responses(ctx, env, algorithm) if m.key == "best_response" else 0
        if weak and text != DASH:
            text += f" {WEAK} {weak} of {count} above nominal"
        cells.append(text)
    return cells, any_value


def _drop_empty_columns(columns: list[str], rows: list[list[str]], first: int) -> Table | None:
    keep = [i for i in range(len(columns)) if i < first or any(r[i] != DASH for r in rows)]
    if len(keep) == first or not rows:
        return None
    return (tuple(columns[i] for i in keep), tuple(tuple(r[i] for i in keep) for r in rows))


def _table(key, title, caption, columns, rows, first, reasons=None, who=0) -> Table | None:
    kept = _drop_empty_columns(columns, rows, first)
    if kept is None:
        return None
    columns, rows = kept
    if reasons is not None:
        caption += dash_note([list(r) for r in rows], list(columns), reasons, first, who)
    return Table(key, title, caption, columns, rows, first)


def _small_n(ctx: ReportContext) -> int:
    """The seed count the caption's coverage example uses: the most seeds a cell below the
    threshold has (the threshold less one when no cell is below it)."""
    below = [n for n in seeds_per_cell(ctx) if n < min_seeds(ctx)]
    return max(below, default=min_seeds(ctx) - 1)


def _ci_words(ctx: ReportContext, methods: set[str] | None = None) -> str:
    """What a cell's bracket is, for the methods that a table used (None: both)."""
    c = ctx.config
    methods = {BOOTSTRAP, RANGE} if methods is None else methods
    parts = []
    if BOOTSTRAP in methods:
        parts.append(f"[a, b] is a {c.confidence:.0%} stratified-bootstrap confidence interval "
                     f"({c.bootstrap} resamples of the seeds within each environment, seed "
                     f"{c.bootstrap_seed}; from {min_seeds(ctx)} seeds per environment on)")
    if RANGE in methods:
        k = _small_n(ctx)
        parts.append(
            f"(a to b) is the range of the seeds' values, lowest to highest, not a confidence "
            f"interval: below {min_seeds(ctx)} seeds per environment a {c.confidence:.0%} "
            "percentile bootstrap cannot reach its coverage (it never reaches past the seeds' "
            f"extremes, and [min, max] of n seeds covers the median with probability 1 - 2^(1-n): "
            f"{aggregate.range_coverage(k):.1%} at {k} seeds); one seed: its value alone")
    return "; ".join(parts) if parts else "no value"


def iqm_is_mean(ctx: ReportContext) -> bool:
    """IQM trims a quarter of the seeds from each end, rounded down: nothing below 4 seeds."""
    counts = seeds_per_cell(ctx)
    return ctx.config.metric == "iqm" and bool(counts) and max(counts) < 4


def _iqm_words(ctx: ReportContext) -> str:
    if not iqm_is_mean(ctx):
        return ""
    return (f" With at most {max(seeds_per_cell(ctx))} seeds per cell the IQM trims nothing "
            "(it drops a quarter of the seeds from each end, rounded down): here it equals the mean.")


def _weak_words() -> str:
    return (f" {WEAK} k of n above nominal: in k seeds the best-response return exceeds the nominal "
            "one; a best response should be the worst case the protagonist meets, so there it was "
            "too weak to count as one (train it longer: evaluation.best_response.steps).")


def overview(ctx: ReportContext) -> Section:
    data, c = ctx.data, ctx.config
    rows = []
    for name, meta in data.runs:
        trials = [t for t in data.trials if t.run == name]
        count = Counter(t.status for t in trials)
        suites = sorted({t.suite for t in trials}) or [str(meta.get("suite", ""))]
        profiles = sorted({t.profile for t in trials}) or [str(meta.get("profile", ""))]
        other = len(trials) - count["done"] - count["failed"]
        rows.append((name, ", ".join(suites), ", ".join(profiles), str(len(trials)),
                     str(count["done"]), str(count["failed"]), str(other)))
    runs = Table("runs", "Runs", "Run stores combined in this report.",
                 ("run", "suite", "profile", "trials", "done", "failed", "pending or running"),
                 tuple(rows), 3)
    text = (
        f"Statistic over seeds: {c.metric}, the {ctx.metrics[c.metric].description}."
        + _iqm_words(ctx),
        f"Brackets: {_ci_words(ctx)}. Each caption says which of the two its table holds. Every "
        "row states n, its number of finished seeds; a cell resting on fewer says so.",
        f"{DASH} in a table: no value, the caption says why.",
        "Only finished trials count: failed, pending or interrupted trials are missing (listed "
        "below), never scored as zero.",
        f"Reference algorithm: {c.reference}. CVaR level: {c.cvar:g} (the mean of the worst "
        f"{c.cvar:.0%} of the evaluated points).",
    )
    return Section("Overview", text, (runs,))


def results(ctx: ReportContext) -> Section:
    data, c = ctx.data, ctx.config
    measures = main_measures(data, c.cvar)
    columns = ["environment", "algorithm", "n", *(m.label for m in measures)]
    rows, methods = [], set()
    for env in data.environments():
        for alg in data.algorithms():
            n = len(data.done(env, alg))
            if not n:
                continue
            cells, _ = _cells(ctx, env, alg, measures, "main", methods)
            rows.append([env, alg, str(n), *cells])
    weak = any(WEAK in cell for r in rows for cell in r)
    columns, rows, same = _drop_cvar_equal_to_worst(columns, rows, "sweep worst",
                                                    f"sweep CVaR({c.cvar:g})")
    main = _table(
        "results", "Returns per environment and algorithm",
        f"{c.metric} of the undiscounted evaluation return over seeds; {_ci_words(ctx, methods)}. "
        "Sweep columns summarise each seed's mean return over every swept point (all parameters, "
        "no adversary): their mean, worst point and CVaR." + same
        + (_weak_words() if weak else ""),
        columns, rows, 3, {m.label: m.absent for m in measures}, who=1)
    metric_names = sorted(n for n, m in ctx.metrics.items() if m.over == "seeds")
    nominal = [m for m in measures if m.key == "nominal"]
    stat_rows, stat_methods = [], set()
    for env in data.environments():
        for alg in data.algorithms():
            n = len(data.done(env, alg))
            if not n:
                continue
            cells = [_cells(ctx, env, alg, nominal, "main", stat_methods, name)[0][0]
                     for name in metric_names]
            stat_rows.append([env, alg, str(n), *cells])
    stats = _table("statistics", "Nominal return: every statistic",
                   f"Nominal return over seeds by each registered statistic; "
                   f"{_ci_words(ctx, stat_methods)}." + _iqm_words(ctx),
                   ["environment", "algorithm", "n", *metric_names], stat_rows, 3)
    episodes = episode_statistics(ctx)
    return Section("Results", (), tuple(t for t in (main, stats, episodes) if t is not None))


def nominal_episode_returns(data, env: str, algorithm: str) -> np.ndarray:
    """(n_seeds, episodes): every nominal evaluation episode's return of the finished seeds of one
    cell, by seed; a seed with fewer episodes than another is padded with NaN."""
    rows = [[r for row in data.rows(t, "nominal") for r in row.returns] for t in data.done(env, algorithm)]
    out = np.full((len(rows), max((len(r) for r in rows), default=0)), np.nan)
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
    return out


def episode_statistics(ctx: ReportContext) -> Table | None:
    """One column per metric over evaluation returns (``over="returns"``), no interval."""
    names = sorted(n for n, m in ctx.metrics.items() if m.over == "returns")
    data, rows = ctx.data, []
    for env in data.environments():
        for alg in data.algorithms():
            returns = nominal_episode_returns(data, env, alg)
            if returns.size == 0:
                continue
            values = [float(ctx.metrics[name].fn(returns)) for name in names]
            digits = decimals(*values)
            rows.append([env, alg, str(returns.shape[0]), str(returns.shape[1]),
                         *(_number(v, digits) for v in values)])
    if not names:
        return None
    return _table("episodes", "Nominal return: per-episode statistics",
                  "Each statistic over every nominal evaluation episode of the finished seeds "
                  "(n seeds x episodes returns; metrics with over='returns'); no interval.",
                  ["environment", "algorithm", "n", "episodes", *names], rows, 4)


def _drop_cvar_equal_to_worst(columns: list[str], rows: list[list[str]], worst: str,
                              cvar: str) -> tuple[list[str], list[list[str]], str]:
    """Leave out the CVaR column when it repeats the worst column in every row (CVaR(alpha) of
    n points is the worst point whenever alpha * n <= 1), and the words that say so."""
    if worst not in columns or cvar not in columns or not rows:
        return columns, rows, ""
    w, k = columns.index(worst), columns.index(cvar)
    if any(r[w] != r[k] for r in rows):
        return columns, rows, ""
    keep = [i for i in range(len(columns)) if i != k]
    return ([columns[i] for i in keep], [[r[i] for i in keep] for r in rows],
            f" {cvar} is left out: it equals {worst} in every row (the CVaR at level alpha of n "
            "points is the worst point whenever alpha * n <= 1).")


def robustness(ctx: ReportContext) -> Section:
    data, c = ctx.data, ctx.config
    sweep_rows, grid_rows, sweep_methods, grid_methods = [], [], set(), set()
    for env in data.environments():
        for parameter in data.parameters(env, "sweep"):
            measures = sweep_measures(data, parameter, c.cvar)
            for alg in data.algorithms():
                n = len(data.done(env, alg))
                cells, any_value = _cells(ctx, env, alg, measures, f"sweep:{parameter}",
                                          sweep_methods)
                if n and any_value:
                    sweep_rows.append([env, parameter, alg, str(n), *cells])
        for pair in data.parameters(env, "grid"):
            measures = grid_measures(data, c.cvar)
            for alg in data.algorithms():
                n = len(data.done(env, alg))
                cells, any_value = _cells(ctx, env, alg, measures, "grid", grid_methods)
                if n and any_value:
                    grid_rows.append([env, f"{pair[0]} x {pair[1]}", alg, str(n), *cells])
    labels = [m.label for m in sweep_measures(data, "", c.cvar)]
    cvar = f"CVaR({c.cvar:g})"
    sweep_columns, sweep_rows, sweep_same = _drop_cvar_equal_to_worst(
        ["environment", "parameter", "algorithm", "n", *labels], sweep_rows, "worst", cvar)
    sweep = _table(
        "sweeps", "Robustness sweeps",
        f"Each parameter swept alone, no adversary: per seed the mean, worst point, CVaR and the "
        f"area under the sweep divided by the parameter range (trapezoid rule); {c.metric} over "
        f"seeds; {_ci_words(ctx, sweep_methods)}." + sweep_same, sweep_columns, sweep_rows, 4, {},
        who=2)
    grid_columns, grid_rows, grid_same = _drop_cvar_equal_to_worst(
        ["environment", "grid", "algorithm", "n", *labels], grid_rows, "worst", cvar)
    grid = _table(
        "grid", "Robustness grid",
        f"The 2-D grid of two parameters, no adversary: per seed the mean, worst cell, CVaR over "
        f"cells and the volume divided by the area of the ranges; {c.metric} over seeds; "
        f"{_ci_words(ctx, grid_methods)}." + grid_same, grid_columns, grid_rows, 4, {}, who=2)
    tables = tuple(t for t in (sweep, grid) if t is not None)
    return Section("Robustness", (), tables, ("sweeps", "grids"))


def _has_reference(ctx: ReportContext) -> bool:
    ref = ctx.config.reference
    return any(ctx.data.done(env, ref) for env in ctx.data.environments())


def _scopes(envs: list[str]) -> list[str]:
    """'all' pools the environments: only worth a row when there are several."""
    return ["all", *envs] if len(envs) > 1 else list(envs)


def small_comparison(ctx: ReportContext, measures: list[Measure]) -> bool:
    """Whether some compared environment has fewer seeds on a side than ``min_seeds``: then the
    comparison is an exact rank test instead of a bootstrap of the probability of improvement."""
    data, ref = ctx.data, ctx.config.reference
    counts = [len(data.done(env, alg)) for env in data.environments()
              for alg in data.algorithms() if data.done(env, alg) and data.done(env, ref)]
    return bool(counts) and min(counts) < min_seeds(ctx)


def _p(p: float) -> str:
    return DASH if not np.isfinite(p) else f"{p:.3f}" if p >= 0.001 else f"{p:.1e}"


def rank_rows(ctx: ReportContext, measures: list[Measure], algorithms: list[str],
              against: str) -> list[list[str]]:
    """One row per (algorithm, environment or 'all', measure) with a value on both sides: seeds,
    P(X > Y), the exact two-sided p with the smallest p these seeds can give, and the
    Hodges-Lehmann shift with its exact interval and that interval's coverage."""
    data, c = ctx.data, ctx.config
    envs = data.environments()
    rows = []
    for alg in algorithms:
        for scope in _scopes(envs):
            tasks = envs if scope == "all" else [scope]
            for m in measures:
                x, y = data.matrix(alg, tasks, m.score), data.matrix(against, tasks, m.score)
                test = aggregate.rank_test(x, y, c.confidence)
                if not test.n_tasks:
                    continue
                if np.isfinite(test.shift):
                    digits = decimals(test.shift, test.shift_low, test.shift_high)
                    shift = (f"{test.shift:.{digits}f} [{test.shift_low:.{digits}f}, "
                             f"{test.shift_high:.{digits}f}] ({test.shift_coverage:.1%})")
                else:
                    shift = DASH
                rows.append([alg, scope, m.label, f"{test.n_x} vs {test.n_y}",
                             f"{test.probability:.2f}", _p(test.p) if test.exact else
                             f"≈{_p(test.p)}", _p(test.min_p), shift])
    return rows


SHIFT = "shift [exact interval] (coverage)"


def rank_words(ctx: ReportContext, against: str) -> str:
    c = ctx.config
    return (
        f"Fewer than {min_seeds(ctx)} seeds per environment on a side: too few for a "
        f"{c.confidence:.0%} bootstrap, so each comparison is an exact rank test. P(X > Y): the "
        f"share of (seed of the algorithm, seed of {against}) pairs where the algorithm's score "
        "is higher, ties half (0.5: no difference), averaged over environments in 'all'. p: the "
        "exact two-sided p of the Mann-Whitney U test (in 'all': of the stratified permutation "
        "test that exchanges seeds within each environment); min p: the smallest p these seed "
        f"counts can give (0.029 for 4 against 4; where it exceeds {1 - c.confidence:g}, these "
        "seeds cannot show a difference at all). shift: the Hodges-Lehmann estimate of the algorithm's score "
        f"minus {against}'s (the median of the pairwise differences) with its exact "
        "distribution-free interval and that interval's coverage (the widest interval, [min, max] "
        f"of the differences, when too few seeds reach {c.confidence:.0%}); per environment only. "
        "≈: seed counts past exact enumeration, the normal approximation.")


def comparison(ctx: ReportContext) -> Section:
    data, c = ctx.data, ctx.config
    ref = c.reference
    if not _has_reference(ctx):
        return Section("Comparison with the reference",
                       (f"The reference algorithm {ref!r} has no finished trial: no probability "
                        "of improvement and no normalised scores.",))
    measures = comparison_measures(data, c.cvar)
    envs = data.environments()
    others = [a for a in data.algorithms() if a != ref]
    if small_comparison(ctx, measures):
        poi = _table(
            "improvement", f"Exact rank tests against {ref}", rank_words(ctx, ref),
            ["algorithm", "environment", "measure", "seeds", f"P(X > {ref})", "p", "min p",
             SHIFT], rank_rows(ctx, measures, others, ref), 3,
            {SHIFT: "a shift is per environment; 'all' pools them"}, who=1)
    else:
        rows = []
        for alg in others:
            for scope in _scopes(envs):
                tasks = envs if scope == "all" else [scope]
                cells = []
                for m in measures:
                    iv = ctx.improvement(data.matrix(alg, tasks, m.score),
                                         data.matrix(ref, tasks, m.score), alg, scope, m.key)
                    cells.append(DASH if iv.n == 0 else f"{fmt(iv, 2)} ({iv.n_tasks} env)")
                if any(x != DASH for x in cells):
                    rows.append([alg, scope, *cells])
        poi = _table(
            "improvement", f"Probability of improvement over {ref}",
            f"P(X > Y) + 0.5 P(X = Y) for a seed X of the algorithm and a seed Y of {ref}, per "
            f"environment, averaged over environments ('all'); {_ci_words(ctx, {BOOTSTRAP})} "
            "(both sides resampled). 0.5 means no difference.",
            ["algorithm", "environment", *(m.label for m in measures)], rows, 2,
            {m.label: f"{m.absent} for it or for {ref}" for m in measures}, who=0)
    # Normalised: every measure divided by the reference's mean nominal return per environment, or
    # (normalise: same-measure) by the reference's mean of that measure.
    nominal = data.matrix(ref, envs, measures[0].score)
    same = c.normalise == "same-measure"
    references = {m.key: data.matrix(ref, envs, m.score) if same else nominal for m in measures}
    norm_rows, methods = [], set()
    for alg in data.algorithms():
        cells = []
        for m in measures:
            scores = aggregate.normalise({alg: data.matrix(alg, envs, m.score)},
                                         references[m.key])[alg]
            text, count, n_tasks = cell(ctx, scores, ctx.metric, ("normalised", alg, m.key),
                                        methods, digits=2)
            cells.append(DASH if count == 0 else f"{text} ({n_tasks} env, n={count})")
        norm_rows.append([alg, *cells])
    divisor = (f"{ref}'s mean of the same measure in its environment (normalise: same-measure)"
               if same else f"{ref}'s mean nominal return in its environment")
    norm = _table(
        "normalised", f"Scores normalised to {ref}",
        f"Each score divided by {divisor}, then {c.metric} "
        f"over all (seed, environment) scores pooled; {_ci_words(ctx, methods)}. n counts the "
        "scores.", ["algorithm", *(m.label for m in measures)], norm_rows, 1,
        {m.label: m.absent for m in measures}, who=0)
    tables = tuple(t for t in (poi, norm) if t is not None)
    return Section(f"Comparison with {ref}", (), tables, ("aggregate",))


def _utc(t: float | None) -> str:
    return DASH if t is None else time.strftime("%Y-%m-%d %H:%M", time.gmtime(t))


def _mean(values: list[float | None], digits: int = 0) -> str:
    present = [v for v in values if v is not None]
    return _number(float(np.mean(present)) if present else None, digits)


def _evaluation_s(ctx: ReportContext, t) -> float | None:
    """Wall seconds after the last training iteration. Only stores that record CPU time record
    wall time through the evaluation (older ones stop at the last iteration: unknown)."""
    train = ctx.data.train_wall.get(t.id)
    if t.cpu_s is None or t.wall_s is None or train is None:
        return None
    return max(0.0, t.wall_s - train)


def training(ctx: ReportContext) -> Section:
    data = ctx.data
    rows = []
    for env in data.environments():
        for alg in data.algorithms():
            trials = [t for t in data.trials if t.environment == env and t.algorithm == alg]
            if not trials:
                continue
            done = data.done(env, alg)
            starts = [t.started for t in trials if t.started is not None]
            rows.append((env, alg, str(len(done)), str(len(trials) - len(done)),
                         " ".join(str(t.seed) for t in done) or DASH,
                         _mean([t.env_steps for t in done]), _mean([t.updates for t in done]),
                         _mean([t.wall_s for t in done], 1),
                         _mean([_evaluation_s(ctx, t) for t in done], 1),
                         _mean([t.cpu_s for t in done], 1), _utc(min(starts) if starts else None)))
    columns = ("environment", "algorithm", "done", "missing", "seeds done", "env steps", "updates",
               "wall s", "of which evaluation s", "CPU s", "started (UTC)")
    caption = (
        "Finished and missing trials per cell, and their mean cost per finished trial: env steps "
        "of every training phase (an adversary's phases count too) and gradient updates (both "
        "players'); wall and CPU seconds of the process that trained and then evaluated it, "
        "evaluation and best-response training included (seeds trained together in one process "
        "share its time: each shows its group's); the evaluation's part of the wall time; when "
        "the cell's first trial started.")
    caption += dash_note([list(r) for r in rows], list(columns), {
        "seeds done": "no finished trial",
        "of which evaluation s": "not recorded: a store from before evaluation was timed",
        "CPU s": "not recorded: a store from before CPU time was",
        "started (UTC)": "not started"}, 4, 1)
    table = Table("trials", "Trials", caption, columns, tuple(rows), 2)
    return Section("Training", (), (table,), ("curves", "curriculum"))


def missing(ctx: ReportContext) -> Section:
    rows = []
    for t in ctx.data.missing():
        error = (t.error or "").strip().splitlines()
        message = error[-1] if error else ""
        message = message if len(message) <= 160 else message[:157] + "..."
        rows.append((t.environment, t.algorithm, str(t.seed), t.status, t.id, t.run, message))
    if not rows:
        return Section("Failed or missing trials", ("None: every trial finished.",))
    table = Table("missing", "Failed or missing trials",
                  "Trials that did not finish. They are left out of every statistic above.",
                  ("environment", "algorithm", "seed", "status", "trial", "run", "error"),
                  tuple(rows), 2)
    return Section("Failed or missing trials", (), (table,))


def threats_section(ctx: ReportContext) -> Section | None:
    rows, columns = threat_estimates(ctx)
    if not rows:
        return None
    table_rows = tuple(
        (task, alg, trained, str(n), *(fmt(iv, n=n, too_few=too_few(ctx, iv)) for iv in ivs))
        for task, alg, trained, n, ivs in rows
    )
    caption = (
        "Every trained protagonist against each evaluated-against kind (evaluation.threats): a "
        "uniformly random adversary at the kind's bound and a best response trained against the "
        "frozen protagonist, beside its nominal return. Rows: task, algorithm and the kind it "
        "trained against (none: no adversary player). "
        f"{ctx.config.metric} over seeds with {_ci_words(ctx)}."
    )
    table = Table("threats", "Robustness matrix across threat models", caption,
                  ("task", "algorithm", "trained against", "n", *(c[0] for c in columns)),
                  table_rows, 4)
    return Section("Threat models", (), (table,), ("threats",))


def sections(ctx: ReportContext) -> list[Section]:
    from qarl_bench.report.power import section as needs
    from qarl_bench.report.verdicts import section as claims

    found, needed = claims(ctx), needs(ctx)
    threats = threats_section(ctx)  # only where the run evaluated evaluation.threats
    return [about(ctx), overview(ctx), *([found] if found else []), results(ctx), robustness(ctx),
            *([threats] if threats is not None else []), comparison(ctx), *([needed] if needed else []),
            training(ctx), missing(ctx)]
