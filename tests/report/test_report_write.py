"""write_report end to end on a hand-written store: files, CSV contract, missing trials, identical
bytes on a rewrite, one self-contained HTML page."""

from __future__ import annotations

import base64
import csv
import json
import re
import sqlite3

import numpy as np
import pytest

from qarl_bench.errors import UserError
from qarl_bench.report import ReportConfig, write_report
from qarl_bench.report.formats import latex_escape

# the fixture's seeds (2 or 3 per cell) get bootstrap intervals at 50%, the coverage [min, max] of
# 2 seeds reaches (aggregate.bootstrap_min_seeds)
FAST = ReportConfig(bootstrap=100, interval_min_seeds=2, confidence=0.5)
REQUIRED = ["suite", "profile", "environment", "algorithm", "curriculum", "seed", "trial_id",
            "evaluation", "parameter_1", "value_1", "parameter_2", "value_2", "return_mean",
            "return_std", "episodes"]
FIGURES = {"aggregate.png", "curves-cartpole-swingup.png", "curves-walker-walk.png",
           "curriculum-cartpole-swingup.png", "curriculum-walker-walk.png",
           "grid-cartpole-swingup.png", "grid-walker-walk.png",
           "sweep-cartpole-swingup-cart_mass.png", "sweep-cartpole-swingup-pole_mass.png",
           "sweep-walker-walk-friction.png", "sweep-walker-walk-torso_mass.png"}


@pytest.fixture(scope="module")
def report(shared_run_dir, registry, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    return out, write_report([shared_run_dir], out, FAST, registry=registry)


def md_table(text: str, title: str) -> str:
    """The Markdown lines of the table with this title (up to the next blank line)."""
    start = text.index(f"**{title}.**")
    body = text[start:].split("\n\n")[1]
    return body


def md_row(text: str, *first: str) -> list[str]:
    """The cells of the first Markdown table row whose first cells are these (or start so)."""
    for line in text.splitlines():
        if not line.startswith("|"):
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) >= len(first) and all(c.startswith(f) for c, f in zip(cells, first, strict=False)):
            return cells
    raise AssertionError(f"no row {first}")


def test_every_output_is_written(report):
    out, files = report
    on_disk = sorted(p for p in out.rglob("*") if p.is_file())
    assert files == on_disk
    names = {p.relative_to(out).as_posix() for p in files}
    assert {"index.md", "index.html", "results.csv", "summary.tex"} <= names
    assert {n.removeprefix("figures/") for n in names if n.startswith("figures/")} == FIGURES
    for p in files:
        assert p.stat().st_size > 0
    png = (out / "figures" / "aggregate.png").read_bytes()
    assert png.startswith(b"\x89PNG") and b"matplotlib" not in png  # no software stamp


def test_results_csv_contract_and_values(report, shared_run_dir):
    out, _ = report
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[: len(REQUIRED)] == REQUIRED
    db = sqlite3.connect(shared_run_dir / "results.sqlite")
    assert len(rows) == db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
    assert {r["evaluation"] for r in rows} == {"nominal", "adversary", "sweep", "grid",
                                               "best_response"}
    returns = json.loads(db.execute(
        "SELECT returns FROM evaluations WHERE trial_id='walker-walk-qarl-1' AND kind='grid'"
        " AND point=3").fetchone()[0])
    (row,) = [r for r in rows if r["trial_id"] == "walker-walk-qarl-1"
              and r["evaluation"] == "grid" and r["point"] == "3"]
    assert float(row["return_mean"]) == pytest.approx(np.mean(returns))
    assert float(row["return_std"]) == pytest.approx(np.std(returns))
    assert (row["parameter_1"], float(row["value_1"])) == ("torso_mass", 10.0)
    assert (row["parameter_2"], float(row["value_2"])) == ("friction", 0.7)
    assert (row["suite"], row["profile"], row["seed"], row["episodes"]) == ("mujoco", "quick",
                                                                           "1", "3")
    assert row["curriculum"] == "self-paced-gamma"
    nominal = [r for r in rows if r["evaluation"] == "nominal"]
    assert all(r["parameter_1"] == "" and r["value_1"] == "" for r in nominal)
    failed = [r for r in rows if r["trial_id"] == "walker-walk-rarl-2"]
    assert [r["status"] for r in failed] == ["failed"]
    assert rows == sorted(rows, key=lambda r: (r["environment"], r["algorithm"], int(r["seed"])))


