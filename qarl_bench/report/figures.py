"""The report's figures (matplotlib's Agg canvas, no pyplot state), rendered to PNG bytes once.

Bytes are reproducible: fixed style and dpi, no software or time stamp in the PNG, everything sorted.
Bands are bootstrap CIs of the mean over seeds when every line has at least ``band_min_seeds`` seeds,
otherwise the min-max over seeds; each caption says which.
"""

from __future__ import annotations

import io
import re
import warnings

import matplotlib
import numpy as np
from matplotlib.figure import Figure as MplFigure

from qarl_bench.report import aggregate
from qarl_bench.report.context import Figure, ReportContext
from qarl_bench.report.measures import comparison_measures

STYLE = {
    "font.family": "DejaVu Sans",  # bundled with matplotlib: the same glyphs on every machine
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "image.cmap": "viridis",
    "svg.hashsalt": "qarl-bench",
}
CURVE_METRICS = ("return/nominal", "return/adversary")
CURRICULUM_METRICS = ("curriculum/mean", "force/budget")
# The teachers' update attempts, cumulative counts: marked on the curriculum's mean where they rose.
ATTEMPT_MARKERS = (("curriculum/accepted", "accepted", dict(marker="^", s=22)),
                   ("curriculum/rejected", "rejected", dict(marker="x", s=26)),
                   ("curriculum/below_xi", "below xi", dict(marker="o", s=16, facecolors="none")))


def file_name(*parts: str) -> str:
    return "-".join(re.sub(r"[^A-Za-z0-9_.-]+", "_", p).strip("_") for p in parts) + ".png"


def _png(fig: MplFigure, dpi: int) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


def _colours(ctx: ReportContext) -> dict[str, tuple]:
    cmap = matplotlib.colormaps["tab10"]
    return {alg: cmap(i % 10) for i, alg in enumerate(ctx.data.algorithms())}


def _nanmean(x: np.ndarray, axis: int) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(x, axis=axis)


def band(ctx: ReportContext, values: np.ndarray, bootstrap: bool, *key: str):
    """Mean over seeds and its band: values (n_seeds, n_x) -> three (n_x,) arrays."""
    centre = _nanmean(values, 0)
    if not bootstrap or len(values) < 2:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return centre, np.nanmin(values, 0), np.nanmax(values, 0)
    rng = aggregate.rng_for(ctx.config.bootstrap_seed, "band", *key)
    idx = rng.integers(0, len(values), (ctx.config.bootstrap, len(values)))
    means = _nanmean(values[idx], 1)  # (reps, n_x)
    tail = (1 - ctx.config.confidence) / 2 * 100
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        low, high = np.nanpercentile(means, [tail, 100 - tail], axis=0)
    return centre, low, high


def _band_words(ctx: ReportContext, bootstrap: bool) -> str:
    if bootstrap:
        return f"band: {ctx.config.confidence:.0%} bootstrap CI of the mean over seeds"
    return (f"band: min-max over seeds (fewer than {ctx.config.band_min_seeds} seeds in some "
            "line, too few for a bootstrap)")


def _seeds_words(counts: dict[str, int]) -> str:
    return "seeds: " + ", ".join(f"{a} {n}" for a, n in counts.items())


def _curve_matrix(ctx, env, alg, metric):
    """(iterations (n_it,), env steps (n_it,), values (n_seeds, n_it)) of one cell's curve."""
    trials = ctx.data.done(env, alg)
    points = [ctx.data.curve(t, metric) for t in trials]
    iterations = sorted({p.iteration for ps in points for p in ps})
    if not iterations:
        return None
    col = {it: j for j, it in enumerate(iterations)}
    values = np.full((len(trials), len(iterations)), np.nan)
    steps = np.full((len(trials), len(iterations)), np.nan)
    for i, ps in enumerate(points):
        for p in ps:
            values[i, col[p.iteration]] = p.value
            steps[i, col[p.iteration]] = np.nan if p.env_steps is None else p.env_steps
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        x = np.nanmedian(steps, 0)
    return np.array(iterations), x, values


def _lines_figure(ctx, env, metrics, key, x_label, use_steps, title, caption_head, decorate=None,
                  caption_tail=None):
    """One panel per metric, one line per algorithm; ``decorate(ax, metric, alg, iterations, centre,
    colour)`` may draw more on a panel, ``caption_tail()`` (called after drawing) ends the caption."""
    colours = _colours(ctx)
    cells = {}
    for metric in metrics:
        for alg in ctx.data.algorithms():
            found = _curve_matrix(ctx, env, alg, metric)
            if found is not None:
                cells[(metric, alg)] = found
    shown = [m for m in metrics if any(k[0] == m for k in cells)]
    if not shown:
        return None
    counts = {alg: len(ctx.data.done(env, alg)) for alg in ctx.data.algorithms()
              if any(k[1] == alg for k in cells)}
    bootstrap = min(counts.values()) >= ctx.config.band_min_seeds
    fig = MplFigure(figsize=(4.2 * len(shown), 3.2), layout="constrained")
    axes = fig.subplots(1, len(shown), squeeze=False)[0]
    for ax, metric in zip(axes, shown, strict=True):
        for alg in counts:
            if (metric, alg) not in cells:
                continue
            iterations, steps, values = cells[(metric, alg)]
            x = steps if use_steps and np.isfinite(steps).all() else iterations
            centre, low, high = band(ctx, values, bootstrap, key, env, metric, alg)
            ax.plot(x, centre, color=colours[alg], label=alg, linewidth=1.4)
            ax.fill_between(x, low, high, color=colours[alg], alpha=0.2, linewidth=0)
            if decorate is not None:
                decorate(ax, metric, alg, iterations, centre, colours[alg])
        ax.set_title(metric)
        ax.set_xlabel(x_label)
        ax.legend(loc="best")
    fig.suptitle(f"{title}: {env}")
    caption = f"{caption_head} in {env}: mean over seeds; {_band_words(ctx, bootstrap)}; " \
              f"{_seeds_words(counts)}." + (caption_tail() if caption_tail is not None else "")
    return Figure(file_name(key, env), f"{title}: {env}", caption, _png(fig, ctx.config.dpi))


