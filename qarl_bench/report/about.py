"""What the page says before any number: the suite, the budget, the evaluation, the code that ran,
and a warning when the budget is far below the one the suite's ``paper`` profile sets.

Everything comes from the stores (each trial's stored config, the run's manifest in the meta), so a
report reads the same without the suite file; only a store written before manifests recorded the
profiles' budgets falls back to the suite file named in the manifest, when it is still there.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from qarl_bench.report.context import ReportContext, Section, Table

PAPER_PROFILE = "paper"
FAR_BELOW = 0.1  # a run with less than this fraction of the paper profile's env steps ranks nothing


def _manifests(ctx: ReportContext) -> list[tuple[str, dict[str, Any]]]:
    return [(name, meta["manifest"]) for name, meta in ctx.data.runs
            if isinstance(meta.get("manifest"), dict)]


def _common(values: list[Any]) -> Any:
    """The value most trials share (the first one in trial order on a tie)."""
    keys = [repr(v) for v in values]
    if not keys:
        return None
    top = Counter(keys).most_common(1)[0][0]
    return values[keys.index(top)]


def _count(n: float) -> str:
    return f"{n:,.0f}"


def _span(values: list[float]) -> str:
    if not values:
        return "–"
    lo, hi = min(values), max(values)
    return _count(lo) if lo == hi else f"{_count(lo)} to {_count(hi)}"


def budget_words(budget: dict[str, Any]) -> str:
    parts = []
    if "iterations" in budget:
        parts.append(f"{budget['iterations']} iterations")
    if "episodes_per_phase" in budget:
        parts.append(f"{budget['episodes_per_phase']} episodes per training phase")
    if "horizon" in budget:
        parts.append(f"horizon {budget['horizon']} steps")
    return ", ".join(parts) or "not recorded"


def _budget_line(ctx: ReportContext) -> str:
    done = [t for t in ctx.data.trials if t.done]
    budget = _common([t.config.get("budget") for t in ctx.data.trials if t.config.get("budget")])
    steps = [float(t.env_steps) for t in done if t.env_steps is not None]
    updates = [float(t.updates) for t in done if t.updates is not None]
    seeds = sorted({t.seed for t in ctx.data.trials})
    return (f"Budget per trial: {budget_words(budget or {})}; measured per finished trial: "
            f"{_span(steps)} environment steps (every training phase: the adversary's phases count "
            f"too) and {_span(updates)} gradient updates (Training, below). Seeds: "
            f"{len(seeds)} ({', '.join(map(str, seeds))}).")


def _evaluation_line(ctx: ReportContext) -> str:
    from qarl_bench.suite.schema import EvaluationConfig

    stored = _common([t.config.get("evaluation") for t in ctx.data.trials
                      if isinstance(t.config.get("evaluation"), dict)])
    if stored is None:
        return "Evaluation: its settings are not recorded in the store."
    try:
        cfg = EvaluationConfig.model_validate(stored)
    except Exception:  # noqa: BLE001 - a store from another version: say what is readable
        return f"Evaluation settings as stored: {stored}."
    policy = ("deterministic: each policy's mean action" if cfg.deterministic
              else "stochastic: actions sampled from each policy")
    best = (f"; best response: a fresh adversary trained {_count(cfg.best_response.steps)} env "
            "steps against the final protagonist" if cfg.best_response is not None else
            "; no best response")
    return (f"Evaluation: {cfg.episodes} episodes per point and seed ({policy}), episode seeds "
            f"from {cfg.seed}, the same for every algorithm{best}; learning curves: "
            f"{cfg.curve_episodes} episodes per iteration.")


def _code_lines(ctx: ReportContext) -> list[str]:
    lines = []
    for name, manifest in _manifests(ctx):
        versions = manifest.get("versions") or {}
        listed = ", ".join(f"{k} {v}" for k, v in sorted(versions.items()) if v)
        commit = manifest.get("git_commit") or "unknown"
        if commit.endswith("-dirty"):
            commit = f"{commit.removesuffix('-dirty')} with uncommitted changes (-dirty)"
        host = manifest.get("host") or {}
        cpus = f", {host['cpus']} CPUs" if host.get("cpus") else ""
        lines.append(f"Run {name}: commit {commit}; {listed or 'versions not recorded'}; "
                     f"{host.get('platform', 'platform not recorded')}{cpus}; first started "
                     f"{manifest.get('created', '?')}, last resumed {manifest.get('updated', '?')} "
                     f"({manifest.get('runs', '?')} invocation(s)).")
    return lines or ["Versions and commit: no manifest in the store (written before manifests)."]


def _rebuilt_lines(ctx: ReportContext) -> list[str]:
    """What a store rebuilt from a report's results.csv (``report.from_csv``) cannot say."""
    lines = []
    for name, meta in ctx.data.runs:
        found = meta.get("rebuilt_from")
        if isinstance(found, dict):
            lines.append(
                f"Run {name} is rebuilt from {found.get('results_csv', 'a results.csv')} and its "
                "manifest.json (the run's own store is not at hand): every trial's status and "
                "every evaluation point's mean return are as stored; per-episode returns, learning "
                "curves, env steps, updates, wall and CPU time and start times are not in it, so "
                "the tables and figures built on them are left out or marked –.")
    return lines


