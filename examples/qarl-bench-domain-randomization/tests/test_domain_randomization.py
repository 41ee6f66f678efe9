"""dr-sac passes qarl-bench's conformance checks, draws its physics each episode inside the ranges,
and a suite naming a parameter the environment lacks fails at validate, located."""

import textwrap

import numpy as np
import pytest
import qarl_bench_domain_randomization as plugin

from qarl_bench import SuiteError, resolve_file
from qarl_bench.testing import check_algorithm, registry_of, tiny_params


def test_conforms(qarl_registry):
    registry = qarl_registry(plugin)
    assert registry.names("algorithm") == ["dr-sac"]
    check_algorithm(registry.get("algorithm", "dr-sac"))


def test_each_episode_draws_the_physics_inside_its_ranges(qarl_registry, qarl_context):
    component = qarl_registry(plugin).get("algorithm", "dr-sac")
    ctx = qarl_context(seeds=[0])
    agent = component.build(tiny_params(component, ranges={"cart_mass": (0.5, 0.6)}), ctx)
    row = agent.train_iteration(0)[0]
    drawn = agent.envs[0].drawn
    assert len(drawn) == ctx.budget.episodes_per_phase
    low, high = ctx.robustness["pole_mass"].range
    assert all(low <= d["pole_mass"] <= high and 0.5 <= d["cart_mass"] <= 0.6 for d in drawn)
    assert row["physics/pole_mass"] == pytest.approx(np.mean([d["pole_mass"] for d in drawn]))


def test_a_parameter_the_environment_lacks_fails_at_validate(tmp_path):
    suite = tmp_path / "suite.yaml"
    suite.write_text(textwrap.dedent("""\
        name: dr
        environments: [cheetah-run]
        algorithms:
          - {name: dr-sac, params: {ranges: {pole_mass: [0.05, 0.2]}}}
    """))
    registry = registry_of(plugin, builtins=True)
    with pytest.raises(SuiteError) as err:
        resolve_file(suite, registry=registry)
    (problem,) = err.value.problems
    assert (problem.line, problem.col) == (4, 38)
    assert "environment 'cheetah-run': no robustness parameter 'pole_mass'" in problem.message
    assert "torso_mass, friction" in problem.message