def test_missing_trials_are_listed_and_not_counted(report):
    out, _ = report
    md = (out / "index.md").read_text()
    # walker-walk rarl: seeds 0 and 1 done (nominal 180, 190), seed 2 failed with a nominal row of
    # 200 that must not count, and must not count as zero either (that would give 123.3).
    results = md_table(md, "Returns per environment and algorithm")
    row = md_row(results, "walker-walk", "rarl")
    assert row[2] == "2" and row[3].startswith("185.0 [")
    # 3 finished seeds: IQM of 3 values is their mean: (200 + 210 + 220) / 3
    assert md_row(results, "walker-walk", "sac")[3].startswith("210.0 [")
    missing = md_table(md, "Failed or missing trials")
    assert len(missing.splitlines()) == 2 + 2
    failed = md_row(missing, "walker-walk", "rarl", "2", "failed")
    assert failed[-1] == "RuntimeError: simulation diverged"
    assert md_row(missing, "cartpole-swingup", "rarl", "2", "pending")
    trials = md_table(md, "Trials")
    assert md_row(trials, "cartpole-swingup", "rarl")[2:5] == ["2", "1", "0 1"]
    # the same quantity has the same interval in both tables that show it
    main = md_row(md_table(md, "Returns per environment and algorithm"), "walker-walk", "qarl")
    stats = md_table(md, "Nominal return: every statistic")
    assert stats.splitlines()[0] == "| environment | algorithm | n | iqm | mean | median |"
    assert md_row(stats, "walker-walk", "qarl")[3] == main[3]


def test_probability_of_improvement_and_normalised(report):
    out, _ = report
    md = (out / "index.md").read_text()
    # walker: every qarl seed beats every sac seed -> exactly 1
    poi = md_table(md, "Probability of improvement over sac")
    assert md_row(poi, "qarl", "walker-walk")[2].startswith("1.00 [1.00, 1.00]")
    # cartpole nominal: qarl {120,130,140} vs sac {100,110,120}: 8 wins + 1 tie of 9 -> 8.5/9
    assert md_row(poi, "qarl", "cartpole-swingup")[2].startswith(f"{8.5 / 9:.2f} [")
    # all: the mean over the two environments
    assert md_row(poi, "qarl", "all")[2].startswith(f"{(1 + 8.5 / 9) / 2:.2f} [")
    # normalised nominal of sac pools its own scores / its means: IQM of 6 values
    sac = md_row(md_table(md, "Scores normalised to sac"), "sac")
    assert sac[1].startswith("1.00 [") and sac[1].endswith("(2 env, n=6)")
    assert "Probability of improvement over sac" in md


