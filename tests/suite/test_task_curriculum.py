"""Per-task curriculum settings (``curriculum: {xi: ...}`` on an environment) and the warning for a
threshold the environment cannot pay."""

import textwrap
from pathlib import Path

import pytest

from qarl_bench.cli import main
from qarl_bench.suite.resolve import resolve_file

SUITES = Path(__file__).parents[2] / "suites"

SUITE = textwrap.dedent("""\
    name: per-task
    seeds: 1
    budget: {iterations: 2, episodes_per_phase: 1, horizon: 500}
    environments:
      - cartpole-swingup
      - {preset: hopper-hop, curriculum: {xi: 1}}
    curricula:
      shared: {name: self-paced-gamma}
      mine: {name: self-paced-gamma, xi: 7}
    algorithms:
      - {name: qarl, label: qarl, curriculum: shared}
      - {name: qarl, label: own, curriculum: mine}
      - force-curriculum
      - {name: qarl, label: abl, curriculum: [{name: reduced-sampling}, {name: point}, {name: linear}]}
""")


def write(tmp_path, text):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return path


def xis(plan):
    return {(t.env_id, t.algorithm_label): t.curriculum_params.get("xi") for t in plan.trials}


def test_every_teacher_of_a_task_takes_its_xi_unless_its_entry_sets_one(tmp_path):
    got = xis(resolve_file(write(tmp_path, SUITE)))
    assert got[("hopper-hop", "qarl")] == 1 and got[("cartpole-swingup", "qarl")] == 10
    assert got[("hopper-hop", "force-curriculum")] == 1
    assert got[("cartpole-swingup", "force-curriculum")] == 10
    assert got[("hopper-hop", "abl[reduced-sampling]")] == 1 and got[("hopper-hop", "abl[point]")] == 1
    assert got[("hopper-hop", "abl[linear]")] is None  # linear has no threshold: nothing to set
    assert got[("hopper-hop", "own")] == 7 and got[("cartpole-swingup", "own")] == 7


def test_the_setting_changes_only_the_trials_it_changes(tmp_path):
    """Stating the default on the environment gives the same trials (ids included) as not stating it."""
    plain = resolve_file(write(tmp_path, SUITE.replace("curriculum: {xi: 1}", "curriculum: {}")))
    same = resolve_file(write(tmp_path, SUITE.replace("curriculum: {xi: 1}", "curriculum: {xi: 10}")))
    changed = resolve_file(write(tmp_path, SUITE))
    assert [t.id for t in plain.trials] == [t.id for t in same.trials]
    moved = {(t.env_id, t.algorithm_label) for t, u in zip(plain.trials, changed.trials, strict=True)
             if t.id != u.id}
    assert moved == {("hopper-hop", a) for a in ("qarl", "force-curriculum", "abl[reduced-sampling]",
                                                   "abl[point]")}


def test_an_unknown_setting_is_located(tmp_path, capsys):
    path = write(tmp_path, SUITE.replace("curriculum: {xi: 1}", "curriculum: {xii: 1}"))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:6:39: unknown key 'xii' (did you mean 'xi'?)" in err, err


def test_xi_out_of_reach_is_a_located_warning(tmp_path, capsys):
    text = SUITE.replace("curriculum: {xi: 1}", "curriculum: {xi: 100}").replace("xi: 7", "xi: 150")
    path = write(tmp_path, text)
    assert main(["validate", str(path)]) == 0
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert "ok" in captured.out
    # the environment's xi, once per kind of teacher that takes it; the entry's own xi, on both tasks
    at_env = [line for line in lines if line.startswith(f"{path}:6:43: warning: xi = 100 ")]
    assert len(at_env) == 3 and all("'hopper-hop'" in line for line in at_env)
    assert sum(line.startswith(f"{path}:9:38: warning: xi = 150 ") for line in lines) == 2
    assert all(": warning: " in line and "99.34" in line for line in lines), lines
    assert len(lines) == 5


def test_the_default_xi_out_of_reach_is_located_at_the_algorithm(tmp_path, capsys):
    """A horizon of 10 pays at most 9.56: the default xi of 10 is out of reach."""
    text = SUITE.replace("horizon: 500", "horizon: 10").replace("xi: 7", "xi: 5")
    path = write(tmp_path, text)
    assert main(["validate", str(path)]) == 0
    lines = capsys.readouterr().err.strip().splitlines()
    assert any(line.startswith(f"{path}:11:5: warning: xi = 10 ") and "'cartpole-swingup'" in line
               for line in lines), lines  # the qarl entry's default
    assert any(line.startswith(f"{path}:13:5: warning: xi = 10 ") for line in lines), lines
    assert not any("hopper-hop" in line for line in lines)  # its xi is 1


def test_no_warning_where_the_bound_is_unknown_or_reached(tmp_path, capsys):
    text = textwrap.dedent("""\
        name: far
        budget: {iterations: 2, episodes_per_phase: 1, horizon: 500}
        environments:
          - {preset: gym-hopper-torso, curriculum: {xi: 1000}}
          - {preset: quadruped-navigation-wind, curriculum: {xi: 100}}
        algorithms: [qarl]
    """)
    path = write(tmp_path, text)
    assert main(["validate", str(path)]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("suite", ["mujoco", "ablations", "navigation"])
def test_the_shipped_suites_state_reachable_per_task_thresholds(suite, capsys):
    path = SUITES / f"{suite}.yaml"
    assert main(["validate", str(path), "--profile", "paper"]) == 0
    assert capsys.readouterr().err == ""
    plan = resolve_file(path, "paper")
    for t in plan.trials:
        xi = t.curriculum_params.get("xi")
        if xi is None or t.curriculum_label.startswith("xi-"):
            continue  # no threshold, or the xi ablation's own
        expected = {"hopper-hop": 1, "quadruped-navigation-wind": 100}.get(t.env_id, 10)
        assert xi == expected, (t.env_id, t.algorithm_label, xi)
