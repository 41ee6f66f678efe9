"""Built-in reporters: the outputs of ``qarl-bench report`` (index.md, index.html, results.csv,
summary.tex, figures/*.png). Each is a component, so a plugin can add another the same way."""

from __future__ import annotations

from qarl_bench.api import ReporterComponent
from qarl_bench.hookspecs import hookimpl
from qarl_bench.report import formats

REPORTERS = (
    ("markdown", "index.md: the tables and linked figures", formats.write_markdown),
    ("html", "index.html: one self-contained page, figures embedded", formats.write_html),
    ("csv", "results.csv: one row per (trial, evaluation point)", formats.write_csv),
    ("latex", "summary.tex: the tables for a paper (booktabs)", formats.write_latex),
    ("figures", "figures/*.png: curves, sweeps, grids, curriculum, aggregate", formats.write_figures),
)


@hookimpl
def register_reporters(registry):
    for name, description, write in REPORTERS:
        registry.add_reporter(ReporterComponent(name=name, description=description, write=write))