def test_rewrite_gives_identical_bytes(report, shared_run_dir, registry, tmp_path):
    out, files = report
    again = write_report([shared_run_dir], tmp_path, FAST, registry=registry)
    assert [p.relative_to(tmp_path) for p in again] == [p.relative_to(out) for p in files]
    for a, b in zip(files, again, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_html_is_one_self_contained_page(report):
    out, _ = report
    page = (out / "index.html").read_text()
    assert page.startswith("<!DOCTYPE html>")
    assert "http://" not in page and "https://" not in page
    assert not re.search(r"""(src|href)=["'](?!data:|#)""", page)
    images = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(images) == len(FIGURES)
    assert base64.b64decode(images[-1]).startswith(b"\x89PNG")
    embedded = {base64.b64decode(i) for i in images}
    assert (out / "figures" / "aggregate.png").read_bytes() in embedded
    assert "<table" in page and "walker-walk" in page


def test_latex_tables(report):
    out, _ = report
    tex = (out / "summary.tex").read_text()
    assert tex.count(r"\begin{table*}") == tex.count(r"\end{table*}") >= 5
    assert tex.count(r"\toprule") == tex.count(r"\bottomrule") == tex.count(r"\begin{table*}")
    assert tex.count(r"\begin{tabularx}{\textwidth}") == tex.count(r"\begin{table*}")
    assert r"cart\_mass" in tex and "cart_mass" not in tex.replace(r"cart\_mass", "")
    assert latex_escape("a_b & 50% {x}") == r"a\_b \& 50\% \{x\}"


def test_settings_read_from_the_store(tmp_path, make_store, registry):
    run = tmp_path / "run"
    run.mkdir()
    make_store(run / "results.sqlite", report={"reference": "qarl", "formats": ["csv", "markdown"]})
    files = write_report([run], tmp_path / "out", registry=registry)
    assert sorted(p.name for p in files) == ["index.md", "results.csv"]
    md = (tmp_path / "out" / "index.md").read_text()
    # 3 seeds at the default 95%: the comparison is the exact rank test
    assert "Exact rank tests against qarl" in md and "![" not in md


def test_bad_settings_are_one_line_user_errors(tmp_path, run_dir, registry, make_store):
    with pytest.raises(UserError, match="did you mean 'html'"):
        write_report([run_dir], tmp_path / "a", {"formats": ["htm"]}, registry=registry)
    with pytest.raises(UserError, match="metric 'iqr'"):
        write_report([run_dir], tmp_path / "a", {"metric": "iqr"}, registry=registry)
    with pytest.raises(UserError, match="no run store"):
        write_report([tmp_path / "nowhere"], tmp_path / "a", registry=registry)
    bad = tmp_path / "bad"
    bad.mkdir()
    make_store(bad / "results.sqlite", report={"cvar": 2.0})
    with pytest.raises(UserError, match=r"report\.cvar"):
        write_report([bad], tmp_path / "b", registry=registry)


def test_no_reference_no_comparison(tmp_path, run_dir, registry):
    from qarl_bench.report.context import ReportContext
    from qarl_bench.report.data import load
    from qarl_bench.report.figures import aggregate_plot

    cfg = ReportConfig(bootstrap=50, reference="ppo", formats=("markdown",))
    write_report([run_dir], tmp_path, cfg, registry=registry)
    md = (tmp_path / "index.md").read_text()
    assert "'ppo' has no finished trial" in md
    assert "**Probability of improvement over" not in md and "**Scores normalised" not in md
    metrics = {n: registry.get("metric", n) for n in registry.names("metric")}
    ctx = ReportContext(load([run_dir], reference="ppo"), cfg, tmp_path, metrics, registry=registry)
    assert aggregate_plot(ctx) == []


def test_runs_combine_and_duplicates_count_once(tmp_path, run_dir, registry, make_store):
    other = tmp_path / "other-run"
    other.mkdir()
    make_store(other / "results.sqlite", suite="other")
    db = sqlite3.connect(other / "results.sqlite")
    for table, column in (("trials", "id"), ("evaluations", "trial_id"), ("curves", "trial_id")):
        db.execute(f"UPDATE {table} SET {column} = 'x-' || {column}")
    db.commit()
    db.close()
    cfg = ReportConfig(bootstrap=50, formats=("markdown", "csv"))
    write_report([run_dir, other, run_dir], tmp_path / "out", cfg, registry=registry)
    md = (tmp_path / "out" / "index.md").read_text()
    results = md_table(md, "Returns per environment and algorithm")
    assert md_row(results, "walker-walk", "sac")[2] == "6"  # 3 + 3, the repeated run read once
    assert md_row(results, "walker-walk", "rarl")[2] == "4"
    runs = md_table(md, "Runs")
    assert md_row(runs, "mujoco-quick", "mujoco")[3] == "18"
    assert md_row(runs, "other-run", "other")[3] == "18"
    with open(tmp_path / "out" / "results.csv", newline="") as f:
        assert {r["suite"] for r in csv.DictReader(f)} == {"mujoco", "other"}


def test_a_store_written_by_the_run_store_module(tmp_path, registry):
    store_module = pytest.importorskip("qarl_bench.store")
    from types import SimpleNamespace

    from qarl_bench.store import EvalRow

    store = store_module.Store(tmp_path / "run" / "results.sqlite")
    trials = [SimpleNamespace(id=f"t{s}", suite="s", profile="p", env_id="cartpole-swingup",
                              algorithm_label="sac", curriculum_label="", seed=s,
                              to_json=lambda: {}) for s in range(2)]
    store.add_trials(trials)
    for t in trials:
        store.add_curve(t.id, 0, {"env_steps": 10, "updates": 3, "wall_s": 1.0},
                        {"return/nominal": 1.0 + t.seed})
        store.add_evaluation(t.id, EvalRow("nominal", 0, None, None, None, None,
                                           (1.0 + t.seed, 3.0 + t.seed)))
        store.finish(t.id, True, None, {"env_steps": 10, "updates": 3, "wall_s": 1.0})
    store.close()
    cfg = ReportConfig(bootstrap=20, interval_min_seeds=2, confidence=0.5, formats=("markdown", "csv"))
    write_report([tmp_path / "run"], tmp_path / "out", cfg, registry=registry)
    md = (tmp_path / "out" / "index.md").read_text()
    assert md_row(md, "cartpole-swingup", "sac")[3].startswith("2.500 [")  # mean of 2.0 and 3.0


def test_numbers_keep_their_significant_digits():
    from qarl_bench.report.aggregate import Interval
    from qarl_bench.report.document import fmt

    assert fmt(Interval(250.04, 240.0, 260.0, 3, 1)) == "250.0 [240.0, 260.0]"
    assert fmt(Interval(1234.5, 1000.0, 1500.0, 3, 1)) == "1234 [1000, 1500]"
    assert fmt(Interval(0.000157, 0.0001, 0.0002, 2, 1)) == "0.000157 [0.000100, 0.000200]"
    assert fmt(Interval(-55.5, -60.25, -50.0, 2, 1)) == "-55.50 [-60.25, -50.00]"
    assert fmt(Interval(0.0, 0.0, 0.0, 2, 1)) == "0.0 [0.0, 0.0]"
    assert fmt(Interval(0.5, 0.25, 0.75, 4, 1), 2, n=5) == "0.50 [0.25, 0.75] (n=4)"
    assert fmt(Interval(float("nan"), float("nan"), float("nan"), 0, 0)) == "–"


def test_normalise_same_measure_divides_each_measure_by_the_references_own(
        shared_run_dir, registry, tmp_path):
    """Every measure of the reference itself scores about 1, and the caption says which scale."""
    cfg = ReportConfig(bootstrap=100, normalise="same-measure", interval_min_seeds=2, confidence=0.5,
                       formats=("markdown",))
    write_report([shared_run_dir], tmp_path, cfg, registry=registry)
    md = (tmp_path / "index.md").read_text()
    table = md_table(md, "Scores normalised to sac")
    sac = md_row(table, "sac")
    filled = [c for c in sac[1:] if c != "—" and c != "-"]
    assert filled and all(c.startswith("1.00 [") for c in filled), sac
    assert "mean of the same measure" in md and "normalise: same-measure" in md


def test_a_metric_over_returns_gets_every_nominal_episode(tmp_path, run_dir):
    """over='returns': fn sees (n_seeds, episodes) of the finished seeds, in its own table; it is
    neither a column of the per-seed statistics nor allowed as the report's statistic."""
    from qarl_bench.api import MetricComponent
    from qarl_bench.builtins import metrics, reporters
    from qarl_bench.registry import Registry
    from tests.report.conftest import SEEDS, nominal_returns

    seen = []

    def worst(returns):
        seen.append(returns.shape)
        return float(np.sort(returns, axis=None)[0])

    reg = Registry()
    metrics.register_metrics(registry=reg.registrar("tests"))
    reporters.register_reporters(registry=reg.registrar("tests"))
    reg.add("metric", MetricComponent("worst-episode", "the worst episode", worst, over="returns"))
    write_report([run_dir], tmp_path / "out", ReportConfig(bootstrap=50, formats=("markdown",)),
                 registry=reg)
    md = (tmp_path / "out" / "index.md").read_text()
    stats = md_table(md, "Nominal return: every statistic")
    assert "worst-episode" not in stats
    table = md_table(md, "Nominal return: per-episode statistics")
    expected = min(min(nominal_returns("cartpole-swingup", "qarl", s)) for s in SEEDS)
    assert md_row(table, "cartpole-swingup", "qarl") == ["cartpole-swingup", "qarl", "3", "3",
                                                          f"{expected:.1f}"]
    assert (2, 3) in seen and (3, 3) in seen  # rarl: one seed failed on walker, one pending on cartpole
    with pytest.raises(UserError, match="over='returns'"):
        write_report([run_dir], tmp_path / "b", {"metric": "worst-episode"}, registry=reg)


@pytest.mark.parametrize(("sql", "where"), [
    ("UPDATE trials SET seed='x' WHERE rowid=1", "table trials, row id '"),
    ("UPDATE evaluations SET returns='[1, 2' WHERE rowid=1", "table evaluations, row trial_id '"),
    ("UPDATE curves SET value='high' WHERE rowid=1", "table curves, row trial_id '"),
])
def test_a_bad_value_in_the_store_is_one_located_line_exit_2(tmp_path, run_dir, capsys, sql, where):
    from qarl_bench import cli

    with sqlite3.connect(run_dir / "results.sqlite") as db:
        db.execute(sql)
    assert cli.main(["report", str(run_dir), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"results.sqlite: {where}" in err[0] and " is not " in err[0], err
