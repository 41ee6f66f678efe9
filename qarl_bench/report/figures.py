"""The report's figures (matplotlib's Agg canvas, no pyplot state), rendered to PNG bytes once.

Bytes are reproducible: fixed style and dpi, no software or time stamp in the PNG, everything sorted.
Bands are bootstrap CIs of the mean over seeds when every line has at least ``band_min_seeds`` seeds
and at least the count whose range can reach the asked coverage (6 at 95%), otherwise the range over
seeds, labelled as such; each caption says which.
"""

from __future__ import annotations

import io
import re
import warnings

import matplotlib
import numpy as np
from matplotlib.figure import Figure as MplFigure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from qarl_bench.report import aggregate
from qarl_bench.report.context import Figure, ReportContext
from qarl_bench.report.measures import comparison_measures
from qarl_bench.report.nominal import axis_label, nominal_values
from qarl_bench.report.threats import estimates as threat_estimates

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
RETURN = "return (undiscounted, per episode)"
X_AXES = {"iteration": "training iteration",
          "env_steps": "environment steps (every training phase)"}
# (metric, panel title, y label)
CURVE_PANELS = (("return/nominal", "no adversary", RETURN),
                ("return/adversary", "against its current adversary", RETURN))
CURRICULUM_PANELS = (
    ("curriculum/mean", "the curriculum's mean value",
     "temperature or force fraction"),
    ("force/budget", "force budget", "fraction of the force bound"),
)
CURVE_METRICS = tuple(m for m, _, _ in CURVE_PANELS)
CURRICULUM_METRICS = tuple(m for m, _, _ in CURRICULUM_PANELS)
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


def _figure(name: str, title: str, caption: str, fig: MplFigure, dpi: int) -> Figure:
    return Figure(name, title, caption, _png(fig, dpi), fig)


def _legend(fig: MplFigure, handles: list) -> None:
    """One legend for the whole figure, below the panels: never over the data."""
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 6))


def _line_handles(colours: dict[str, tuple], names) -> list[Line2D]:
    return [Line2D([], [], color=colours[a], linewidth=1.4, label=a) for a in names]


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


def band_min(ctx: ReportContext) -> int:
    """Seeds per line from which a band is a bootstrap CI: ``band_min_seeds``, and never fewer than
    the count whose range can reach the asked coverage (``aggregate.bootstrap_min_seeds``)."""
    c = ctx.config
    return max(c.band_min_seeds, aggregate.bootstrap_min_seeds(c.confidence))


def _band_words(ctx: ReportContext, bootstrap: bool) -> str:
    if bootstrap:
        return f"band: {ctx.config.confidence:.0%} bootstrap CI of the mean over seeds"
    return (f"band: the range of the seeds, lowest to highest (not a confidence interval: fewer "
            f"than {band_min(ctx)} seeds in some line, too few for a {ctx.config.confidence:.0%} "
            "bootstrap)")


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


