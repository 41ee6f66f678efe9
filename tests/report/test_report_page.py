"""What the page tells a reader beyond the numbers: the setup and a budget warning, honest precision
(too few seeds, IQM equal to the mean, every empty cell explained, weak best responses flagged),
costs, and a summary.tex that compiles within the page."""

from __future__ import annotations

import json
import re
import shutil
import sqlite3
import subprocess

import pytest

from qarl_bench.report import ReportConfig, write_report

from .test_report_write import md_row, md_table

MANIFEST = {
    "suite": "mujoco", "profile": "quick", "suite_file": "nowhere/mujoco.yaml",
    "resolved_suite": {"description": "QARL paper study on the dm_control suite"},
    "versions": {"python": "3.11.7", "qarl_bench": "0.1.0", "torch": "2.13.0"},
    "git_commit": "0123456789abcdef-dirty",
    "host": {"platform": "Linux-x86_64", "cpus": 2},
    "created": "2026-12-17T07:00:00Z", "updated": "2026-12-17T07:20:00Z", "runs": 2,
    "profile_budgets": {
        "default": {"seeds": 5, "budget": {"iterations": 200, "episodes_per_phase": 5,
                                           "horizon": 500}},
        "paper": {"seeds": 5, "budget": {"iterations": 200, "episodes_per_phase": 5,
                                         "horizon": 500},
                  "evaluation": {"episodes": 20}, "sweep_points": [11]},
        "quick": {"seeds": 3, "budget": {"iterations": 8, "episodes_per_phase": 2,
                                         "horizon": 500}}},
}
CONFIG = {"budget": {"iterations": 8, "episodes_per_phase": 2, "horizon": 500, "checkpoint_every": 2},
          "evaluation": {"episodes": 3, "deterministic": True, "best_response": {"steps": 3000}}}


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory, registry):
    """The hand-written store as a quick run: its manifest and trial configs, CPU time, and two
    qarl seeds whose best response is too weak (above their nominal return)."""
    from .conftest import write_store

    root = tmp_path_factory.mktemp("quick")
    run = root / "mujoco-quick"
    run.mkdir()
    write_store(run / "results.sqlite")
    db = sqlite3.connect(run / "results.sqlite")
    db.execute("INSERT INTO meta VALUES ('manifest', ?)", (json.dumps(MANIFEST),))
    db.execute("UPDATE trials SET config = ?, cpu_s = 11.0, wall_s = 20.0, started = 1797490800.0"
               " + seed * 60", (json.dumps(CONFIG),))
    db.execute("UPDATE evaluations SET return_mean = return_mean + 100 WHERE kind = 'best_response'"
               " AND trial_id IN ('cartpole-swingup-qarl-0', 'cartpole-swingup-qarl-1')")
    db.commit()
    db.close()
    out = root / "report"
    write_report([run], out, ReportConfig(bootstrap=50), registry=registry)
    return out


def test_the_page_states_the_setup_and_warns_about_the_budget(quick_report):
    md = (quick_report / "index.md").read_text()
    setup = md[md.index("## Setup"):md.index("## Overview")]
    assert "> **Warning.** Run mujoco-quick (profile quick) trains 1.6% of the environment steps" in setup
    assert "they do not rank the algorithms" in setup and "3 seeds instead of 5" in setup
    # the evaluation is reduced too, and the weak best responses (2 qarl seeds) are named
    assert "Its evaluation is reduced too: 3 episodes per point against 20, 2/3-point sweeps " \
        "against 11." in setup
    assert "In 2 of 6 seeds the best response scored above the nominal return" in setup
    assert "Suite: QARL paper study on the dm_control suite." in setup
    assert "8 iterations, 2 episodes per training phase, horizon 500 steps" in setup
    assert "measured per finished trial: 4,000 environment steps" in setup
    assert "3 episodes per point and seed (deterministic" in setup
    assert "best response: a fresh adversary trained 3,000 env steps" in setup
    assert "commit 0123456789abcdef with uncommitted changes (-dirty)" in setup
    assert "torch 2.13.0" in setup
    assert ("its store records no invocations (written before they were): the commit and argv "
            "above are its latest invocation's, of 2; which code trained or evaluated each trial "
            "is not recorded.") in setup
    html = (quick_report / "index.html").read_text()
    assert '<div class="warning"><b>Warning.</b> Run mujoco-quick' in html


def test_no_warning_for_the_paper_profile(tmp_path, registry, make_store):
    run = tmp_path / "mujoco-paper"
    run.mkdir()
    make_store(run / "results.sqlite", profile="paper")
    db = sqlite3.connect(run / "results.sqlite")
    db.execute("INSERT INTO meta VALUES ('manifest', ?)",
               (json.dumps({**MANIFEST, "profile": "paper"}),))
    db.commit()
    db.close()
    write_report([run], tmp_path / "out", ReportConfig(bootstrap=20, formats=("markdown",)),
                 registry=registry)
    assert "Warning" not in (tmp_path / "out" / "index.md").read_text()


