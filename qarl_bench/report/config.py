"""The report's settings (the suite's ``report:`` block; stored in the run's meta under "report")."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, PositiveInt

from qarl_bench.api import Params, added_option


class ReportConfig(Params):
    """How results are aggregated and which outputs are written."""

    reference: str = Field(
        "sac",
        description="algorithm label that scores are normalised to (its mean nominal return per "
        "environment) and that the probability of improvement compares against",
    )
    normalise: Literal["nominal", "same-measure"] = added_option(
        "nominal", "what the normalised table divides each measure by: the reference's mean "
        "nominal return (one scale per environment for every measure), or the reference's mean of "
        "the same measure (e.g. sweep mean by the reference's sweep mean: relative robustness)"
    )
    metric: str = Field("iqm", description="the aggregate over seeds shown in the tables (a metric)")
    cvar: float = Field(0.1, gt=0, le=1, description="CVaR level: the worst fraction of points averaged")
    bootstrap: PositiveInt = Field(
        2000, le=1_000_000, description="bootstrap resamples per confidence interval"
    )
    confidence: float = Field(0.95, gt=0, lt=1, description="coverage of the confidence intervals")
    bootstrap_seed: int = Field(0, description="seed of the bootstrap, so reports are reproducible")
    formats: tuple[str, ...] | None = Field(
        None, description="reporters to run, e.g. [markdown, csv] (default: every default reporter)"
    )
    band_min_seeds: PositiveInt = Field(
        5,
        description="learning-curve and sweep bands are bootstrap CIs of the mean from this many "
        "seeds on, the min-max over seeds below it",
    )
    dpi: PositiveInt = Field(100, le=1200, description="resolution of the figures")