def _lines_figure(ctx, env, panels, key, x_axes, share_y, title, caption_head, decorate=None,
                  caption_tail=None, extra_handles=()):
    """One panel per (metric, title, y label) with data, one row per x axis (iteration, env steps),
    one line per algorithm. ``share_y``: every panel on one y range (they show one quantity).
    ``decorate(ax, metric, alg, iterations, centre, colour)`` may draw more on an iteration panel;
    ``caption_tail()`` (called after drawing) ends the caption."""
    colours = _colours(ctx)
    cells = {}
    for metric, _, _ in panels:
        for alg in ctx.data.algorithms():
            found = _curve_matrix(ctx, env, alg, metric)
            if found is not None:
                cells[(metric, alg)] = found
    shown = [p for p in panels if any(k[0] == p[0] for k in cells)]
    if not shown:
        return None
    counts = {alg: len(ctx.data.done(env, alg)) for alg in ctx.data.algorithms()
              if any(k[1] == alg for k in cells)}
    bootstrap = min(counts.values()) >= band_min(ctx)
    fig = MplFigure(figsize=(3.7 * len(shown) + 0.3, 2.6 * len(x_axes) + 0.9), layout="constrained")
    grid = fig.subplots(len(x_axes), len(shown), squeeze=False, sharey=bool(share_y))
    for row, axis in enumerate(x_axes):
        for ax, (metric, panel_title, y_label) in zip(grid[row], shown, strict=True):
            for alg in counts:
                if (metric, alg) not in cells:
                    continue
                iterations, steps, values = cells[(metric, alg)]
                x = steps if axis == "env_steps" and np.isfinite(steps).all() else iterations
                centre, low, high = band(ctx, values, bootstrap, key, env, metric, alg)
                ax.plot(x, centre, color=colours[alg], linewidth=1.4)
                ax.fill_between(x, low, high, color=colours[alg], alpha=0.2, linewidth=0)
                if decorate is not None and axis == "iteration":
                    decorate(ax, metric, alg, iterations, centre, colours[alg])
            ax.set_title(panel_title)
            ax.set_xlabel(X_AXES[axis])
            ax.set_ylabel(y_label)
            if axis == "iteration":
                ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.tick_params(labelleft=True)
    _legend(fig, _line_handles(colours, counts) + list(extra_handles))
    fig.suptitle(f"{title}: {env}")
    rows = (" Top row against the training iteration, bottom row against the environment steps of "
            "every training phase (an adversary's phases count too, so an algorithm that trains one "
            "takes more steps per iteration)." if len(x_axes) > 1 else "")
    same = " Panels share one y range." if share_y and len(shown) > 1 else ""
    caption = f"{caption_head} in {env}: mean over seeds; {_band_words(ctx, bootstrap)}; " \
              f"{_seeds_words(counts)}.{rows}{same}" + (caption_tail() if caption_tail else "")
    return _figure(file_name(key, env), f"{title}: {env}", caption, fig, ctx.config.dpi)


def curves(ctx: ReportContext) -> list[Figure]:
    out = []
    for env in ctx.data.environments():
        f = _lines_figure(ctx, env, CURVE_PANELS, "curves", ("iteration", "env_steps"), True,
                          "Learning curves",
                          "Evaluation return during training, with no adversary and against the "
                          "trial's current adversary")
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

        marks = [Line2D([], [], color="grey", linestyle="none", label=word,
                        marker=style["marker"], markerfacecolor="none" if "facecolors" in style
                        else "grey") for _, word, style in ATTEMPT_MARKERS
                 if any(attempt_events(ctx, env, alg, event) for alg in ctx.data.algorithms()
                        for event, w, _ in ATTEMPT_MARKERS if w == word)]
        f = _lines_figure(ctx, env, CURRICULUM_PANELS, "curriculum", ("iteration",), False,
                          "Curriculum progress",
                          "Per iteration, the curriculum's mean value (QARL: the adversary's "
                          "temperature; Force-Curriculum: the force as a fraction of its bound) "
                          "and the force budget (a fraction of the force bound)",
                          decorate=decorate, caption_tail=tail, extra_handles=marks)
        if f is not None:
            out.append(f)
    return out


def _env_config(ctx: ReportContext, env: str) -> dict:
    """The stored config of one finished trial of the environment (its declaration is the same in
    every trial of a run)."""
    for alg in ctx.data.algorithms():
        for t in ctx.data.done(env, alg):
            if t.config.get("environment"):
                return t.config
    return {}


def _nominals(ctx: ReportContext, env: str) -> dict[str, float | None]:
    cache = ctx._cache.setdefault("nominal", {})
    if env not in cache:
        cache[env] = nominal_values(_env_config(ctx, env), ctx.registry)
    return cache[env]


def _nominal_words(parameters: list[str], nominal: dict[str, float | None]) -> str:
    known = [f"{p} {nominal[p]:.4g}" for p in parameters if nominal.get(p) is not None]
    unknown = [p for p in parameters if nominal.get(p) is None]
    words = f" Dashed line: the nominal value ({', '.join(known)})." if known else ""
    if unknown:
        words += f" Nominal value of {', '.join(unknown)} not known here: not marked."
    return words


