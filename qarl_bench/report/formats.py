"""The report's outputs: Markdown, one self-contained HTML page, results.csv, LaTeX tables, PNGs.

Each ``write_*`` takes the ReportContext and returns the paths it wrote. Output depends only on the
stores' contents and the settings (no dates, no absolute paths), so rewriting gives the same bytes.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import math
from pathlib import Path

from qarl_bench.report.context import ReportContext, Section, Table

CSV_COLUMNS = (
    "suite", "profile", "environment", "algorithm", "curriculum", "seed", "trial_id", "evaluation",
    "parameter_1", "value_1", "parameter_2", "value_2", "return_mean", "return_std", "episodes",
    # beyond the contract's columns:
    "point", "status", "run",
)


def _title(ctx: ReportContext) -> str:
    suites = sorted({t.suite for t in ctx.data.trials if t.suite})
    return "qarl-bench report" + (f": {', '.join(suites)}" if suites else "")


def _write(path: Path, text: str) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(text.encode("utf-8"))  # bytes: no platform newline translation
    return str(path)


# --- Markdown ---------------------------------------------------------------------------------------


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def markdown_table(table: Table) -> list[str]:
    lines = [f"**{table.title}.** {table.caption}", ""]
    lines.append("| " + " | ".join(_md_cell(c) for c in table.columns) + " |")
    lines.append("|" + "|".join("---" for _ in table.columns) + "|")
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in table.rows]
    return lines + [""]


def write_markdown(ctx: ReportContext) -> list[str]:
    from qarl_bench.report import videos

    lines = [f"# {_title(ctx)}", ""]
    show_figures = "figures" in ctx.formats
    for section in ctx.sections:
        if section is _videos_before(ctx):
            lines += videos.markdown(ctx.videos)
        lines += [f"## {section.title}", ""]
        for warning in section.warnings:
            lines += [f"> **Warning.** {warning}", ""]
        for paragraph in section.text:
            lines += [paragraph, ""]
        for table in section.tables:
            lines += markdown_table(table)
        if show_figures:
            for fig in ctx.section_figures(section):
                lines += [f"![{fig.title}](figures/{fig.name})", "", f"*{fig.caption}*", ""]
    if _videos_before(ctx) is None:
        lines += videos.markdown(ctx.videos)
    return [_write(ctx.out / "index.md", "\n".join(lines).rstrip() + "\n")]


def _videos_before(ctx: ReportContext) -> Section | None:
    """The section the videos come before: the one after the results table (None: at the end)."""
    keys = [[t.key for t in s.tables] for s in ctx.sections]
    after = next((i for i, k in enumerate(keys) if "results" in k), None)
    return ctx.sections[after + 1] if after is not None and after + 1 < len(ctx.sections) else None


# --- HTML -------------------------------------------------------------------------------------------

CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 78em; padding: 0 1em;
       color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; } h2 { margin-top: 2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.6em 0 1.6em; font-size: 0.86em; }
caption { caption-side: top; text-align: left; padding-bottom: 0.4em; }
th, td { padding: 0.25em 0.7em; border-bottom: 1px solid #e4e4e4; text-align: left;
         white-space: nowrap; }
th { border-bottom: 2px solid #888; background: #f6f6f6; }
tr:hover td { background: #fafaf0; }
figure { margin: 1em 0 2em; } figure img { max-width: 100%; }
figcaption { font-size: 0.86em; color: #444; max-width: 60em; }
nav ul { columns: 2; }
.warning { border: 2px solid #c60; background: #fff4e5; padding: 0.6em 1em; margin: 1em 0; }
td.text { white-space: normal; min-width: 14em; max-width: 32em; }
"""
LONG_CELL = 48  # characters: a cell of running text (a claim, a test, a command) wraps


def _anchor(title: str) -> str:
    return "".join(ch if ch.isalnum() else "-" for ch in title.lower()).strip("-")


def html_table(table: Table) -> str:
    e = html.escape
    head = "".join(f"<th>{e(c)}</th>" for c in table.columns)
    def td(c: str) -> str:
        return f'<td class="text">{e(c)}</td>' if len(c) > LONG_CELL else f"<td>{e(c)}</td>"

    body = "\n".join("<tr>" + "".join(td(c) for c in row) + "</tr>" for row in table.rows)
    return (f'<table id="{e(table.key)}"><caption><b>{e(table.title)}.</b> {e(table.caption)}'
            f"</caption>\n<thead><tr>{head}</tr></thead>\n<tbody>\n{body}\n</tbody></table>")


def _html_section(ctx: ReportContext, section: Section) -> list[str]:
    e = html.escape
    parts = [f'<section id="{_anchor(section.title)}"><h2>{e(section.title)}</h2>']
    parts += [f'<div class="warning"><b>Warning.</b> {e(w)}</div>' for w in section.warnings]
    parts += [f"<p>{e(p)}</p>" for p in section.text]
    parts += [html_table(t) for t in section.tables]
    for fig in ctx.section_figures(section):
        data = base64.b64encode(fig.png).decode("ascii")
        parts.append(f'<figure id="{e(fig.name)}"><img alt="{e(fig.title)}" '
                     f'src="data:image/png;base64,{data}"><figcaption>{e(fig.caption)}'
                     "</figcaption></figure>")
    return parts + ["</section>"]


