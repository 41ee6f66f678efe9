"""A run folder as users handle it: copied without its symlinks (``cp -rL``) it still resumes; a store
that is not a database is one clear line, exit 2, for ``run`` as for ``report``."""

import shutil
import sqlite3
import textwrap

from qarl_bench.cli import main

SUITE = textwrap.dedent("""
    name: s
    seeds: 1
    budget: {iterations: 2, episodes_per_phase: 1, horizon: 20, checkpoint_every: 1}
    environments: [cartpole-swingup]
    algorithms: [random]
    evaluation: {episodes: 1, sweeps: false, grid: false, curve_episodes: 1}
""")


def test_a_copy_without_symlinks_resumes(tmp_path, capsys):
    suite = tmp_path / "s.yaml"
    suite.write_text(SUITE)
    run = tmp_path / "run"
    assert main(["run", str(suite), "--out", str(run), "--executor", "inline", "--plain"]) == 0
    copy = tmp_path / "copy"
    shutil.copytree(run, copy, symlinks=False)  # what cp -rL does: every link becomes a file
    (trial,) = (copy / "trials").iterdir()
    assert (trial / "checkpoint.pt").is_file() and not (trial / "checkpoint.pt").is_symlink()
    db = sqlite3.connect(copy / "results.sqlite")
    with db:
        db.execute("UPDATE trials SET status = 'failed'")  # so that the resume runs it again
    db.close()
    capsys.readouterr()
    assert main(["run", str(suite), "--out", str(copy), "--executor", "inline", "--plain",
                 "--rerun-failed"]) == 0, capsys.readouterr().err
    assert (trial / "checkpoint.pt").is_symlink() and (trial / "checkpoint.pt").exists()


def test_a_garbage_store_is_one_line_for_run_and_report(tmp_path, capsys):
    suite = tmp_path / "s.yaml"
    suite.write_text(SUITE)
    run = tmp_path / "run"
    run.mkdir()
    (run / "results.sqlite").write_bytes(b"not a database, " * 100)
    for argv in (["run", str(suite), "--out", str(run), "--executor", "inline", "--plain"],
                 ["report", str(run), "--out", str(tmp_path / "report")]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and str(run / "results.sqlite") in err[0], err
        assert "Traceback" not in err[0]