def sweeps(ctx: ReportContext) -> list[Figure]:
    data, colours, out = ctx.data, _colours(ctx), []
    for env in data.environments():
        config = _env_config(ctx, env)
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
            bootstrap = min(counts.values()) >= band_min(ctx)
            fig = MplFigure(figsize=(4.8, 3.9), layout="constrained")
            ax = fig.subplots()
            for alg, (values, matrix) in lines.items():
                centre, low, high = band(ctx, matrix, bootstrap, "sweep", env, parameter, alg)
                ax.plot(values, centre, marker="o", markersize=3, color=colours[alg])
                ax.fill_between(values, low, high, color=colours[alg], alpha=0.2, linewidth=0)
            handles = _line_handles(colours, lines)
            nominal = _nominals(ctx, env).get(parameter)
            if nominal is not None:
                ax.axvline(nominal, color="black", linewidth=0.9, linestyle="--")
                handles.append(Line2D([], [], color="black", linewidth=0.9, linestyle="--",
                                      label=f"nominal {nominal:.4g}"))
            ax.set_xlabel(axis_label(config, parameter))
            ax.set_ylabel(RETURN)
            ax.set_title(f"{env}: {parameter}")
            _legend(fig, handles)
            caption = (f"Return in {env} with {parameter} set to each value (no adversary): mean "
                       f"over seeds; {_band_words(ctx, bootstrap)}; {_seeds_words(counts)}."
                       + _nominal_words([parameter], _nominals(ctx, env)))
            out.append(_figure(file_name("sweep", env, parameter), f"Sweep: {env}, {parameter}",
                               caption, fig, ctx.config.dpi))
    return out


GRID_COLUMNS = 3  # panels per row: legible at the page width


def _index_of(value: float, values: np.ndarray) -> float | None:
    """Where a value falls on an image axis of cells centred at 0, 1, ...; None outside the range."""
    if len(values) < 2 or not values[0] <= value <= values[-1]:
        return None
    return float(np.interp(value, values, np.arange(len(values))))


