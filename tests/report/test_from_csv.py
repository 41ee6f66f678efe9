"""A store rebuilt from a report's results.csv and manifest.json holds exactly what the CSV holds
(statuses, every point's mean, std and episodes) and nothing invented (no curves, no counters)."""

from __future__ import annotations

import csv
import json

import pytest

from qarl_bench.errors import UserError
from qarl_bench.report.data import load
from qarl_bench.report.from_csv import main, rebuild
from qarl_bench.report.write import write_report


@pytest.fixture
def report_dir(tmp_path, run_dir, registry):
    from qarl_bench.report import ReportConfig

    out = tmp_path / "report"
    write_report([run_dir], out, ReportConfig(bootstrap=10, formats=("csv",)), registry=registry)
    manifest = {"suite": "mujoco", "profile": "quick", "suite_file": "nowhere.yaml",
                "resolved_suite": {"budget": {"iterations": 8}, "evaluation": {"episodes": 3},
                                   "report": {"reference": "sac"}}}
    (out / "manifest.json").write_text(json.dumps(manifest))
    return out


def test_what_the_csv_holds_comes_back_exactly(report_dir, tmp_path):
    with (report_dir / "results.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    rebuild(report_dir, tmp_path / "rebuilt")
    data = load([tmp_path / "rebuilt"])
    statuses = {r["trial_id"]: r["status"] for r in rows}
    assert {t.id: t.status for t in data.trials} == statuses
    for r in rows:
        (found,) = [e for e in data.evaluations[r["trial_id"]]
                    if (e.kind, e.point) == (r["evaluation"], int(r["point"]))]
        assert repr(found.return_mean) == r["return_mean"]
        assert repr(found.return_std) == r["return_std"] and found.episodes == int(r["episodes"])
        assert found.returns == ()  # not in results.csv: not invented
    assert data.curves == {}
    assert all(t.env_steps is None and t.wall_s is None and t.finished is None for t in data.trials)
    assert data.trials[0].config == {"budget": {"iterations": 8}, "evaluation": {"episodes": 3}}
    assert data.runs[0][1]["rebuilt_from"]["rows"] == len(rows)


def test_refuses_to_overwrite_and_says_what_is_missing(report_dir, tmp_path):
    rebuild(report_dir, tmp_path / "rebuilt")
    with pytest.raises(UserError, match="exists"):
        rebuild(report_dir, tmp_path / "rebuilt")
    assert main([str(tmp_path / "nowhere"), str(tmp_path / "x")]) == 2