def write_html(ctx: ReportContext) -> list[str]:
    from qarl_bench.report import videos

    e, title = html.escape, _title(ctx)
    entries = [(_anchor(s.title), s.title) for s in ctx.sections]
    if ctx.videos:
        before = _videos_before(ctx)
        at = ctx.sections.index(before) if before is not None else len(entries)
        entries.insert(at, (videos.ANCHOR, "Videos"))
    toc = "".join(f'<li><a href="#{a}">{e(t)}</a></li>' for a, t in entries)
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f"<title>{e(title)}</title><style>{CSS}</style></head><body>",
             f"<h1>{e(title)}</h1>", f"<nav><ul>{toc}</ul></nav>"]
    for section in ctx.sections:
        if section is _videos_before(ctx):
            parts += videos.html(ctx.videos)
        parts += _html_section(ctx, section)
    if _videos_before(ctx) is None:
        parts += videos.html(ctx.videos)
    parts.append("</body></html>")
    return [_write(ctx.out / "index.html", "\n".join(parts) + "\n")]


# --- CSV --------------------------------------------------------------------------------------------


def _csv_value(x: object) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return "" if math.isnan(x) else repr(x)
    return str(x)


def write_csv(ctx: ReportContext) -> list[str]:
    """results.csv: one row per (trial, evaluation point), every trial that has any, sorted."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for t in ctx.data.trials:
        for r in ctx.data.evaluations.get(t.id, []):
            writer.writerow([_csv_value(x) for x in (
                t.suite, t.profile, t.environment, t.algorithm, t.curriculum, t.seed, t.id, r.kind,
                r.parameter_1, r.value_1, r.parameter_2, r.value_2, r.return_mean, r.return_std,
                r.episodes, r.point, t.status, t.run)])
    return [_write(ctx.out / "results.csv", buf.getvalue())]


# --- LaTeX ------------------------------------------------------------------------------------------

_LATEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
          "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
          "–": "--", "†": r"\textdagger{}", "<": r"\textless{}", ">": r"\textgreater{}", "×": r"$\times$"}


def latex_escape(text: str) -> str:
    return "".join(_LATEX.get(ch, ch) for ch in text)


def _fits(table: Table, char_pt: float, text_pt: float = 345.0, sep_pt: float = 4.0) -> bool:
    """Whether the table's narrowest layout fits the text width at ``char_pt`` points per character:
    the naming columns at their longest cell, the value columns (tabularx gives them one width) at
    the longest word of any."""
    def longest(i: int, words: bool) -> int:
        cells = [table.columns[i], *(r[i] for r in table.rows)]
        return max(len(w) for c in cells for w in (c.split() if words else [c]) or [""])

    labels = sum(longest(i, False) for i in range(table.label_columns))
    value_columns = range(table.label_columns, len(table.columns))
    values = len(value_columns) * max((longest(i, True) for i in value_columns), default=0)
    return (labels + values) * char_pt + sep_pt * len(table.columns) <= text_pt


def latex_table(table: Table) -> str:
    """One booktabs table as wide as the text: the naming columns at their width, the value
    columns (tabularx X) sharing the rest and wrapping, so that any number of them fits."""
    values = len(table.columns) - table.label_columns
    # \hspace{0pt}: the first word of a narrow cell may hyphenate too
    spec = "l" * table.label_columns + r">{\raggedright\arraybackslash\hspace{0pt}}X" * values
    size = r"\scriptsize" if _fits(table, 4.0) else r"\tiny"
    lines = [r"\begin{table*}[htbp]", r"\centering", size, r"\setlength{\tabcolsep}{2pt}",
             rf"\caption{{{latex_escape(table.title)}. {latex_escape(table.caption)}}}",
             rf"\label{{tab:{table.key}}}",
             r"\begin{tabularx}{\textwidth}{" + spec + "}", r"\toprule",
             " & ".join(latex_escape(c) for c in table.columns) + r" \\", r"\midrule"]
    previous = None
    for row in table.rows:
        if previous is not None and row[0] != previous:
            lines.append(r"\midrule")  # a rule between environments (or runs, algorithms)
        previous = row[0]
        lines.append(" & ".join(latex_escape(c) for c in row) + r" \\")
    lines += [r"\bottomrule", r"\end{tabularx}", r"\end{table*}", ""]
    return "\n".join(lines)


LATEX_PACKAGES = ("booktabs", "tabularx", "array")


def write_latex(ctx: ReportContext) -> list[str]:
    needs = ", ".join(LATEX_PACKAGES)
    head = [f"% {_title(ctx)}: summary tables. Needs \\usepackage{{{needs}}}; each table spans the",
            "% text width (table*: both columns of a two-column page).", ""]
    body = [latex_table(t) for t in ctx.tables()]
    return [_write(ctx.out / "summary.tex", "\n".join(head + body))]


# --- figures ----------------------------------------------------------------------------------------


def write_figures(ctx: ReportContext) -> list[str]:
    """figures/*.png; PNGs left there by an earlier report that this one does not make are removed."""
    folder = ctx.out / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for group in sorted(ctx.figures):
        for fig in ctx.figures[group]:
            path = folder / fig.name
            path.write_bytes(fig.png)
            written.append(str(path))
    for stale in sorted(folder.glob("*.png")):
        if str(stale) not in written:
            stale.unlink()
    return written