def _profile_budgets(manifest: dict[str, Any]) -> dict[str, Any]:
    found = manifest.get("profile_budgets")
    if isinstance(found, dict):
        return found
    suite_file = manifest.get("suite_file")
    if suite_file and Path(suite_file).is_file():
        from qarl_bench.run.manifest import profile_budgets

        return profile_budgets(Path(suite_file))
    return {}


def _steps(budget: dict[str, Any]) -> float | None:
    try:
        return float(budget["iterations"]) * budget["episodes_per_phase"] * budget["horizon"]
    except (KeyError, TypeError):
        return None


def _n_seeds(seeds: Any) -> int | None:
    if isinstance(seeds, int):
        return seeds
    return len(seeds) if isinstance(seeds, list) else None


def budget_warnings(ctx: ReportContext) -> list[str]:
    """One warning per run whose budget is below FAR_BELOW of its suite's paper profile's."""
    out = []
    for name, manifest in _manifests(ctx):
        profile = manifest.get("profile")
        paper = _profile_budgets(manifest).get(PAPER_PROFILE)
        if profile == PAPER_PROFILE or not isinstance(paper, dict):
            continue
        trials = [t for t in ctx.data.trials if t.run == name]
        budget = _common([t.config.get("budget") for t in trials if t.config.get("budget")])
        ours, theirs = _steps(budget or {}), _steps(paper.get("budget") or {})
        if ours is None or not theirs or ours / theirs >= FAR_BELOW:
            continue
        seeds = len({t.seed for t in trials})
        paper_seeds = _n_seeds(paper.get("seeds"))
        seed_words = (f" and {seeds} seeds instead of {paper_seeds}"
                      if paper_seeds is not None and seeds < paper_seeds else "")
        out.append(
            f"Run {name} (profile {profile}) trains {ours / theirs:.1%} of the environment steps per "
            f"trial of the suite's paper profile ({budget_words(budget)}, against "
            f"{budget_words(paper['budget'])}){seed_words}." + _evaluation_gap(ctx, manifest, trials)
            + _weak_gap(ctx, trials) + " Its numbers show the machinery and the figures; they do "
            "not rank the algorithms and are not the paper's result.")
    return out


def _paper_entry(manifest: dict[str, Any], key: str) -> Any:
    """One field of the paper profile's entry: as the manifest recorded it, else (older manifests)
    read from the suite file when it is still there."""
    paper = _profile_budgets(manifest).get(PAPER_PROFILE) or {}
    if key in paper:
        return paper[key]
    suite_file = manifest.get("suite_file")
    if suite_file and Path(suite_file).is_file():
        from qarl_bench.run.manifest import profile_budgets

        return (profile_budgets(Path(suite_file)).get(PAPER_PROFILE) or {}).get(key)
    return None


def _evaluation_gap(ctx: ReportContext, manifest: dict[str, Any], trials: list) -> str:
    """' Its evaluation is reduced too: 3 episodes per point against 20, 5-point sweeps against
    11.' where the run evaluates less than the paper profile ('' where not, or not known)."""
    from qarl_bench.suite.schema import EvaluationConfig

    parts = []
    stored = _common([t.config.get("evaluation") for t in trials
                      if isinstance(t.config.get("evaluation"), dict)])
    paper = _paper_entry(manifest, "evaluation")
    if isinstance(stored, dict) and isinstance(paper, dict):
        ours = stored.get("episodes", EvaluationConfig().episodes)
        theirs = paper.get("episodes", EvaluationConfig().episodes)
        if ours < theirs:
            parts.append(f"{ours} episodes per point against {theirs}")
    points = sorted({len(ctx.data.sweep(t, p)[0]) for t in trials if t.done
                     for p in ctx.data.parameters(t.environment, "sweep")} - {0})
    paper_points = _paper_entry(manifest, "sweep_points")
    if points and paper_points and max(points) < min(paper_points):
        words = lambda v: "/".join(map(str, v))  # noqa: E731
        parts.append(f"{words(points)}-point sweeps against {words(paper_points)}")
    return f" Its evaluation is reduced too: {', '.join(parts)}." if parts else ""


def _weak_gap(ctx: ReportContext, trials: list) -> str:
    """' In 6 of 12 seeds ...' when best responses scored above the nominal return."""
    data = ctx.data
    scored = [t for t in trials if t.done and data.rows(t, "best_response") and data.rows(t, "nominal")]
    weak = [t for t in scored
            if data.point_score(t, "best_response") > data.point_score(t, "nominal")]
    if not weak:
        return ""
    return (f" In {len(weak)} of {len(scored)} seeds the best response scored above the nominal "
            "return: a best response should be the worst case a protagonist meets, so at this "
            "budget it is too weak to be one (evaluation.best_response.steps).")