def grids(ctx: ReportContext) -> list[Figure]:
    data, out = ctx.data, []
    for env in data.environments():
        pairs = data.parameters(env, "grid")
        if not pairs:
            continue
        p1, p2 = pairs[0]
        config, nominal = _env_config(ctx, env), _nominals(ctx, env)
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
        n_cols = min(GRID_COLUMNS, len(panels))
        n_rows = -(-len(panels) // n_cols)
        fig = MplFigure(figsize=(2.9 * n_cols + 1.1, 2.6 * n_rows + 0.5), layout="constrained")
        axes = fig.subplots(n_rows, n_cols, squeeze=False).ravel()
        for ax in axes[len(panels):]:
            ax.set_visible(False)
        image, marked = None, False
        for ax, (alg, (v1, v2, mean, n)) in zip(axes, panels.items(), strict=False):
            image = ax.imshow(mean, origin="lower", aspect="auto", vmin=lo, vmax=hi,
                              interpolation="nearest")
            step1, step2 = max(1, len(v1) // 6), max(1, len(v2) // 6)
            ax.set_yticks(range(0, len(v1), step1), [f"{v:.3g}" for v in v1[::step1]])
            ax.set_xticks(range(0, len(v2), step2), [f"{v:.3g}" for v in v2[::step2]])
            ax.set_ylabel(axis_label(config, p1))
            ax.set_xlabel(axis_label(config, p2))
            ax.set_title(f"{alg} (n={n})")
            ax.grid(False)
            if nominal.get(p1) is not None and nominal.get(p2) is not None:
                y, x = _index_of(nominal[p1], v1), _index_of(nominal[p2], v2)
                if x is not None and y is not None:
                    ax.plot([x], [y], marker="+", color="white", markersize=9, markeredgewidth=1.6)
                    marked = True
        fig.colorbar(image, ax=list(axes[:len(panels)]), label=RETURN)
        counts = {alg: p[3] for alg, p in panels.items()}
        where = (f" White cross: the nominal values ({p1} {nominal[p1]:.4g}, {p2} {nominal[p2]:.4g})."
                 if marked else "")
        caption = (f"Mean return over seeds in {env} on the grid of {p1} x {p2} (no adversary), "
                   f"one panel per algorithm on a common colour scale; {_seeds_words(counts)}."
                   + where)
        out.append(_figure(file_name("grid", env), f"Grid: {env}", caption, fig, ctx.config.dpi))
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
    # one kind of bar in the whole figure: ranges when any environment has too few seeds for a CI
    ranges = min((len(data.done(env, alg)) for env in envs for alg in algorithms
                  if data.done(env, alg)), default=0) < band_min(ctx)
    panels = []
    for m in measures:
        ivs = {}
        for alg in algorithms:
            scores = aggregate.normalise({alg: data.matrix(alg, envs, m.score)}, reference)[alg]
            iv = (aggregate.spread(scores, ctx.metric) if ranges else
                  ctx.interval(scores, ctx.metric, "normalised", alg, m.key))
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
                # a zero-width bar (every seed equal) still shows as a dot
                ax.plot([iv.low, iv.high], [y, y], color=colours[alg], linewidth=6, alpha=0.6,
                        solid_capstyle="round")
                ax.vlines(iv.estimate, y - 0.3, y + 0.3, color="black", linewidth=1.2)
        ax.set_yticks(range(len(algorithms)), algorithms)
        ax.set_ylim(-0.7, len(algorithms) - 0.3)
        ax.set_title(m.label)
        ax.set_ylabel("algorithm")
        ax.set_xlabel(f"{c.metric} / {c.reference} nominal")
        ax.axvline(1.0, color="grey", linewidth=0.8, linestyle="--")
    caption = (f"{c.metric} of scores normalised to {c.reference}'s mean nominal return per "
               f"environment, pooled over {len(envs)} environment(s) and their seeds; bars: "
               + (f"the range of the scores, lowest to highest (not a confidence interval: fewer "
                  f"than {band_min(ctx)} seeds per environment, too few for a "
                  f"{c.confidence:.0%} bootstrap)" if ranges else
                  f"{c.confidence:.0%} stratified-bootstrap CIs")
               + f"; the dashed line is {c.reference}'s nominal level.")
    return [_figure("aggregate.png", "Aggregate", caption, fig, c.dpi)]


def threats_figure(ctx: ReportContext) -> list[Figure]:
    """One heatmap per task: the matrix's estimates, each cell written out."""
    rows, columns = threat_estimates(ctx)
    if not rows:
        return []
    figures = []
    for task in sorted({r[0] for r in rows}):
        mine = [r for r in rows if r[0] == task]
        values = np.array([[iv.estimate if iv.n else np.nan for iv in r[4]] for r in mine])
        fig = MplFigure(figsize=(1.3 * len(columns) + 2.5, 0.45 * len(mine) + 1.8),
                        layout="constrained")
        ax = fig.subplots()
        image = ax.imshow(values, aspect="auto", cmap="viridis")
        fig.colorbar(image, ax=ax, label=f"{ctx.config.metric} return")
        ax.set_xticks(range(len(columns)), [c[0] for c in columns], rotation=35, ha="right")
        ax.set_yticks(range(len(mine)), [f"{r[1]} vs {r[2]}" for r in mine])
        finite = values[np.isfinite(values)]
        middle = float(np.mean(finite)) if finite.size else 0.0
        for (i, j), v in np.ndenumerate(values):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=7,
                        color="white" if v < middle else "black")
        ax.set_title(task)
        caption = (f"{task}: {ctx.config.metric} return over seeds of each protagonist (row: "
                   "algorithm vs the kind it trained against) nominally and against each kind's "
                   "random adversary and best response (columns); intervals in the table.")
        figures.append(_figure(file_name("threats", task), f"Threat models: {task}", caption, fig,
                               ctx.config.dpi))
    return figures


def all_figures(ctx: ReportContext) -> dict[str, list[Figure]]:
    with matplotlib.rc_context(STYLE):
        figures = {"curves": curves(ctx), "curriculum": curriculum(ctx), "sweeps": sweeps(ctx),
                   "grids": grids(ctx), "aggregate": aggregate_plot(ctx)}
        threats = threats_figure(ctx)
        if threats:  # only where the run evaluated evaluation.threats
            figures["threats"] = threats
        return figures
