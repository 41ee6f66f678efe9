"""What every reporter is handed: the data, the settings, the output folder, and the tables and
figures (computed once, on first use, and shared by every output).

The context holds data only: the functions that compute the sections (``report.document``) and the
figures (``report.figures``) are given to it by ``write_report``, since both read the context.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from qarl_bench.api import MetricComponent
from qarl_bench.report import aggregate
from qarl_bench.report.data import ReportData
from qarl_bench.suite.schema import ReportConfig

if TYPE_CHECKING:
    from qarl_bench.registry import Registry


@dataclass(frozen=True)
class Table:
    key: str  # a short name (the LaTeX label)
    title: str
    caption: str
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    label_columns: int = 1  # the leading columns that name a row (the rest hold values)


@dataclass(frozen=True)
class Figure:
    name: str  # file name under figures/
    title: str
    caption: str
    png: bytes
    mpl: Any = field(default=None, compare=False, repr=False)  # the matplotlib Figure (tests read it)


@dataclass(frozen=True)
class Section:
    title: str
    text: tuple[str, ...] = ()
    tables: tuple[Table, ...] = ()
    figure_groups: tuple[str, ...] = ()  # keys of ReportContext.figures, rendered only when shown
    warnings: tuple[str, ...] = ()  # shown boxed, above the text


@dataclass
class ReportContext:
    data: ReportData
    config: ReportConfig
    out: Path
    metrics: dict[str, MetricComponent]  # the registered metrics, by name
    formats: tuple[str, ...] = ()
    build_sections: Callable[[ReportContext], list[Section]] | None = None
    build_figures: Callable[[ReportContext], dict[str, list[Figure]]] | None = None
    videos: list[dict] = field(default_factory=list)  # report: {videos: true}; see report.videos
    # where the stored trials' environments (their models, read for nominal values and weights) and
    # the suite's components (pricing a profile) come from: the report's caller's
    registry: Registry = field(kw_only=True, repr=False)
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def metric(self) -> aggregate.Metric:
        return self.metrics[self.config.metric].fn

    @property
    def min_seeds(self) -> int:
        """Seeds per environment from which a cell gets a bootstrap interval: ``interval_min_seeds``,
        and never fewer than the count whose [min, max] can reach the asked coverage of the median
        (``aggregate.bootstrap_min_seeds``: 6 at 95%), since a percentile bootstrap spans no more."""
        c = self.config
        return max(c.interval_min_seeds, aggregate.bootstrap_min_seeds(c.confidence))

    def interval(self, scores: np.ndarray, fn: aggregate.Metric, *key: str) -> aggregate.Interval:
        """A bootstrap interval whose draws depend only on the bootstrap seed and ``key``."""
        cfg = self.config
        rng = aggregate.rng_for(cfg.bootstrap_seed, *key)
        return aggregate.interval(scores, fn, cfg.bootstrap, cfg.confidence, rng)

    def improvement(self, x: np.ndarray, y: np.ndarray, *key: str) -> aggregate.Interval:
        cfg = self.config
        rng = aggregate.rng_for(cfg.bootstrap_seed, "improvement", *key)
        return aggregate.probability_of_improvement_interval(x, y, cfg.bootstrap, cfg.confidence,
                                                             rng)

    @cached_property
    def figures(self) -> dict[str, list[Figure]]:
        """Figures by section name, rendered once."""
        if self.build_figures is None:
            raise RuntimeError("this ReportContext was made without build_figures")
        return self.build_figures(self)

    @cached_property
    def sections(self) -> list[Section]:
        if self.build_sections is None:
            raise RuntimeError("this ReportContext was made without build_sections")
        return self.build_sections(self)

    def section_figures(self, section: Section) -> list[Figure]:
        return [f for group in section.figure_groups for f in self.figures.get(group, [])]

    def tables(self) -> list[Table]:
        return [t for s in self.sections for t in s.tables]
