"""The report: aggregate one or more run stores into Markdown, HTML, CSV, LaTeX and PNG figures."""

from qarl_bench.report.config import ReportConfig
from qarl_bench.report.write import write_report

__all__ = ["ReportConfig", "write_report"]