def curves(ctx: ReportContext) -> list[Figure]:
    out = []
    for env in ctx.data.environments():
        f = _lines_figure(ctx, env, CURVE_METRICS, "curves", "environment steps", True,
                          "Learning curves",
                          "Evaluation return during training (return/nominal: no adversary; "
                          "return/adversary: against the current adversary)")
        if f is not None:
            out.append(f)
    return out


def attempt_events(ctx: ReportContext, env: str, alg: str, metric: str) -> dict[int, int]:
    """iteration -> number of seeds whose cumulative count ``metric`` rose at that iteration."""
    found = _curve_matrix(ctx, env, alg, metric)
    if found is None:
        return {}
    iterations, _, values = found
    filled = np.nan_to_num(values, nan=0.0)
    rises = np.diff(np.maximum.accumulate(filled, axis=1), axis=1, prepend=0.0) > 0
    return {int(it): int(n) for it, n in zip(iterations, rises.sum(0), strict=True) if n}


def curriculum(ctx: ReportContext) -> list[Figure]:
    out = []
    for env in ctx.data.environments():
        totals: dict[str, dict[str, int]] = {}

        def decorate(ax, metric, alg, iterations, centre, colour, env=env, totals=totals):
            if metric != "curriculum/mean":
                return
            at = {int(it): float(c) for it, c in zip(iterations, centre, strict=True)}
            for event, word, style in ATTEMPT_MARKERS:
                events = attempt_events(ctx, env, alg, event)
                if not events:
                    continue
                totals.setdefault(alg, {})[word] = sum(events.values())
                xs = sorted(i for i in events if i in at)
                ax.scatter(xs, [at[i] for i in xs], color=colour, linewidths=1.0, zorder=3, **style)

        def tail(totals=totals) -> str:
            if not totals:
                return ""
            words = "; ".join(f"{alg} " + ", ".join(f"{n} {w}" for w, n in counts.items())
                              for alg, counts in totals.items())
            return (" Markers on the mean: the teacher's update attempts, at the iterations where a "
                    "seed made one: ^ accepted, x rejected, o not tried (the return was below xi); "
                    f"over all seeds: {words}.")

        f = _lines_figure(ctx, env, CURRICULUM_METRICS, "curriculum", "iteration", False,
                          "Curriculum progress",
                          "The curriculum's mean value (temperature) or force budget per iteration",
                          decorate=decorate, caption_tail=tail)
        if f is not None:
            out.append(f)
    return out


def sweeps(ctx: ReportContext) -> list[Figure]:
    data, colours, out = ctx.data, _colours(ctx), []
    for env in data.environments():
        for parameter in data.parameters(env, "sweep"):
            lines = {}
            for alg in data.algorithms():
                runs = [data.sweep(t, parameter) for t in data.done(env, alg)]
                runs = [r for r in runs if len(r[0])]
                if not runs:
                    continue
                values = np.array(sorted({float(v) for vs, _ in runs for v in vs}))
                matrix = np.full((len(runs), len(values)), np.nan)
                for i, (vs, rs) in enumerate(runs):
                    matrix[i, np.searchsorted(values, vs)] = rs
                lines[alg] = (values, matrix)
            if not lines:
                continue
            counts = {alg: len(m) for alg, (_, m) in lines.items()}
            bootstrap = min(counts.values()) >= ctx.config.band_min_seeds
            fig = MplFigure(figsize=(4.8, 3.4), layout="constrained")
            ax = fig.subplots()
            for alg, (values, matrix) in lines.items():
                centre, low, high = band(ctx, matrix, bootstrap, "sweep", env, parameter, alg)
                ax.plot(values, centre, marker="o", markersize=3, color=colours[alg], label=alg)
                ax.fill_between(values, low, high, color=colours[alg], alpha=0.2, linewidth=0)
            ax.set_xlabel(parameter)
            ax.set_ylabel("return")
            ax.set_title(f"{env}: {parameter}")
            ax.legend(loc="best")
            caption = (f"Return in {env} with {parameter} set to each value (no adversary): mean "
                       f"over seeds; {_band_words(ctx, bootstrap)}; {_seeds_words(counts)}.")
            out.append(Figure(file_name("sweep", env, parameter), f"Sweep: {env}, {parameter}",
                              caption, _png(fig, ctx.config.dpi)))
    return out