def _commit_words(commit: str | None) -> str:
    commit = commit or "unknown"
    return (f"{commit.removesuffix('-dirty')[:12]} (-dirty: uncommitted changes)"
            if commit.endswith("-dirty") else commit[:12])


def _by_invocation(trials: list, roles: dict[str, dict[str, list[int]]], role: str) -> str:
    """'1: seeds 0 1; 2: seed 2' for one cell's trials and one role; '–' where none is recorded."""
    seeds: dict[int, list[int]] = {}
    for t in trials:
        for inv in roles.get(t.id, {}).get(role, []):
            seeds.setdefault(inv, []).append(t.seed)
    if not seeds:
        return "–"
    return "; ".join(f"{inv}: seed{'s' if len(v) > 1 else ''} {' '.join(map(str, sorted(v)))}"
                     for inv, v in sorted(seeds.items()))


def provenance(ctx: ReportContext) -> tuple[list[str], list[Table]]:
    """Per run: its invocations (commit, argv, versions, times, trials executed, outcome) and, per
    cell, which invocation trained and which evaluated each seed; or what is known without them."""
    from qarl_bench.report.data import INVOCATIONS, TRIAL_INVOCATIONS

    text, tables = [], []
    for name, meta in ctx.data.runs:
        invocations = meta.get(INVOCATIONS) or []
        roles = meta.get(TRIAL_INVOCATIONS) or {}
        if not invocations:
            manifest = meta.get("manifest") if isinstance(meta.get("manifest"), dict) else {}
            count = manifest.get("runs")
            text.append(
                f"Run {name}: its store records no invocations (written before they were): the "
                f"commit and argv above are its latest invocation's"
                + (f", of {count}" if count else "") + "; which code trained or evaluated each "
                "trial is not recorded.")
            continue
        rows = []
        for inv in invocations:
            versions = inv.get("versions") or {}
            listed = ", ".join(f"{k} {v}" for k, v in sorted(versions.items())
                               if v and k in ("qarl_bench", "torch", "mujoco", "dm_control"))
            isa = ((inv.get("host") or {}).get("instruction_set") or {}).get("vector") or "–"
            argv = inv.get("argv") or []
            shown = " ".join(["qarl-bench", *argv[1:]]) if argv else "–"
            rows.append((str(inv["id"]), inv.get("started") or "–", inv.get("finished") or "–",
                         _commit_words(inv.get("git_commit")), shown, listed or "–", isa,
                         str(inv.get("executed") if inv.get("executed") is not None else "–"),
                         inv.get("outcome") or "killed (no end recorded)"))
        tables.append(Table(
            f"invocations-{name}", f"Invocations of run {name}",
            "Every `run` command on the folder, in order: when it started and ended (UTC), the "
            "commit of the code (-dirty: changed code; the tool's outputs do not count), the "
            "command, the main versions, the CPU's vector instruction set, how many trials it "
            "handed to a worker, and how it ended.",
            ("invocation", "started", "ended", "commit", "command", "versions", "instruction set",
             "trials executed", "outcome"), tuple(rows), 0))  # 0: every column wraps
        cells = []
        data = ctx.data
        for env in data.environments():
            for alg in data.algorithms():
                trials = [t for t in data.trials if t.run == name and t.environment == env
                          and t.algorithm == alg]
                if trials:
                    cells.append((env, alg, _by_invocation(trials, roles, "trained"),
                                  _by_invocation(trials, roles, "evaluated")))
        tables.append(Table(
            f"provenance-{name}", f"Which invocation trained and evaluated each seed ({name})",
            "Per cell, the invocations (numbers of the table above) that trained at least one "
            "iteration of a seed (a resumed seed has several) and that stored its evaluation; – "
            "where none is recorded.", ("environment", "algorithm", "trained by", "evaluated by"),
            tuple(cells), 2))
    return text, tables


def about(ctx: ReportContext) -> Section:
    descriptions = sorted({str((m.get("resolved_suite") or {}).get("description") or "")
                           for _, m in _manifests(ctx)} - {""})
    text = [f"Suite: {d}." if not d.endswith(".") else f"Suite: {d}" for d in descriptions]
    from qarl_bench.report.strength import strength_table

    known, tables = provenance(ctx)
    strength = strength_table(ctx)
    tables += [strength] if strength is not None else []
    text += [_budget_line(ctx), _evaluation_line(ctx), *_code_lines(ctx), *known,
             *_rebuilt_lines(ctx)]
    return Section("Setup", tuple(text), tuple(tables), warnings=tuple(budget_warnings(ctx)))


def seeds_per_cell(ctx: ReportContext) -> list[int]:
    data = ctx.data
    return [n for env in data.environments() for alg in data.algorithms()
            if (n := len(data.done(env, alg)))]


def median_seeds(ctx: ReportContext) -> float:
    counts = seeds_per_cell(ctx)
    return float(np.median(counts)) if counts else 0.0
