"""benchmarks/compare_quick.py on small synthetic results.csv files: digits compared only where the
instruction sets match, trial ids and rows always, a readable diff and exit 1 on a difference."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "compare_quick.py"
COLUMNS = ["suite", "profile", "environment", "algorithm", "curriculum", "seed", "trial_id",
           "evaluation", "parameter_1", "value_1", "parameter_2", "value_2", "return_mean",
           "return_std", "episodes", "point", "status", "run"]


def rows(shift: float = 0.0, trials=("t0", "t1")) -> list[dict]:
    out = []
    for i, tid in enumerate(trials):
        base = dict.fromkeys(COLUMNS, "")
        base.update(suite="mujoco", profile="quick", environment="cartpole-swingup",
                    algorithm="sac", seed=str(i), trial_id=tid, episodes="3", status="done",
                    run="mujoco-quick")
        out.append({**base, "evaluation": "nominal", "point": "0",
                    "return_mean": repr(100.0 + i + shift), "return_std": "1.5"})
        out.append({**base, "evaluation": "sweep", "point": "0", "parameter_1": "pole_mass",
                    "value_1": "0.05", "return_mean": repr(90.0 + i), "return_std": "2.5"})
    return out


def folder(path: Path, data: list[dict], vector: str | None) -> Path:
    path.mkdir(parents=True)
    with (path / "results.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, COLUMNS)
        writer.writeheader()
        writer.writerows(data)
    host = {"cpus": 2} if vector is None else {"instruction_set": {"vector": vector}}
    (path / "manifest.json").write_text(json.dumps({"host": host}))
    return path


def run(fresh: Path, committed: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), str(fresh), str(committed)],
                          capture_output=True, text=True, timeout=60)


def test_equal_to_the_digit(tmp_path):
    result = run(folder(tmp_path / "a", rows(), "avx2"), folder(tmp_path / "b", rows(), "avx2"))
    assert result.returncode == 0, result.stdout
    assert "4 rows of 2 trials equal; digits compared in 4 rows" in result.stdout


def test_a_last_digit_differs_on_the_same_instruction_set(tmp_path):
    result = run(folder(tmp_path / "a", rows(shift=1e-12), "avx2"),
                 folder(tmp_path / "b", rows(), "avx2"))
    assert result.returncode == 1
    assert "2 of 4 row(s) differ in their digits" in result.stdout
    assert "trial_id=t0 evaluation=nominal point=0" in result.stdout
    assert "return_mean: committed '100.0', fresh '100.000000000001'" in result.stdout


def test_other_instruction_set_compares_ids_and_rows_and_says_why(tmp_path):
    result = run(folder(tmp_path / "a", rows(shift=0.5), "avx512"),
                 folder(tmp_path / "b", rows(), "avx2"))
    assert result.returncode == 0, result.stdout
    assert "digits NOT compared: the instruction sets differ (committed avx2, fresh avx512)" in \
        result.stdout
    unknown = run(folder(tmp_path / "c", rows(shift=0.5), "avx2"),
                  folder(tmp_path / "d", rows(), None))
    assert unknown.returncode == 0
    assert "the committed manifest records no instruction set" in unknown.stdout


def test_other_trials_or_rows_fail_whatever_the_instruction_set(tmp_path):
    result = run(folder(tmp_path / "a", rows(trials=("t0", "t9")), "avx512"),
                 folder(tmp_path / "b", rows(), "avx2"))
    assert result.returncode == 1
    assert "trial ids differ: only committed ['t1'], only fresh ['t9']" in result.stdout
    assert "2 row(s) only in the committed results.csv, first: trial_id=t1" in result.stdout


def test_a_missing_file_is_one_line_and_exit_2(tmp_path):
    result = run(tmp_path / "nowhere", folder(tmp_path / "b", rows(), "avx2"))
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "results.csv" in result.stderr
