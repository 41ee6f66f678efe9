"""The report: aggregate one or more run stores into Markdown, HTML, CSV, LaTeX and PNG figures."""

from typing import Any

from qarl_bench.suite.schema import ReportConfig

__all__ = ["ReportConfig", "write_report"]


def __getattr__(name: str) -> Any:
    # The writer needs scipy and matplotlib; ``validate`` only needs the config: import it when asked.
    if name == "write_report":
        from qarl_bench.report.write import write_report

        return write_report
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