def grids(ctx: ReportContext) -> list[Figure]:
    data, out = ctx.data, []
    for env in data.environments():
        pairs = data.parameters(env, "grid")
        if not pairs:
            continue
        p1, p2 = pairs[0]
        panels = {}
        for alg in data.algorithms():
            grids_ = [data.grid(t) for t in data.done(env, alg)]
            grids_ = [g for g in grids_ if g[2].size]
            if grids_:
                v1, v2, _ = grids_[0]
                same = [g[2] for g in grids_ if g[2].shape == (len(v1), len(v2))]
                panels[alg] = (v1, v2, _nanmean(np.stack(same), 0), len(same))
        if not panels:
            continue
        lo = min(np.nanmin(m) for _, _, m, _ in panels.values())
        hi = max(np.nanmax(m) for _, _, m, _ in panels.values())
        fig = MplFigure(figsize=(3.4 * len(panels) + 0.8, 3.3), layout="constrained")
        axes = fig.subplots(1, len(panels), squeeze=False)[0]
        image = None
        for ax, (alg, (v1, v2, mean, n)) in zip(axes, panels.items(), strict=True):
            image = ax.imshow(mean, origin="lower", aspect="auto", vmin=lo, vmax=hi,
                              interpolation="nearest")
            step1, step2 = max(1, len(v1) // 6), max(1, len(v2) // 6)
            ax.set_yticks(range(0, len(v1), step1), [f"{v:.3g}" for v in v1[::step1]])
            ax.set_xticks(range(0, len(v2), step2), [f"{v:.3g}" for v in v2[::step2]])
            ax.set_ylabel(p1)
            ax.set_xlabel(p2)
            ax.set_title(f"{alg} (n={n})")
            ax.grid(False)
        fig.colorbar(image, ax=list(axes), label="return")
        counts = {alg: p[3] for alg, p in panels.items()}
        caption = (f"Mean return over seeds in {env} on the grid of {p1} x {p2} (no adversary), "
                   f"one panel per algorithm on a common colour scale; {_seeds_words(counts)}.")
        out.append(Figure(file_name("grid", env), f"Grid: {env}", caption,
                          _png(fig, ctx.config.dpi)))
    return out


def aggregate_plot(ctx: ReportContext) -> list[Figure]:
    """The metric of normalised scores over every (seed, environment), with intervals (rliable)."""
    data, c = ctx.data, ctx.config
    envs = data.environments()
    if not any(data.done(env, c.reference) for env in envs):
        return []
    measures = comparison_measures(data, c.cvar)
    reference = data.matrix(c.reference, envs, measures[0].score)
    algorithms = data.algorithms()
    panels = []
    for m in measures:
        ivs = {}
        for alg in algorithms:
            scores = aggregate.normalise({alg: data.matrix(alg, envs, m.score)}, reference)[alg]
            iv = ctx.interval(scores, ctx.metric, "normalised", alg, m.key)
            if iv.n:
                ivs[alg] = iv
        if ivs:
            panels.append((m, ivs))
    if not panels:
        return []
    colours = _colours(ctx)
    n_cols = min(3, len(panels))
    n_rows = -(-len(panels) // n_cols)
    fig = MplFigure(figsize=(3.2 * n_cols + 1.0, (0.4 * len(algorithms) + 1.1) * n_rows),
                    layout="constrained")
    axes = fig.subplots(n_rows, n_cols, squeeze=False).ravel()
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    for ax, (m, ivs) in zip(axes, panels, strict=False):
        for y, alg in enumerate(algorithms):
            if alg in ivs:
                iv = ivs[alg]
                ax.hlines(y, iv.low, iv.high, color=colours[alg], linewidth=6, alpha=0.6)
                ax.vlines(iv.estimate, y - 0.3, y + 0.3, color="black", linewidth=1.2)
        ax.set_yticks(range(len(algorithms)), algorithms)
        ax.set_ylim(-0.7, len(algorithms) - 0.3)
        ax.set_title(m.label)
        ax.set_xlabel(f"{c.metric} / {c.reference} nominal")
        ax.axvline(1.0, color="grey", linewidth=0.8, linestyle="--")
    caption = (f"{c.metric} of scores normalised to {c.reference}'s mean nominal return per "
               f"environment, pooled over {len(envs)} environment(s) and their seeds; bars: "
               f"{c.confidence:.0%} stratified-bootstrap CIs; the dashed line is {c.reference}'s "
               "nominal level.")
    return [Figure("aggregate.png", "Aggregate", caption, _png(fig, c.dpi))]


def all_figures(ctx: ReportContext) -> dict[str, list[Figure]]:
    with matplotlib.rc_context(STYLE):
        return {"curves": curves(ctx), "curriculum": curriculum(ctx), "sweeps": sweeps(ctx),
                "grids": grids(ctx), "aggregate": aggregate_plot(ctx)}
