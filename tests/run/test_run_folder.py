"""A run folder as users handle it: copied without its symlinks (``cp -rL``) it still resumes; a store
that is not a database is one clear line, exit 2, for ``run`` as for ``report``."""

import shutil
import sqlite3
import textwrap

import pytest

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


def _stored_trials(folder, evaluation_ids, profile="p", plan=None):
    """A run folder whose store holds trials t0, t1, ... with the given evaluation ids."""
    from types import SimpleNamespace

    from qarl_bench.store import RunFolder

    store = RunFolder(folder).open_store()
    trials = [SimpleNamespace(id=f"t{i}", suite="s", profile=profile, env_id="e", algorithm_label="a",
                              curriculum_label="", seed=i,
                              to_json=lambda e=e, i=i: {"id": f"t{i}", "evaluation_id": e})
              for i, e in enumerate(evaluation_ids)]
    store.add_trials(trials)
    store.set_meta("profile", profile)
    store.set_meta("plan_trials", plan if plan is not None else [t.id for t in trials])
    store.close()


def test_the_store_reads_its_trials_and_the_guard_asks_it(tmp_path):
    from types import SimpleNamespace

    from qarl_bench.errors import UserError
    from qarl_bench.run.guard import siblings
    from qarl_bench.store import RunFolder

    _stored_trials(tmp_path / "s-same", ["e0", "e1"], profile="same")
    _stored_trials(tmp_path / "s-other", ["e0", "changed"], profile="other")
    _stored_trials(tmp_path / "s-part", ["e0"], profile="part")
    (tmp_path / "s-garbage").mkdir()
    (tmp_path / "s-garbage" / "results.sqlite").write_bytes(b"not a database at all" * 50)
    plan = SimpleNamespace(suite="s", trials=[SimpleNamespace(id="t0", evaluation_id="e0"),
                                              SimpleNamespace(id="t1", evaluation_id="e1")])
    found = {s.folder.name: (s.profile, s.shared, s.same_study)
             for s in siblings(plan, tmp_path / "s-new")}
    assert found == {"s-same": ("same", 2, True), "s-other": ("other", 2, False),
                     "s-part": ("part", 1, False)}

    run = RunFolder(tmp_path / "s-same")
    store = run.open_store()
    try:
        records = store.trial_records()
        assert {i: (r.status, r.evaluation_id) for i, r in records.items()} == \
            {"t0": ("pending", "e0"), "t1": ("pending", "e1")}
        with store.db:
            store.db.execute("UPDATE trials SET config = '{not json' WHERE id = 't1'")
        with pytest.raises(UserError, match=r"results\.sqlite: table trials, row id 't1', column "
                                            r"config: not a JSON object"):
            store.trial_records()
        assert store.trial_records(strict=False)["t1"].config == {}
    finally:
        store.close()
    # one unreadable configuration leaves the guard's answer for the others
    assert [(s.folder.name, s.shared) for s in siblings(plan, tmp_path / "s-new")
            if s.folder.name == "s-same"] == [("s-same", 2)]


def test_the_run_folder_spells_the_documented_layout(tmp_path):
    from qarl_bench.store import RunFolder

    run = RunFolder(tmp_path)
    assert run.store == tmp_path / "results.sqlite" and run.manifest == tmp_path / "manifest.json"
    assert run.lock_path == tmp_path / ".lock" and run.manifest_tmp == tmp_path / "manifest.tmp"
    assert run.checkpoint("g") == tmp_path / "groups" / "g" / "checkpoint.pt"
    link, target = run.group_link("t", "g", "log.txt")
    assert link == tmp_path / "trials" / "t" / "log.txt"
    assert (link.parent / target).resolve() == (tmp_path / "groups" / "g" / "log.txt").resolve()
    assert run.group_of("t") is None
    run.group_marker("t").parent.mkdir(parents=True)
    run.group_marker("t").write_text("g\n")
    assert run.group_of("t") == "g"
