"""The report's content, in order: sections of tables and figures that every output format renders.

Every table cell with an estimate carries its confidence interval; every row states its number of
seeds. Failed or missing trials are listed, and left out of every statistic (never counted as zero).
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from qarl_bench.report import aggregate
from qarl_bench.report.context import ReportContext, Section, Table
from qarl_bench.report.measures import (
    Measure,
    comparison_measures,
    grid_measures,
    main_measures,
    sweep_measures,
)

DASH = "–"


def decimals(*values: float) -> int:
    """Decimals that show about four significant digits of the largest value (0 to 6)."""
    largest = max((abs(v) for v in values if np.isfinite(v)), default=0.0)
    return 1 if largest == 0 else int(np.clip(3 - np.floor(np.log10(largest)), 0, 6))


def fmt(iv: aggregate.Interval, digits: int | None = None, n: int | None = None) -> str:
    """'123.4 [110.1, 134.5]', with '(n=3)' when it rests on fewer seeds than its row says.

    ``digits`` None: about four significant digits (returns range from 1e-3 to 1e3 across tasks).
    """
    if iv.n == 0 or not np.isfinite(iv.estimate):
        return DASH
    if digits is None:
        digits = decimals(iv.estimate, iv.low, iv.high)
    text = f"{iv.estimate:.{digits}f} [{iv.low:.{digits}f}, {iv.high:.{digits}f}]"
    return text if n is None or iv.n == n else f"{text} (n={iv.n})"


def _number(x: float | None, digits: int = 0) -> str:
    return DASH if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def _cells(ctx: ReportContext, env: str, algorithm: str, measures: list[Measure], scope: str,
           metric: str | None = None) -> tuple[list[str], bool]:
    """Formatted cells of one row, and whether any has a value.

    An interval's draws depend on (metric, scope, environment, algorithm, measure) only, so the same
    quantity has the same interval in every table that shows it.
    """
    metric = metric or ctx.config.metric
    n = len(ctx.data.done(env, algorithm))
    cells, any_value = [], False
    for m in measures:
        scores = ctx.data.matrix(algorithm, [env], m.score)
        iv = ctx.interval(scores, ctx.metrics[metric].fn, metric, scope, env, algorithm, m.key)
        any_value |= iv.n > 0
        cells.append(fmt(iv, n=n))
    return cells, any_value


def _drop_empty_columns(columns: list[str], rows: list[list[str]], first: int) -> Table | None:
    keep = [i for i in range(len(columns)) if i < first or any(r[i] != DASH for r in rows)]
    if len(keep) == first or not rows:
        return None
    return (tuple(columns[i] for i in keep), tuple(tuple(r[i] for i in keep) for r in rows))


def _table(key, title, caption, columns, rows, first) -> Table | None:
    kept = _drop_empty_columns(columns, rows, first)
    return None if kept is None else Table(key, title, caption, *kept)


def _ci_words(ctx: ReportContext) -> str:
    c = ctx.config
    return (f"{c.confidence:.0%} stratified-bootstrap confidence intervals ({c.bootstrap} "
            f"resamples of the seeds, seed {c.bootstrap_seed})")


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
                 tuple(rows))
    text = (
        f"Statistic over seeds: {c.metric}, the {ctx.metrics[c.metric].description}.",
        f"Intervals: {_ci_words(ctx)}. Every row states n, its number of finished seeds; a cell "
        "resting on fewer says so.",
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
    rows = []
    for env in data.environments():
        for alg in data.algorithms():
            n = len(data.done(env, alg))
            if not n:
                continue
            cells, _ = _cells(ctx, env, alg, measures, "main")
            rows.append([env, alg, str(n), *cells])
    main = _table(
        "results", "Returns per environment and algorithm",
        f"{c.metric} of the undiscounted evaluation return over seeds, {_ci_words(ctx)}. Sweep "
        "columns summarise each seed's mean return over every swept point (all parameters, no "
        "adversary): their mean, worst point and CVaR.", columns, rows, 3)
    metric_names = sorted(n for n, m in ctx.metrics.items() if m.over == "seeds")
    nominal = [m for m in measures if m.key == "nominal"]
    stat_rows = []
    for env in data.environments():
        for alg in data.algorithms():
            n = len(data.done(env, alg))
            if not n:
                continue
            cells = [_cells(ctx, env, alg, nominal, "main", name)[0][0]
                     for name in metric_names]
            stat_rows.append([env, alg, str(n), *cells])
    stats = _table("statistics", "Nominal return: every statistic",
                   f"Nominal return over seeds by each registered statistic, {_ci_words(ctx)}.",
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


def robustness(ctx: ReportContext) -> Section:
    data, c = ctx.data, ctx.config
    sweep_rows, grid_rows = [], []
    for env in data.environments():
        for parameter in data.parameters(env, "sweep"):
            measures = sweep_measures(data, parameter, c.cvar)
            for alg in data.algorithms():
                n = len(data.done(env, alg))
                cells, any_value = _cells(ctx, env, alg, measures, f"sweep:{parameter}")
                if n and any_value:
                    sweep_rows.append([env, parameter, alg, str(n), *cells])
        for pair in data.parameters(env, "grid"):
            measures = grid_measures(data, c.cvar)
            for alg in data.algorithms():
                n = len(data.done(env, alg))
                cells, any_value = _cells(ctx, env, alg, measures, "grid")
                if n and any_value:
                    grid_rows.append([env, f"{pair[0]} x {pair[1]}", alg, str(n), *cells])
    labels = [m.label for m in sweep_measures(data, "", c.cvar)]
    sweep = _table(
        "sweeps", "Robustness sweeps",
        f"Each parameter swept alone, no adversary: per seed the mean, worst point, CVaR and the "
        f"area under the sweep divided by the parameter range (trapezoid rule); {c.metric} over "
        f"seeds with {_ci_words(ctx)}.", ["environment", "parameter", "algorithm", "n", *labels],
        sweep_rows, 4)
    grid = _table(
        "grid", "Robustness grid",
        f"The 2-D grid of two parameters, no adversary: per seed the mean, worst cell, CVaR over "
        f"cells and the volume divided by the area of the ranges; {c.metric} over seeds with "
        f"{_ci_words(ctx)}.", ["environment", "grid", "algorithm", "n", *labels], grid_rows, 4)
    tables = tuple(t for t in (sweep, grid) if t is not None)
    return Section("Robustness", (), tables, ("sweeps", "grids"))


def _has_reference(ctx: ReportContext) -> bool:
    ref = ctx.config.reference
    return any(ctx.data.done(env, ref) for env in ctx.data.environments())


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
    rows = []
    for alg in others:
        for scope in ["all", *envs]:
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
        f"environment, averaged over environments ('all'); {_ci_words(ctx)} (both sides "
        "resampled). 0.5 means no difference.",
        ["algorithm", "environment", *(m.label for m in measures)], rows, 2)
    # Normalised: every measure divided by the reference's mean nominal return per environment, or
    # (normalise: same-measure) by the reference's mean of that measure.
    nominal = data.matrix(ref, envs, measures[0].score)
    same = c.normalise == "same-measure"
    references = {m.key: data.matrix(ref, envs, m.score) if same else nominal for m in measures}
    norm_rows = []
    for alg in data.algorithms():
        cells = []
        for m in measures:
            scores = aggregate.normalise({alg: data.matrix(alg, envs, m.score)},
                                         references[m.key])[alg]
            iv = ctx.interval(scores, ctx.metric, "normalised", alg, m.key)
            cells.append(DASH if iv.n == 0 else f"{fmt(iv, 2)} ({iv.n_tasks} env, n={iv.n})")
        norm_rows.append([alg, *cells])
    divisor = (f"{ref}'s mean of the same measure in its environment (normalise: same-measure)"
               if same else f"{ref}'s mean nominal return in its environment")
    norm = _table(
        "normalised", f"Scores normalised to {ref}",
        f"Each score divided by {divisor}, then {c.metric} "
        f"over all (seed, environment) scores pooled, {_ci_words(ctx)} within each environment. "
        "n counts the scores.", ["algorithm", *(m.label for m in measures)], norm_rows, 1)
    tables = tuple(t for t in (poi, norm) if t is not None)
    return Section(f"Comparison with {ref}", (), tables, ("aggregate",))


def training(ctx: ReportContext) -> Section:
    data = ctx.data
    rows = []
    for env in data.environments():
        for alg in data.algorithms():
            trials = [t for t in data.trials if t.environment == env and t.algorithm == alg]
            if not trials:
                continue
            done = data.done(env, alg)
            steps = [t.env_steps for t in done if t.env_steps is not None]
            updates = [t.updates for t in done if t.updates is not None]
            wall = [t.wall_s for t in done if t.wall_s is not None]
            rows.append((env, alg, str(len(done)), str(len(trials) - len(done)),
                         " ".join(str(t.seed) for t in done) or DASH,
                         _number(np.mean(steps) if steps else None),
                         _number(np.mean(updates) if updates else None),
                         _number(np.mean(wall) if wall else None, 1)))
    table = Table("trials", "Trials", "Finished and missing trials per cell, and their mean cost.",
                  ("environment", "algorithm", "done", "missing", "seeds done", "env steps",
                   "updates", "wall s"), tuple(rows))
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
                  tuple(rows))
    return Section("Failed or missing trials", (), (table,))


def sections(ctx: ReportContext) -> list[Section]:
    return [overview(ctx), results(ctx), robustness(ctx), comparison(ctx), training(ctx),
            missing(ctx)]
