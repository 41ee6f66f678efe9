"""finger-spin passes qarl-bench's environment checks, a built-in algorithm passes its checks on it,
the adversary brakes the spinner, and a suite with a wrong body fails at validate, located."""

import textwrap
from pathlib import Path

import numpy as np
import pytest
import qarl_bench_finger_spin as plugin

from qarl_bench import SuiteError, resolve_file
from qarl_bench.testing import Setup, check_algorithm, check_environment, make_context, registry_of


def test_conforms(qarl_registry):
    registry = qarl_registry(plugin)  # only this package's components
    assert registry.names("environment") == ["finger-spin"]
    check_environment(registry.get("environment", "finger-spin"))


def test_an_algorithm_conforms_on_it():
    setup = Setup(task="finger-spin", registry=registry_of(plugin))
    rarl = registry_of(builtins=True).get("algorithm", "rarl")
    check_algorithm(rarl, setup=setup)
    ctx = make_context(setup)
    assert ctx.spec.adversary_axes == ("spinner:ty",) and ctx.environment.task == "finger/spin"
    assert sorted(ctx.robustness) == ["finger_mass", "spinner_mass"]


def test_the_adversary_brakes_the_spinner():
    make_env = make_context(Setup(task="finger-spin", horizon=100, registry=registry_of(plugin))).make_env
    env = make_env()
    spins = []
    for push in (None, np.ones(1), -np.ones(1)):
        env.reset(0)
        for _ in range(100):
            obs, *_ = env.step(np.zeros(2), push)
        spins.append(obs[6])  # velocity: proximal, distal, hinge (after position (4))
    env.close()
    unpushed, plus, minus = spins
    assert plus < unpushed < minus or minus < unpushed < plus  # +1 and -1 turn it opposite ways
    assert abs(plus - minus) > 1.0  # rad/s


def test_the_suite_validates():
    plan = resolve_file(Path(__file__).parent.parent / "smoke.yaml",
                        registry=registry_of(plugin, builtins=True))
    assert {t.environment.id for t in plan.trials} == {"finger-spin"}
    assert {t.algorithm for t in plan.trials} == {"sac", "rarl", "qarl"}


def test_a_wrong_body_fails_at_validate_located(tmp_path):
    suite = tmp_path / "suite.yaml"
    suite.write_text(textwrap.dedent("""\
        name: finger
        environments:
          - preset: finger-spin
            adversary: {bodies: {spiner: [ty]}, bound: 0.5}
        algorithms: [sac]
    """))
    with pytest.raises(SuiteError) as err:
        resolve_file(suite, registry=registry_of(plugin, builtins=True))
    (problem,) = err.value.problems
    assert problem.line == 4 and "spiner" in problem.message and "spinner" in problem.message
