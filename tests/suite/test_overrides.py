"""--set KEY=VALUE: suite values changed from the command line, validated and located like the file's."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from qarl_bench.errors import SuiteError, UserError
from qarl_bench.suite.overrides import parse
from qarl_bench.suite.resolve import resolve_file

SUITE = textwrap.dedent("""
    name: s
    seeds: 2
    budget: {iterations: 3, episodes_per_phase: 1, horizon: 20}
    profiles:
      quick: {seeds: 1}
    environments:
      - cartpole-swingup
      - preset: cartpole-balance
        robustness: {pole_mass: {points: 3}}
    algorithms:
      - sac
      - {name: rarl, params: {tau: 0.01}}
    evaluation: {episodes: 1, sweeps: false, grid: false}
""")


@pytest.fixture
def suite(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(SUITE)
    return path


def test_parse_paths_selectors_and_yaml_values():
    assert parse("budget.iterations=20") == (["budget", "iterations"], 20)
    assert parse("algorithms[qarl].params.lr=3e-4") == (["algorithms", ("qarl",), "params", "lr"], 3e-4)
    assert parse("seeds=[0, 3]") == (["seeds"], [0, 3])
    for bad in ("seeds", "=3", ".seeds=1", "a..b=1", "a.b.=1", "a=[1"):
        with pytest.raises(UserError, match=r"^--set "):
            parse(bad)


def test_an_override_wins_over_the_profile_and_changes_the_trial_ids(suite):
    base = resolve_file(suite, "quick")
    more = resolve_file(suite, "quick", overrides=["seeds=3", "budget.iterations=5"])
    assert len(base.trials) == 4 and len(more.trials) == 12
    assert {t.budget.iterations for t in more.trials} == {5}
    assert not {t.id for t in base.trials} & {t.id for t in more.trials}
    assert more.overrides == ("seeds=3", "budget.iterations=5")


def test_list_entries_by_id_and_plain_entries_become_mappings(suite):
    plan = resolve_file(suite, overrides=[
        "algorithms[rarl].params.tau=0.02", "algorithms[sac].params.tau=0.03",
        "environments[cartpole-balance].robustness.pole_mass.points=5"])
    taus = {t.algorithm: t.params["tau"] for t in plan.trials}
    assert taus == {"rarl": 0.02, "sac": 0.03}
    balance = next(t for t in plan.trials if t.env_id == "cartpole-balance")
    assert balance.environment.robustness["pole_mass"].points == 5


def test_errors_are_located_at_the_override(suite):
    with pytest.raises(SuiteError) as err:
        resolve_file(suite, overrides=["budget.iterations=many"])
    assert [str(p).split(": ")[0] for p in err.value.problems] == ["--set budget.iterations=many"]
    message = r"--set algorithms\[qral\]\.params\.tau=1: no entry 'qral'.*known: sac, rarl"
    with pytest.raises(UserError, match=message):
        resolve_file(suite, overrides=["algorithms[qral].params.tau=1"])


def test_cli_applies_overrides_and_the_manifest_records_them(suite, tmp_path):
    env = {**os.environ, "MUJOCO_GL": "disable"}

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "qarl_bench.cli", *args], cwd=tmp_path, env=env,
                              capture_output=True, text=True)

    bad = cli("validate", str(suite), "--set", "seeds=-1")
    assert bad.returncode == 2 and bad.stderr.startswith("--set seeds=-1: ")
    assert len(bad.stderr.strip().splitlines()) == 1
    planned = cli("plan", str(suite), "--set", "seeds=1", "--set", "algorithms=[sac]")
    assert planned.returncode == 0 and "2 trials" in planned.stdout
    ran = cli("run", str(suite), "--plain", "--out", "r", "--set", "seeds=1", "--set", "algorithms=[sac]",
              "--set", "environments=[cartpole-swingup]")
    assert ran.returncode == 0, ran.stderr
    manifest = json.loads((tmp_path / "r" / "manifest.json").read_text())
    assert manifest["overrides"] == ["seeds=1", "algorithms=[sac]", "environments=[cartpole-swingup]"]