def test_three_seeds_show_their_range_labelled_once_per_caption(quick_report):
    md = (quick_report / "index.md").read_text()
    results = md_table(md, "Returns per environment and algorithm")
    # walker-walk sac: seeds 200, 210, 220 (their IQM is their mean); rarl: seeds 180 and 190
    assert md_row(results, "walker-walk", "sac")[3] == "210.0 (200.0 to 220.0)"
    assert md_row(results, "walker-walk", "rarl")[3] == "185.0 (180.0 to 190.0)"
    assert "[" not in " ".join(md_row(md_table(md, "Robustness sweeps"), "walker-walk", "friction",
                                      "qarl"))
    start = md.index("**Returns per environment and algorithm.**")
    caption = md[start:md.index("\n", start)]
    assert caption.count("(a to b) is the range of the seeds' values") == 1
    assert "not a confidence interval: below 6 seeds per environment" in caption
    assert "75.0% at 3 seeds" in caption  # 1 - 2 / 2**3
    assert "bootstrap confidence interval (" not in caption  # no cell of it has one
    assert "too few seeds for an interval" not in md


def test_three_seeds_compare_by_an_exact_rank_test(quick_report):
    from scipy.stats import mannwhitneyu

    md = (quick_report / "index.md").read_text()
    table = md_table(md, "Exact rank tests against sac")
    row = md_row(table, "qarl", "walker-walk", "nominal")
    # qarl 240, 250, 260 against sac 200, 210, 220: every pair higher
    p = mannwhitneyu([240, 250, 260], [200, 210, 220], method="exact").pvalue
    assert row[3:7] == ["3 vs 3", "1.00", f"{p:.3f}", f"{p:.3f}"]
    assert row[7] == "40.00 [20.00, 60.00] (90.0%)"  # 3 against 3 cannot reach 95%
    assert md_row(table, "qarl", "all", "nominal")[3] == "6 vs 6"
    assert "Probability of improvement over sac" not in md


def test_iqm_equal_to_the_mean_is_said(quick_report):
    md = (quick_report / "index.md").read_text()
    assert "With at most 3 seeds per cell the IQM trims nothing" in md
    assert "here it equals the mean" in md_table(md, "Nominal return: every statistic") or \
        "here it equals the mean" in md[md.index("**Nominal return: every statistic.**"):][:2000]


def test_every_dash_is_explained(quick_report):
    md = (quick_report / "index.md").read_text()
    start = md.index("**Returns per environment and algorithm.**")
    caption = md[start:md.index("\n", start)]
    assert "vs adversary: sac (no trained adversary to evaluate against)" in caption
    assert ("vs best response: rarl, sac (no best response trained (evaluation.best_response not "
            "set))") in caption
    for title in ("Returns per environment and algorithm", "Exact rank tests against sac",
                  "Scores normalised to sac", "Trials"):
        start = md.index(f"**{title}.**")
        caption, table = md[start:md.index("\n", start)], md_table(md, title)
        if "| – |" in table or "| –" in table:
            assert "– marks no value:" in caption, title


def test_weak_best_responses_are_flagged_beside_the_number(quick_report):
    md = (quick_report / "index.md").read_text()
    results = md_table(md, "Returns per environment and algorithm")
    cell = md_row(results, "cartpole-swingup", "qarl")[5]
    assert cell.endswith("† 2 of 3 above nominal"), cell
    assert "†" not in md_row(results, "walker-walk", "qarl")[5]
    assert "too weak to count as one" in md


def test_costs_include_evaluation_cpu_and_each_start(quick_report):
    md = (quick_report / "index.md").read_text()
    trials = md_table(md, "Trials")
    assert trials.splitlines()[0] == ("| environment | algorithm | done | missing | seeds done | "
                                      "env steps | updates | wall s | of which evaluation s | "
                                      "CPU s | started (UTC) |")
    # the curves' last point is at 9 s of wall time (iteration 3); the trial's 20 s include the rest
    assert md_row(trials, "walker-walk", "sac")[7:] == ["20.0", "11.0", "11.0", "2026-12-17 07:00"]


def _compile(tex_dir, engine):
    (tex_dir / "doc.tex").write_text(
        "\\documentclass{article}\n\\usepackage[T1]{fontenc}\n\\usepackage{booktabs,tabularx,array}"
        "\n\\begin{document}\n\\input{summary}\n\\end{document}\n")
    return subprocess.run([engine, "-interaction=nonstopmode", "-halt-on-error", "doc.tex"],
                          cwd=tex_dir, capture_output=True, text=True, timeout=240)


def test_summary_tex_compiles_within_the_text_width(quick_report, tmp_path):
    engine = shutil.which("pdflatex") or shutil.which("lualatex")
    if engine is None:
        pytest.skip("no LaTeX engine (pdflatex, lualatex) installed")
    shutil.copy(quick_report / "summary.tex", tmp_path / "summary.tex")
    result = _compile(tmp_path, engine)
    log = (tmp_path / "doc.log").read_text(errors="replace")
    assert result.returncode == 0, log[-3000:]
    assert not re.findall(r"Overfull \\hbox \((\d+\.\d+)pt", log), \
        [line for line in log.splitlines() if "Overfull" in line]
