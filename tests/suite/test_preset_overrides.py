"""A suite's entry overrides its preset key by key, as the suite reference says: under ``robustness:``
some keys change those keys, ``kind:`` replaces the parameter, ``null`` drops it; ``adversary: false``
removes the adversary."""

import textwrap

from qarl_bench.registry import build_registry
from qarl_bench.suite.points import grid_parameters
from qarl_bench.suite.reference import environments
from qarl_bench.suite.resolve import resolve_file
from qarl_bench.suite.schema import EvaluationConfig


def decl(tmp_path, entry: str):
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(f"""
        name: s
        seeds: 1
        environments:
          - {entry}
        algorithms: [random]
    """))
    return resolve_file(path).trials[0].environment


def test_preset_as_declared(tmp_path):
    env = decl(tmp_path, "cheetah-run")
    assert list(env.robustness) == ["torso_mass", "friction"]
    assert grid_parameters(env, EvaluationConfig()) == ("torso_mass", "friction")


def test_null_drops_a_parameter_and_its_grid(tmp_path):
    env = decl(tmp_path, "{preset: cheetah-run, robustness: {friction: null}}")
    assert list(env.robustness) == ["torso_mass"]
    assert grid_parameters(env, EvaluationConfig()) is None  # fewer than two left


def test_some_keys_change_those_keys(tmp_path):
    env = decl(tmp_path, "{preset: cheetah-run, robustness: {torso_mass: {points: 5}}}")
    mass = env.robustness["torso_mass"]
    assert mass.points == 5 and tuple(mass.range) == (3.0, 9.0) and mass.body == "torso"


def test_kind_replaces_a_parameter(tmp_path):
    env = decl(tmp_path, "{preset: cheetah-run, robustness: {torso_mass: {kind: mass, body: bthigh, "
                         "range: [1, 2], points: 3}}}")
    mass = env.robustness["torso_mass"]
    assert mass.body == "bthigh" and tuple(mass.range) == (1.0, 2.0) and mass.points == 3


def test_adversary_false_removes_it(tmp_path):
    assert decl(tmp_path, "{preset: cheetah-run, adversary: false}").adversary is None


def test_reference_lists_preset_parameters():
    rows = "\n".join(environments(build_registry()))
    assert "| `cheetah-run` |" in rows
    line = next(l for l in rows.splitlines() if l.startswith("| `cheetah-run` |"))
    assert "torso, bfoot, ffoot (x, z); bound 1" in line
    assert "`torso_mass`: mass of torso, [3, 9], 11 points" in line
    assert "`friction`: friction of all geoms, [0.1, 1.9], 11 points" in line
