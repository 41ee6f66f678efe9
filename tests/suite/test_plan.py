"""Trials are frozen, expanded environments x algorithms x seeds, with ids stable across processes."""

import json
import subprocess
import sys
import textwrap

import pytest

from qarl_bench.cli import main
from qarl_bench.errors import UserError
from qarl_bench.suite.plan import Trial
from qarl_bench.suite.resolve import resolve_file

SUITE = textwrap.dedent("""
    name: planned
    seeds: 3
    budget: {iterations: 2, episodes_per_phase: 1, horizon: 20}
    environments:
      - cartpole-swingup
      - dm_control: cheetah/run
        id: cheetah-pushed
        adversary: {bodies: {torso: [x, z]}, bound: 2.0}
    algorithms:
      - random
      - {name: random, label: lazy, params: {low: 0.0, high: 0.0}}
    exclude:
      - {environment: cheetah-pushed, algorithm: lazy, seed: [1, 2]}
    profiles:
      one: {seeds: 1, environments: [cheetah-pushed]}
""")


def write(tmp_path, text=SUITE):
    path = tmp_path / "planned.yaml"
    path.write_text(text)
    return path


def test_expansion_and_filters(tmp_path):
    plan = resolve_file(write(tmp_path))
    keys = {(t.env_id, t.algorithm_label, t.seed) for t in plan.trials}
    assert len(plan.trials) == 2 * 2 * 3 - 2
    assert ("cheetah-pushed", "lazy", 1) not in keys and ("cheetah-pushed", "lazy", 0) in keys
    assert len({t.id for t in plan.trials}) == len(plan.trials)
    pushed = next(t for t in plan.trials if t.env_id == "cheetah-pushed")
    assert pushed.environment.adversary.bound == 2.0


def test_profile_selects_base_entry(tmp_path):
    plan = resolve_file(write(tmp_path), profile="one")
    assert {t.env_id for t in plan.trials} == {"cheetah-pushed"}
    assert {t.seed for t in plan.trials} == {0}
    assert plan.trials[0].environment.adversary is not None


def test_id_identical_in_fresh_processes(tmp_path):
    path = write(tmp_path)
    code = ("from qarl_bench.suite.resolve import resolve_file; import sys; "
            "print(' '.join(t.id for t in resolve_file(sys.argv[1]).trials))")
    runs = {subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                           text=True, check=True, env={"PYTHONHASHSEED": seed, "MUJOCO_GL": "disable",
                                                        "PATH": "/usr/bin:/bin"}).stdout
            for seed in ("1", "2")}
    assert len(runs) == 1
    assert runs.pop().split() == [t.id for t in resolve_file(path).trials]


def test_changed_config_changes_id(tmp_path):
    a = resolve_file(write(tmp_path)).trials[0]
    b = resolve_file(write(tmp_path, SUITE.replace("horizon: 20", "horizon: 21"))).trials[0]
    assert a.id != b.id and a.seed == b.seed


def test_plan_prints_table_and_estimate(tmp_path, capsys):
    assert main(["plan", str(write(tmp_path))]) == 0
    out = capsys.readouterr().out
    assert "10 trials" in out and "env steps" in out


def test_a_stored_configuration_reads_back_typed_or_says_why_in_one_line(tmp_path):
    text = SUITE.replace("budget: {iterations: 2, episodes_per_phase: 1, horizon: 20}",
                         "budget: {iterations: 2, episodes_per_phase: 1, horizon: 20}\n"
                         "evaluation: {episodes: 3, grid: false}")
    trial = resolve_file(write(tmp_path, text)).trials[0]
    assert (trial.budget.iterations, trial.horizon, trial.evaluation.episodes) == (2, 20, 3)
    stored = json.loads(json.dumps(trial.to_json(), sort_keys=True))
    assert stored["evaluation"]["episodes"] == 3 and stored["budget"]["horizon"] == 20
    back = Trial.from_json(stored)
    assert back == trial and back.evaluation_id == trial.evaluation_id
    for broken, words in (({**stored, "evaluation": {**stored["evaluation"], "episodes": 0}},
                           "EvaluationConfig: episodes: Input should be greater than 0"),
                          ({k: v for k, v in stored.items() if k != "budget"}, "lacks 'budget'"),
                          ({**stored, "seed": 99}, "no longer gives its id")):
        with pytest.raises(UserError) as caught:
            Trial.from_json(broken)
        assert words in str(caught.value) and "\n" not in str(caught.value), str(caught.value)
