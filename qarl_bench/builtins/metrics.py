"""Built-in aggregate metrics over per-seed scores: mean, median and interquartile mean.

Each function reduces the last axis, so a (n_seeds,) array gives a float and the bootstrap can pass
all its replicates, shape (reps, n), in one call.
"""

from __future__ import annotations

from qarl_bench.api import MetricComponent
from qarl_bench.hookspecs import hookimpl
from qarl_bench.report import aggregate


@hookimpl
def register_metrics(registry):
    for name, (fn, description) in aggregate.METRICS.items():
        registry.add_metric(MetricComponent(name=name, description=description, fn=fn))
