"""The report's settings (the suite's ``report:`` block; stored in the run's meta under "report").
The model lives with the suite's schema, which validates it at validate time."""

from qarl_bench.suite.schema import ReportConfig

__all__ = ["ReportConfig"]
