"""``write_report``: read run stores, aggregate, and run the registered reporters into one folder."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from qarl_bench.errors import UserError, did_you_mean
from qarl_bench.report.check import report_problems
from qarl_bench.report.context import ReportContext
from qarl_bench.report.data import _run_name, load
from qarl_bench.report.document import sections
from qarl_bench.report.figures import all_figures
from qarl_bench.suite.schema import ReportConfig


def _config(config: ReportConfig | dict[str, Any] | None, runs,
            overrides: dict[str, Any] | None = None) -> ReportConfig:
    if isinstance(config, ReportConfig) and not overrides:
        return config
    source = "the report settings"
    if isinstance(config, ReportConfig):
        config = config.model_dump()
    if config is None:
        stored = next(((name, meta["report"]) for name, meta in runs
                       if meta.get("report") is not None), None)
        source = f"run {stored[0]}'s stored report settings" if stored else source
        config = {} if stored is None else (
            json.loads(stored[1]) if isinstance(stored[1], str) else stored[1])
    if overrides:
        config = {**config, **overrides}
    try:
        return ReportConfig.model_validate(config)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first["loc"])
        if overrides and first["loc"] and first["loc"][0] in overrides:
            raise UserError(f"report --{first['loc'][0]}: {first['msg']}") from exc
        raise UserError(f"{source}: report.{where}: {first['msg']}") from exc


def write_report(
    run_dirs: list[Path], out: Path, config: ReportConfig | dict[str, Any] | None = None,
    registry=None, log: Callable[[str], None] | None = None, overrides: dict[str, Any] | None = None,
) -> list[Path]:
    """Write the report of one or more run folders into ``out``; returns the written files, sorted.

    ``config``: the report settings; None reads them from the first run whose meta has "report"
    (else the defaults). ``registry``: where reporters, metrics and the stored trials' environments
    come from (a script's call without one builds it here, from every plugin source).
    ``log``: where a skipped step says why, one line (default: standard error).
    ``overrides``: settings that replace those (the command line's --metric, --reference,
    --formats), checked first and named in errors as options.
    """
    if registry is None:
        from qarl_bench.registry import build_registry

        registry = build_registry()
    data = load([Path(p) for p in run_dirs])
    if overrides:
        problems = report_problems(overrides, registry, data.algorithms())
        if problems:
            raise UserError("; ".join(f"report --{key}: {message}" for key, message in problems))
    cfg = _config(config, data.runs, overrides)
    data.reference = cfg.reference
    reporters = registry.names("reporter")
    names = (list(cfg.formats) if cfg.formats is not None
             else [n for n in reporters if registry.get("reporter", n).default])
    for name in names:
        if name not in reporters:
            raise UserError(f"report format {name!r} is not a registered reporter"
                            f"{did_you_mean(name, reporters)} (known: {', '.join(reporters)})")
        if registry.get("reporter", name).write is None:
            raise UserError(f"reporter {name!r} follows runs live: use `qarl-bench run --live {name}`")
    metrics = {n: registry.get("metric", n) for n in registry.names("metric")}
    if cfg.metric not in metrics:
        raise UserError(f"report metric {cfg.metric!r} is not a registered metric"
                        f"{did_you_mean(cfg.metric, metrics)} (known: {', '.join(metrics)})")
    if metrics[cfg.metric].over != "seeds":
        over_seeds = [n for n, m in metrics.items() if m.over == "seeds"]
        raise UserError(f"report metric {cfg.metric!r} reduces evaluation returns (over='returns'), not "
                        f"per-seed scores; the report's statistic is one of: {', '.join(over_seeds)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ctx = ReportContext(data, cfg, out, metrics, tuple(names), build_sections=sections,
                        build_figures=all_figures, registry=registry)
    if cfg.videos:
        from qarl_bench.report import videos

        runs = []
        for run in map(Path, run_dirs):
            name = _run_name(run)
            runs.append((name, run.parent if run.is_file() else run,
                         {t.id for t in data.trials if t.run == name and t.done}))
        ctx.videos = videos.film(runs, out, log or (lambda line: print(line, file=sys.stderr)))
    written = set()
    for name in names:
        written.update(registry.get("reporter", name).write(ctx))
    written.update(str(out / v["file"]) for v in ctx.videos)
    return sorted(Path(p) for p in written)
